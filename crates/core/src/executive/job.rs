//! The executive's record of the job: what has been observed of every task, and the queries
//! that dispatch rules need (who is idle, what is available, who may still do what).

use std::collections::BTreeMap;

use crate::scheduler::{Frozen, Observed};
use crate::task::{AgentIdx, Phase, TaskIdx, TaskSet};

use super::{Command, Event, ExecError, Timed};

/// Where a task stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Not started, not promised to anyone.
    Waiting,
    /// Offered to `agent`, awaiting its answer.
    Offered {
        agent: AgentIdx,
    },
    /// Assigned to (or accepted by) `agent`, not started yet.
    Assigned {
        agent: AgentIdx,
    },
    /// `agent` is in `phase`.
    Running {
        agent: AgentIdx,
        phase: Phase,
    },
    Done {
        agent: AgentIdx,
    },
}

/// What is known of one task.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskRecord {
    pub status: Status,
    /// Observed phase starts, in seconds.
    pub phase_start: [Option<f64>; 3],
    /// Observed end of the completion phase.
    pub end: Option<f64>,
    /// Agents that rejected the task; they are not asked again.
    pub rejected_by: Vec<AgentIdx>,
}

impl TaskRecord {
    fn new() -> Self {
        TaskRecord {
            status: Status::Waiting,
            phase_start: [None; 3],
            end: None,
            rejected_by: Vec::new(),
        }
    }

    /// The agent doing, or promised, the task.
    pub fn agent(&self) -> Option<AgentIdx> {
        match self.status {
            Status::Waiting => None,
            Status::Offered { agent }
            | Status::Assigned { agent }
            | Status::Running { agent, .. }
            | Status::Done { agent } => Some(agent),
        }
    }

    pub fn is_started(&self) -> bool {
        matches!(self.status, Status::Running { .. } | Status::Done { .. })
    }

    pub fn is_done(&self) -> bool {
        matches!(self.status, Status::Done { .. })
    }
}

/// The observed state of a whole job.
#[derive(Clone, Debug)]
pub struct JobState {
    set: TaskSet,
    now: f64,
    tasks: Vec<TaskRecord>,
    rejections: u32,
    undos: u32,
    failures: u32,
    priority: Vec<AgentIdx>,
}

impl JobState {
    pub fn new(set: TaskSet) -> Self {
        let priority = (0..set.agents.len()).collect();
        JobState::with_priority(set, priority)
    }

    /// With agents served in `priority` order when several are idle at once (the paper serves
    /// the human first). Agents missing from it come after, in file order.
    pub fn with_priority(set: TaskSet, mut priority: Vec<AgentIdx>) -> Self {
        priority.retain(|&a| a < set.agents.len());
        for a in 0..set.agents.len() {
            if !priority.contains(&a) {
                priority.push(a);
            }
        }
        let tasks = vec![TaskRecord::new(); set.tasks.len()];
        JobState {
            set,
            now: 0.0,
            tasks,
            rejections: 0,
            undos: 0,
            failures: 0,
            priority,
        }
    }

    /// The order in which idle agents are served.
    pub fn priority(&self) -> &[AgentIdx] {
        &self.priority
    }

    pub fn set(&self) -> &TaskSet {
        &self.set
    }

    pub fn now(&self) -> f64 {
        self.now
    }

    pub fn task(&self, task: TaskIdx) -> &TaskRecord {
        &self.tasks[task]
    }

    pub fn tasks(&self) -> &[TaskRecord] {
        &self.tasks
    }

    pub fn rejections(&self) -> u32 {
        self.rejections
    }

    pub fn undos(&self) -> u32 {
        self.undos
    }

    /// How many times an agent failed a task it was given.
    pub fn failures(&self) -> u32 {
        self.failures
    }

    pub fn all_done(&self) -> bool {
        self.tasks.iter().all(TaskRecord::is_done)
    }

    /// When the last task completed, once all are.
    pub fn makespan(&self) -> Option<f64> {
        self.all_done()
            .then(|| self.tasks.iter().filter_map(|t| t.end).fold(0.0, f64::max))
    }

    /// The task the agent is busy with (offered, assigned or running), if any.
    pub fn current_task(&self, agent: AgentIdx) -> Option<TaskIdx> {
        self.tasks
            .iter()
            .position(|t| !t.is_done() && t.status != Status::Waiting && t.agent() == Some(agent))
    }

    pub fn is_idle(&self, agent: AgentIdx) -> bool {
        self.current_task(agent).is_none()
    }

    /// Agents that may still do the task: its options minus those who rejected it.
    pub fn allowed(&self, task: TaskIdx) -> impl Iterator<Item = AgentIdx> + '_ {
        let rejected = &self.tasks[task].rejected_by;
        self.set.tasks[task]
            .options
            .iter()
            .map(|o| o.agent)
            .filter(move |a| !rejected.contains(a))
    }

    pub fn may_do(&self, task: TaskIdx, agent: AgentIdx) -> bool {
        self.allowed(task).any(|a| a == agent)
    }

    /// Not started and not promised, and every predecessor is completed or in progress (the
    /// task's own execution still waits for theirs to end).
    pub fn is_available(&self, task: TaskIdx) -> bool {
        self.tasks[task].status == Status::Waiting
            && self.set.tasks[task]
                .after
                .iter()
                .all(|&p| self.tasks[p].is_started())
    }

    /// Tasks `agent` could take now.
    pub fn available_for(&self, agent: AgentIdx) -> impl Iterator<Item = TaskIdx> + '_ {
        (0..self.tasks.len()).filter(move |&t| self.is_available(t) && self.may_do(t, agent))
    }

    /// The command that hands `task` to `agent`: an offer when the agent may decline it and
    /// someone else could do it instead, an assignment otherwise.
    pub fn hand_over(&self, task: TaskIdx, agent: AgentIdx) -> Command {
        let may_decline = self.set.tasks[task]
            .option_for(agent)
            .is_some_and(|o| o.reject > 0.0);
        if may_decline && self.allowed(task).any(|a| a != agent) {
            Command::Offer { task, agent }
        } else {
            Command::Assign { task, agent }
        }
    }

    /// The task set the planner should see now: rejected options removed, and precedence
    /// dropped where the dependent task is already executing (the world has settled it, even
    /// if a predecessor was since undone).
    pub fn planning_set(&self) -> TaskSet {
        let mut set = self.set.clone();
        for (t, task) in set.tasks.iter_mut().enumerate() {
            let rec = &self.tasks[t];
            task.options.retain(|o| !rec.rejected_by.contains(&o.agent));
            if rec.phase_start[Phase::Execution.index()].is_some() {
                task.after.clear();
            }
        }
        set
    }

    /// The observed past in ticks of `tick` seconds, for the planner (spec rule 4). Times are
    /// floored, which keeps them ordered and at or before `now`.
    pub fn frozen(&self, tick: f64) -> Frozen {
        let ticks = |s: f64| (s / tick + 1e-9).floor() as i64;
        let mut observed = BTreeMap::new();
        for (t, rec) in self.tasks.iter().enumerate() {
            let (Some(agent), Some(start)) = (rec.agent(), rec.phase_start[0]) else {
                continue;
            };
            observed.insert(
                t,
                Observed {
                    agent,
                    start: ticks(start),
                    execution_start: rec.phase_start[1].map(ticks),
                    completion_start: rec.phase_start[2].map(ticks),
                    end: rec.end.map(ticks),
                },
            );
        }
        Frozen {
            now: ticks(self.now),
            observed,
        }
    }

    /// Moves the clock; time never runs backwards.
    pub fn advance(&mut self, now: f64) -> Result<(), ExecError> {
        if !now.is_finite() || now < self.now {
            return Err(ExecError::TimeWentBack {
                now,
                last: self.now,
            });
        }
        self.now = now;
        Ok(())
    }

    /// Records an observation. It may have happened before `now`, but not after it, and not
    /// before the task's last recorded phase start.
    pub fn apply(&mut self, timed: &Timed) -> Result<(), ExecError> {
        let (now, event) = (timed.time, &timed.event);
        if !now.is_finite() || now > self.now + 1e-9 {
            return Err(ExecError::EventTime {
                time: now,
                now: self.now,
            });
        }
        let n = self.tasks.len();
        let check_task = |t: TaskIdx| {
            if t < n {
                Ok(())
            } else {
                Err(ExecError::UnknownTask(t))
            }
        };
        match *event {
            Event::Accepted { task, agent } => {
                check_task(task)?;
                if self.tasks[task].status != (Status::Offered { agent }) {
                    return Err(self.unexpected(event));
                }
                self.tasks[task].status = Status::Assigned { agent };
            }
            Event::Rejected { task, agent } => {
                check_task(task)?;
                match self.tasks[task].status {
                    Status::Offered { agent: a } | Status::Assigned { agent: a } if a == agent => {}
                    _ => return Err(self.unexpected(event)),
                }
                let rec = &mut self.tasks[task];
                rec.status = Status::Waiting;
                if !rec.rejected_by.contains(&agent) {
                    rec.rejected_by.push(agent);
                }
                self.rejections += 1;
                if self.allowed(task).next().is_none() {
                    return Err(ExecError::NobodyLeft {
                        task: self.set.tasks[task].id.clone(),
                    });
                }
            }
            Event::PhaseStarted { task, agent, phase } => {
                check_task(task)?;
                // The agent may start a task on its own initiative (a worker who picks the
                // next brick without asking), as long as it may do it.
                let ok = match self.tasks[task].status {
                    Status::Waiting => self.may_do(task, agent),
                    Status::Offered { agent: a } | Status::Assigned { agent: a } => a == agent,
                    Status::Running { agent: a, phase: p } => a == agent && p < phase,
                    Status::Done { .. } => false,
                };
                if !ok {
                    return Err(self.unexpected(event));
                }
                let rec = &mut self.tasks[task];
                if rec.phase_start.iter().flatten().any(|&s| s > now + 1e-9) {
                    return Err(ExecError::EventTime {
                        time: now,
                        now: self.now,
                    });
                }
                for k in 0..=phase.index() {
                    rec.phase_start[k].get_or_insert(now);
                }
                rec.status = Status::Running { agent, phase };
            }
            Event::Completed { task, agent } => {
                check_task(task)?;
                match self.tasks[task].status {
                    Status::Running { agent: a, .. } if a == agent => {}
                    _ => return Err(self.unexpected(event)),
                }
                let rec = &mut self.tasks[task];
                if rec.phase_start.iter().flatten().any(|&s| s > now + 1e-9) {
                    return Err(ExecError::EventTime {
                        time: now,
                        now: self.now,
                    });
                }
                for k in 0..3 {
                    rec.phase_start[k].get_or_insert(now);
                }
                rec.end = Some(now);
                rec.status = Status::Done { agent };
            }
            Event::Undone { task } => {
                check_task(task)?;
                let rec = &mut self.tasks[task];
                if !rec.is_started() {
                    return Err(self.unexpected(event));
                }
                rec.status = Status::Waiting;
                rec.phase_start = [None; 3];
                rec.end = None;
                self.undos += 1;
            }
            Event::Failed { task, agent } => {
                check_task(task)?;
                match self.tasks[task].status {
                    Status::Assigned { agent: a } | Status::Running { agent: a, .. }
                        if a == agent => {}
                    _ => return Err(self.unexpected(event)),
                }
                let others = self.allowed(task).any(|a| a != agent);
                let rec = &mut self.tasks[task];
                rec.status = Status::Waiting;
                rec.phase_start = [None; 3];
                rec.end = None;
                if others && !rec.rejected_by.contains(&agent) {
                    rec.rejected_by.push(agent);
                }
                self.failures += 1;
            }
        }
        Ok(())
    }

    /// Records a command the executive sends; it must fit the current state.
    pub fn commit(&mut self, command: &Command) -> Result<(), ExecError> {
        let (task, agent) = (command.task(), command.agent());
        if task >= self.tasks.len() {
            return Err(ExecError::UnknownTask(task));
        }
        let rec = &self.tasks[task];
        let ok = match command {
            Command::Assign { .. } | Command::Offer { .. } => {
                rec.status == Status::Waiting && self.may_do(task, agent) && self.is_idle(agent)
            }
            Command::Withdraw { .. } => matches!(
                rec.status,
                Status::Offered { agent: a } | Status::Assigned { agent: a } if a == agent
            ),
        };
        if !ok {
            return Err(ExecError::IllegalCommand(format!(
                "{} ({:?})",
                super::Describe(&self.set, command),
                rec.status
            )));
        }
        self.tasks[task].status = match command {
            Command::Assign { .. } => Status::Assigned { agent },
            Command::Offer { .. } => Status::Offered { agent },
            Command::Withdraw { .. } => Status::Waiting,
        };
        Ok(())
    }

    fn unexpected(&self, event: &Event) -> ExecError {
        let task = match *event {
            Event::Accepted { task, .. }
            | Event::Rejected { task, .. }
            | Event::PhaseStarted { task, .. }
            | Event::Completed { task, .. }
            | Event::Undone { task }
            | Event::Failed { task, .. } => task,
        };
        ExecError::Unexpected {
            event: super::Describe(&self.set, event).to_string(),
            state: format!("{:?}", self.tasks[task].status),
            time: self.now,
        }
    }
}
