//! A real worker in the live cell: their hand comes from the tracker, their answers and
//! "done" from the console's buttons. No tracker sees the bricks, so the phases are read from
//! where the hand is, with the same [`Observer`] rules as for the simulated worker:
//!
//! - preparation starts when the task is theirs (assigned, or accepted);
//! - execution starts when the hand enters the assembly area;
//! - completion starts when it leaves the area again;
//! - the task is done when the worker presses "done"; the twin then puts the worker's brick
//!   on its goal, so that what the robot builds on it rests on it in the twin too.

use std::collections::VecDeque;

use super::observer::{Observer, Work};
use crate::world::{Cell, Zone};
use tandem_agents::human::buttons::{Press, Refusal};
use tandem_core::executive::job::{JobState, Status};
use tandem_core::executive::{Event, Timed};
use tandem_core::task::{AgentIdx, TaskIdx, TaskSet};

pub struct LiveWorker {
    agent: AgentIdx,
    offers: Vec<TaskIdx>,
    /// Tasks given to the worker, in order; the first is under way.
    queue: VecDeque<TaskIdx>,
    /// Whether the hand has been in the assembly area during the task under way.
    entered: bool,
    /// The palm at the last tick it was known (table frame).
    pub palm: Option<[f64; 3]>,
}

impl LiveWorker {
    pub fn new(agent: AgentIdx) -> LiveWorker {
        LiveWorker {
            agent,
            offers: Vec::new(),
            queue: VecDeque::new(),
            entered: false,
            palm: None,
        }
    }

    pub fn agent(&self) -> AgentIdx {
        self.agent
    }

    pub fn offer(&mut self, task: TaskIdx) {
        if !self.offers.contains(&task) {
            self.offers.push(task);
        }
    }

    pub fn assign(&mut self, task: TaskIdx) {
        if !self.queue.contains(&task) {
            self.queue.push_back(task);
        }
    }

    pub fn withdraw(&mut self, task: TaskIdx) {
        self.offers.retain(|&t| t != task);
        if self.queue.front() == Some(&task) {
            self.entered = false;
        }
        self.queue.retain(|&t| t != task);
    }

    /// The task under way, if any.
    pub fn current(&self) -> Option<TaskIdx> {
        self.queue.front().copied()
    }

    /// One press of the worker's buttons, or why not.
    #[allow(clippy::too_many_arguments)]
    pub fn press(
        &mut self,
        press: Press,
        now: f64,
        set: &TaskSet,
        job: &JobState,
        cell: &mut Cell,
        observer: &mut Observer,
        pending: &mut Vec<Timed>,
    ) -> Result<String, Refusal> {
        let id = |task: usize| set.tasks.get(task).map_or("?", |t| t.id.as_str());
        match press {
            Press::Answer { task, accept } => {
                let Some(at) = self.offers.iter().position(|&t| t == task) else {
                    return Err(Refusal::Conflict(format!(
                        "{} is not offered to the worker now",
                        id(task)
                    )));
                };
                self.offers.remove(at);
                let agent = self.agent;
                pending.push(Timed {
                    time: now,
                    event: if accept {
                        Event::Accepted { task, agent }
                    } else {
                        Event::Rejected { task, agent }
                    },
                });
                if accept {
                    self.assign(task);
                }
                Ok(format!(
                    "{} {}",
                    if accept { "accepted" } else { "rejected" },
                    id(task)
                ))
            }
            Press::Done { task } => {
                let running = matches!(
                    job.tasks().get(task).map(|r| r.status),
                    Some(Status::Running { agent, .. }) if agent == self.agent
                );
                if self.current() != Some(task) || !running {
                    return Err(Refusal::Conflict(format!(
                        "{} is not the worker's task under way",
                        id(task)
                    )));
                }
                if let Some(block) = set.tasks[task].block {
                    cell.put_block_at_goal(block);
                }
                observer.mark_done(task, self.agent);
                self.queue.pop_front();
                self.entered = false;
                pending.push(Timed {
                    time: now,
                    event: Event::Completed {
                        task,
                        agent: self.agent,
                    },
                });
                Ok(format!("{} done", id(task)))
            }
        }
    }

    /// The phases the hand shows this tick. Completions are the buttons' to give, so the
    /// observer's are dropped.
    pub fn observe(
        &mut self,
        now: f64,
        cell: &Cell,
        observer: &mut Observer,
        area: &Zone,
    ) -> Vec<Timed> {
        let Some(task) = self.current() else {
            return Vec::new();
        };
        // With no pose yet the hand is taken to be away from the plate.
        let palm = self.palm.unwrap_or([f64::INFINITY; 3]);
        if area.contains(palm) {
            self.entered = true;
        }
        let work = Work {
            task,
            loaded: true,
            released: self.entered,
        };
        observer
            .observe(now, cell, self.agent, Some(work), palm)
            .into_iter()
            .filter(|t| !matches!(t.event, Event::Completed { agent, .. } if agent == self.agent))
            .collect()
    }
}
