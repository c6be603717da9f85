//! Task state from the physics, as the real cell reads it from fiducial markers and the
//! robot's own state: the same [`Event`]s the abstract simulation emits.
//!
//! - preparation starts when the robot's skills take the task up;
//! - execution starts when the TCP enters the assembly area with the task's block in hand;
//! - completion starts when the TCP leaves the area after letting the block go;
//! - the task is completed when, after that, its block is at rest within 5 mm and 5° of its
//!   goal;
//! - a completed task whose block is later found off its goal is undone.

use crate::world::{Cell, Zone, goal_error};
use tandem_core::executive::{Event, Timed};
use tandem_core::task::{AgentIdx, Phase, TaskIdx, TaskSet};

/// What an agent is doing, as it reports it (the robot's skills, the human's tracker).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Work {
    pub task: TaskIdx,
    /// The task's block is in the hand.
    pub loaded: bool,
    /// The block was let go on its goal.
    pub released: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Seen {
    NotStarted,
    In(Phase),
    Done,
}

/// Turns what the cell shows into executive events.
pub struct Observer {
    seen: Vec<Seen>,
    agent: Vec<Option<AgentIdx>>,
    /// Block index of each task.
    blocks: Vec<Option<usize>>,
    area: Zone,
    pub goal_distance: f64,
    pub goal_angle: f64,
}

impl Observer {
    pub fn new(set: &TaskSet, area: Zone) -> Self {
        Observer {
            seen: vec![Seen::NotStarted; set.tasks.len()],
            agent: vec![None; set.tasks.len()],
            blocks: set.tasks.iter().map(|t| t.block).collect(),
            area,
            goal_distance: 0.005,
            goal_angle: 5f64.to_radians(),
        }
    }

    /// Whether a task's block lies on its goal, at rest.
    pub fn block_at_goal(&self, cell: &Cell, block: usize) -> bool {
        let Some((pose, at_rest)) = cell.block_pose(block) else {
            return false;
        };
        let (d, a) = goal_error(&cell.blocks[block].spec, &pose);
        at_rest && d <= self.goal_distance && a <= self.goal_angle
    }

    fn off_goal(&self, cell: &Cell, block: usize) -> bool {
        let Some((pose, at_rest)) = cell.block_pose(block) else {
            return false;
        };
        let (d, a) = goal_error(&cell.blocks[block].spec, &pose);
        at_rest && (d > self.goal_distance || a > self.goal_angle)
    }

    /// Events of this tick. `working` is what the agent is doing (if anything) and `point`
    /// where its hand is (the robot's TCP), in the table frame.
    pub fn observe(
        &mut self,
        now: f64,
        cell: &Cell,
        agent: AgentIdx,
        working: Option<Work>,
        point: [f64; 3],
    ) -> Vec<Timed> {
        let mut out = Vec::new();
        let inside = self.area.contains(point);
        if let Some(work) = working.filter(|w| w.task < self.seen.len()) {
            let task = work.task;
            let started = |phase| Timed {
                time: now,
                event: Event::PhaseStarted { task, agent, phase },
            };
            match self.seen[task] {
                Seen::NotStarted => {
                    self.seen[task] = Seen::In(Phase::Preparation);
                    self.agent[task] = Some(agent);
                    out.push(started(Phase::Preparation));
                }
                Seen::In(Phase::Preparation) if inside && (work.loaded || work.released) => {
                    self.seen[task] = Seen::In(Phase::Execution);
                    out.push(started(Phase::Execution));
                }
                Seen::In(Phase::Execution) if !inside && work.released => {
                    self.seen[task] = Seen::In(Phase::Completion);
                    out.push(started(Phase::Completion));
                }
                _ => {}
            }
        }
        for task in 0..self.seen.len() {
            let block = self.blocks[task];
            match (self.seen[task], block) {
                // A task without a block is complete once its completion phase is seen.
                (Seen::In(Phase::Completion), _)
                    if block.is_none_or(|b| self.block_at_goal(cell, b)) =>
                {
                    self.seen[task] = Seen::Done;
                    out.push(Timed {
                        time: now,
                        event: Event::Completed {
                            task,
                            agent: self.agent[task].unwrap_or(agent),
                        },
                    });
                }
                (Seen::Done, Some(b)) if self.off_goal(cell, b) => {
                    self.seen[task] = Seen::NotStarted;
                    self.agent[task] = None;
                    out.push(Timed {
                        time: now,
                        event: Event::Undone { task },
                    });
                }
                _ => {}
            }
        }
        out
    }

    /// Takes `task` as done by `agent` (the worker said so): no phase of it is reported after.
    pub fn mark_done(&mut self, task: TaskIdx, agent: AgentIdx) {
        if task < self.seen.len() {
            self.seen[task] = Seen::Done;
            self.agent[task] = Some(agent);
        }
    }

    pub fn done(&self, task: TaskIdx) -> bool {
        self.seen.get(task) == Some(&Seen::Done)
    }

    /// Forgets a task that the executive took back (withdrawn before it started).
    pub fn reset(&mut self, task: TaskIdx) {
        if let Some(s) = self.seen.get_mut(task)
            && *s != Seen::Done
        {
            *s = Seen::NotStarted;
        }
    }
}
