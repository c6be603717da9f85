//! The paper's three baselines (docs/study.md, "The methods"). None of them
//! plans: whenever an agent is idle, a rule picks one of the tasks available to it.
//!
//! - RA: a uniformly random available task the agent may do.
//! - MD: the available task with the shortest duration.
//! - DA (Petzoldt et al. 2022): the agent's own fixed task with the shortest duration first;
//!   otherwise the allocatable task with the largest time advantage, the coworker's duration
//!   minus the agent's own.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use crate::task::{AgentDurations, AgentIdx, TaskIdx, TaskSet};

use super::{Decision, Event, JobState, Policy};

/// Planned seconds per task, agent and phase that the rules compare (the paper's baselines
/// use the planner's duration samples).
#[derive(Clone, Debug, PartialEq)]
pub struct TaskDurations(pub AgentDurations);

impl TaskDurations {
    /// The mixture means of the task file (an agent that may not do a task gets the first
    /// option's).
    pub fn means(set: &TaskSet) -> Self {
        TaskDurations(
            set.tasks
                .iter()
                .map(|t| {
                    (0..set.agents.len())
                        .map(|a| {
                            let o = t.option_for(a).unwrap_or(&t.options[0]);
                            [0, 1, 2].map(|k| o.duration[k].mean())
                        })
                        .collect()
                })
                .collect(),
        )
    }

    /// `[total, preparation, execution, completion]` of `task` for `agent`.
    pub fn key(&self, task: TaskIdx, agent: AgentIdx) -> [f64; 4] {
        let [p, e, c] = self.0[task][agent];
        [p + e + c, p, e, c]
    }

    pub fn total(&self, task: TaskIdx, agent: AgentIdx) -> f64 {
        self.0[task][agent].iter().sum()
    }
}

/// Hands every idle agent (in agent order) the task `pick` chooses among those available to
/// it and not yet handed out in this round.
fn dispatch_idle(
    job: &JobState,
    mut pick: impl FnMut(&JobState, AgentIdx, &[TaskIdx]) -> Option<TaskIdx>,
) -> Decision {
    let mut commands = Vec::new();
    let mut taken: Vec<TaskIdx> = Vec::new();
    for &agent in job.priority() {
        if !job.is_idle(agent) {
            continue;
        }
        let candidates: Vec<TaskIdx> = job
            .available_for(agent)
            .filter(|t| !taken.contains(t))
            .collect();
        if candidates.is_empty() {
            continue;
        }
        if let Some(task) = pick(job, agent, &candidates) {
            taken.push(task);
            commands.push(job.hand_over(task, agent));
        }
    }
    Decision {
        commands,
        ..Decision::default()
    }
}

/// The first candidate with the smallest key (compared element by element); ties go to the
/// lower task index.
fn argmin_by<const N: usize>(
    candidates: &[TaskIdx],
    key: impl Fn(TaskIdx) -> [f64; N],
) -> Option<TaskIdx> {
    let cmp = |a: &[f64; N], b: &[f64; N]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| x.total_cmp(y))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    };
    candidates
        .iter()
        .copied()
        .min_by(|&a, &b| cmp(&key(a), &key(b)).then(a.cmp(&b)))
}

/// RA: a random available task.
pub struct Ra {
    rng: ChaCha8Rng,
}

impl Ra {
    pub fn new(rng: ChaCha8Rng) -> Self {
        Ra { rng }
    }

    /// The rule alone: one of `candidates`, uniformly.
    pub fn choose(&mut self, candidates: &[TaskIdx]) -> Option<TaskIdx> {
        (!candidates.is_empty()).then(|| candidates[self.rng.random_range(0..candidates.len())])
    }
}

impl Policy for Ra {
    fn name(&self) -> &str {
        "ra"
    }

    fn decide(&mut self, job: &JobState, _events: &[Event]) -> Decision {
        dispatch_idle(job, |_, _, c| self.choose(c))
    }
}

/// MD: the shortest available task.
pub struct Md {
    durations: TaskDurations,
}

impl Md {
    pub fn new(durations: TaskDurations) -> Self {
        Md { durations }
    }

    /// The rule alone: the candidate with the shortest duration for `agent`; ties by
    /// preparation, execution, completion, then task index.
    pub fn choose(&self, agent: AgentIdx, candidates: &[TaskIdx]) -> Option<TaskIdx> {
        argmin_by(candidates, |t| self.durations.key(t, agent))
    }
}

impl Policy for Md {
    fn name(&self) -> &str {
        "md"
    }

    fn decide(&mut self, job: &JobState, _events: &[Event]) -> Decision {
        dispatch_idle(job, |_, agent, c| self.choose(agent, c))
    }
}

/// DA: own fixed tasks first (shortest), then the allocatable task the agent is relatively
/// fastest at.
pub struct Da {
    durations: TaskDurations,
}

impl Da {
    pub fn new(durations: TaskDurations) -> Self {
        Da { durations }
    }

    /// The rule alone. A task is the agent's own when the job allows only that agent; an
    /// allocatable task stays allocatable after a rejection, as in the paper's code. The
    /// advantage need not be positive.
    pub fn choose(
        &self,
        job: &JobState,
        agent: AgentIdx,
        candidates: &[TaskIdx],
    ) -> Option<TaskIdx> {
        let set = job.set();
        let (fixed, shared): (Vec<TaskIdx>, Vec<TaskIdx>) = candidates
            .iter()
            .partition(|&&t| !set.tasks[t].is_allocatable());
        if let Some(t) = argmin_by(&fixed, |t| [self.durations.total(t, agent)]) {
            return Some(t);
        }
        // Largest advantage first: the smallest (own - coworker's best).
        argmin_by(&shared, |t| {
            let coworker = set.tasks[t]
                .options
                .iter()
                .filter(|o| o.agent != agent)
                .map(|o| self.durations.total(t, o.agent))
                .fold(f64::INFINITY, f64::min);
            [self.durations.total(t, agent) - coworker]
        })
    }
}

impl Policy for Da {
    fn name(&self) -> &str {
        "da"
    }

    fn decide(&mut self, job: &JobState, _events: &[Event]) -> Decision {
        dispatch_idle(job, |job, agent, c| self.choose(job, agent, c))
    }
}
