//! What flows into the executive (events) and out of it (commands). Both name tasks and agents
//! by index into the job's task set; times are seconds since the episode started.

use std::fmt;

use crate::task::{AgentIdx, Phase, TaskIdx, TaskSet};

/// Something the world observed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Event {
    /// The agent takes the task it was offered.
    Accepted { task: TaskIdx, agent: AgentIdx },
    /// The agent declines the task it was offered; it will not be asked again.
    Rejected { task: TaskIdx, agent: AgentIdx },
    /// The task entered `phase`, done by `agent`. A phase start implies the earlier phases
    /// started (at the latest now).
    PhaseStarted {
        task: TaskIdx,
        agent: AgentIdx,
        phase: Phase,
    },
    /// The task's completion phase ended: its block is in place.
    Completed { task: TaskIdx, agent: AgentIdx },
    /// Progress was lost (a block was removed): the task must be done again.
    Undone { task: TaskIdx },
    /// The agent could not go on with the task it was given (its arm faulted, or refused a
    /// motion): the task's progress is lost and it must be done again, by another agent when
    /// one may do it (the failed agent is then not given it again), else by the same one.
    Failed { task: TaskIdx, agent: AgentIdx },
}

/// An event with the time it happened, in seconds. A world may report an event later than it
/// happened (the paper's cell sees a start at its next tick); the time is still the true one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timed {
    pub time: f64,
    pub event: Event,
}

/// What the executive asks of the world.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Command {
    /// Do this task now.
    Assign { task: TaskIdx, agent: AgentIdx },
    /// Ask the agent whether it will do this task; it answers with `Accepted` or `Rejected`,
    /// and starts the task once it accepts.
    Offer { task: TaskIdx, agent: AgentIdx },
    /// Cancel an assignment or offer that has not started.
    Withdraw { task: TaskIdx, agent: AgentIdx },
}

impl Command {
    pub fn task(&self) -> TaskIdx {
        match *self {
            Command::Assign { task, .. }
            | Command::Offer { task, .. }
            | Command::Withdraw { task, .. } => task,
        }
    }

    pub fn agent(&self) -> AgentIdx {
        match *self {
            Command::Assign { agent, .. }
            | Command::Offer { agent, .. }
            | Command::Withdraw { agent, .. } => agent,
        }
    }
}

/// One line of the executive's log: an event in or a command out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Entry {
    In(Event),
    Out(Command),
}

/// A log entry with its time in seconds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Logged {
    pub time: f64,
    pub entry: Entry,
}

/// Formats log entries with the task set's ids and agent names.
pub struct Describe<'a, T>(pub &'a TaskSet, pub T);

impl fmt::Display for Describe<'_, &Event> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let set = self.0;
        let id = |t: TaskIdx| set.tasks.get(t).map_or("?", |t| t.id.as_str());
        let who = |a: AgentIdx| set.agents.get(a).map_or("?", String::as_str);
        match *self.1 {
            Event::Accepted { task, agent } => write!(f, "{} accepts {}", who(agent), id(task)),
            Event::Rejected { task, agent } => write!(f, "{} rejects {}", who(agent), id(task)),
            Event::PhaseStarted { task, agent, phase } => {
                write!(f, "{} starts {} of {}", who(agent), phase.name(), id(task))
            }
            Event::Completed { task, agent } => write!(f, "{} completes {}", who(agent), id(task)),
            Event::Undone { task } => write!(f, "{} is undone", id(task)),
            Event::Failed { task, agent } => write!(f, "{} fails {}", who(agent), id(task)),
        }
    }
}

impl fmt::Display for Describe<'_, &Command> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let set = self.0;
        let id = set.tasks.get(self.1.task()).map_or("?", |t| t.id.as_str());
        let who = set.agents.get(self.1.agent()).map_or("?", String::as_str);
        match self.1 {
            Command::Assign { .. } => write!(f, "assign {id} to {who}"),
            Command::Offer { .. } => write!(f, "offer {id} to {who}"),
            Command::Withdraw { .. } => write!(f, "withdraw {id} from {who}"),
        }
    }
}

impl fmt::Display for Describe<'_, &Logged> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.1.entry {
            Entry::In(e) => write!(f, "{:>8.1}  <- {}", self.1.time, Describe(self.0, e)),
            Entry::Out(c) => write!(f, "{:>8.1}  -> {}", self.1.time, Describe(self.0, c)),
        }
    }
}
