//! The online executive: it watches events, keeps the observed facts, asks its [`Policy`] what
//! to do, and sends commands to the agents.
//!
//! The executive does not know which world it runs in. The abstract simulation
//! ([`crate::sim`]), the physics twin and the real cell all drive it the same way: call
//! [`Executive::update`] with the time and whatever happened since the last call, carry out the
//! commands it returns, and call it again at the latest at the `wake_at` it asks for.
//!
//! ```text
//! world ──events──▶ JobState ──▶ Policy::decide ──commands──▶ world
//! ```

pub mod baselines;
pub mod cobos;
pub mod event;
pub mod fixed;
pub mod future;
pub mod job;
pub mod journal;
pub mod replay;

pub use baselines::{Da, Md, Ra};
pub use cobos::{Cobos, CobosConfig, Dispatch, SolveEnd};
pub use event::{Command, Describe, Entry, Event, Logged, Timed};
pub use fixed::FixedPlan;
pub use job::{JobState, Status, TaskRecord};

use crate::task::TaskSet;

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ExecError {
    #[error("event names task #{0}, which the job does not have")]
    UnknownTask(usize),
    #[error("at {time:.1} s: \"{event}\" does not fit the task's state ({state})")]
    Unexpected {
        event: String,
        state: String,
        time: f64,
    },
    #[error("{task} was rejected by every agent allowed to do it")]
    NobodyLeft { task: String },
    #[error("time must be finite and must not run backwards: {now} after {last}")]
    TimeWentBack { now: f64, last: f64 },
    #[error(
        "an event is stamped {time} s, which is not finite or after now ({now} s), or before an earlier phase of its task"
    )]
    EventTime { time: f64, now: f64 },
    #[error("the policy issued an illegal command: {0}")]
    IllegalCommand(String),
    /// A time outside [`crate::limits::CLOCK_S`].
    #[error("{0}")]
    OutOfRange(String),
}

/// What a policy decided at one update.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Decision {
    pub commands: Vec<Command>,
    /// Call `update` again at this time (seconds) even if nothing happens, for example to
    /// notice that a task overran its plan.
    pub wake_at: Option<f64>,
    /// How each solve of this decision ended, in order (a journal records them, so that a
    /// replay can stop each solve where it stopped).
    pub solves: Vec<SolveEnd>,
}

/// Counters of a policy's planning work over an episode.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlanStats {
    /// Every solve, in milliseconds, in order.
    pub solve_ms: Vec<f64>,
    /// Solves whose result could not be used (budget missed without a schedule, or failure).
    pub failed_solves: u32,
    /// Times the executive fell back on greedy dispatch.
    pub greedy_fallbacks: u32,
    /// Solves the wall-clock cap stopped before their node limit: the only results that may
    /// differ from machine to machine.
    pub wall_capped: u32,
    /// The first plan's makespan in seconds.
    pub first_makespan: Option<f64>,
}

/// A dispatch policy: the paper's method, a baseline, or an improvement.
pub trait Policy {
    fn name(&self) -> &str;

    /// Decides after the job state changed. `events` are those applied since the last call
    /// (empty when only time advanced). Commands must hand only available tasks to idle agents
    /// that may do them.
    fn decide(&mut self, job: &JobState, events: &[Event]) -> Decision;

    /// The current plan, for display (policies without one return `None`).
    fn plan(&self) -> Option<&crate::scheduler::Schedule> {
        None
    }

    /// Seconds per tick of the plan.
    fn tick(&self) -> f64 {
        1.0
    }

    fn stats(&self) -> PlanStats {
        PlanStats::default()
    }
}

/// A job run online by a policy.
pub struct Executive {
    job: JobState,
    policy: Box<dyn Policy>,
    log: Vec<Logged>,
}

impl Executive {
    pub fn new(set: TaskSet, policy: Box<dyn Policy>) -> Self {
        Executive::with_priority(set, policy, Vec::new())
    }

    /// Idle agents are served in `priority` order (see [`JobState::with_priority`]).
    pub fn with_priority(set: TaskSet, policy: Box<dyn Policy>, priority: Vec<usize>) -> Self {
        Executive {
            job: JobState::with_priority(set, priority),
            policy,
            log: Vec::new(),
        }
    }

    pub fn job(&self) -> &JobState {
        &self.job
    }

    pub fn policy(&self) -> &dyn Policy {
        self.policy.as_ref()
    }

    /// Every event in and command out, in order.
    pub fn log(&self) -> &[Logged] {
        &self.log
    }

    /// Takes the events observed up to `now` (seconds) and returns the commands to carry out
    /// now. A bad event is refused with an error and changes nothing after it; the events
    /// before it stay recorded.
    pub fn update(&mut self, now: f64, events: &[Timed]) -> Result<Decision, ExecError> {
        crate::limits::CLOCK_S
            .check("now", now)
            .map_err(|e| ExecError::OutOfRange(e.to_string()))?;
        for timed in events {
            crate::limits::CLOCK_S
                .check("event time", timed.time)
                .map_err(|e| ExecError::OutOfRange(e.to_string()))?;
        }
        self.job.advance(now)?;
        for timed in events {
            self.job.apply(timed)?;
            self.log.push(Logged {
                time: timed.time,
                entry: Entry::In(timed.event),
            });
        }
        let plain: Vec<Event> = events.iter().map(|t| t.event).collect();
        let decision = self.policy.decide(&self.job, &plain);
        for command in &decision.commands {
            self.job.commit(command)?;
            self.log.push(Logged {
                time: now,
                entry: Entry::Out(*command),
            });
        }
        Ok(decision)
    }
}
