//! The integer scheduling model of the spec: durations in ticks, resources as bit sets, the
//! frozen observed past and the objective weights.

use std::collections::BTreeMap;

use crate::limits::{self, OutOfRange};
use crate::task::{AgentIdx, PerPhase, Phase, TaskIdx, TaskSet};

use super::OBJECTIVE_SCALE;

/// Which point estimate of a phase duration the plan uses.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Estimate {
    /// The mixture mean (the spec's default).
    #[default]
    Mean,
    /// Explicit seconds per task, per option (in the task's option order), per phase: a sample,
    /// a quantile, or an observation.
    Seconds(Vec<Vec<PerPhase<f64>>>),
}

/// Planning parameters: the objective weight, the time grid and the duration estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanParams {
    /// Weight of the rejection term; 0 is pure makespan.
    pub lambda: f64,
    /// Seconds per tick.
    pub tick: f64,
    pub estimate: Estimate,
}

impl Default for PlanParams {
    fn default() -> Self {
        PlanParams {
            lambda: 1.0,
            tick: 1.0,
            estimate: Estimate::Mean,
        }
    }
}

/// Seconds to whole ticks: rounded to nearest, and at least one tick when positive. The
/// problem checks its estimates ([`limits::ESTIMATE_S`]) and tick ([`limits::TICK_S`]) first,
/// which keeps the result below 1e10; out of range, the cast saturates rather than wraps.
pub fn seconds_to_ticks(seconds: f64, tick: f64) -> i64 {
    if seconds <= 0.0 {
        0
    } else {
        ((seconds / tick).round() as i64).max(1)
    }
}

impl PlanParams {
    /// The planned duration in ticks of one phase of `task` done by its `option`-th agent.
    pub fn phase_ticks(&self, set: &TaskSet, task: TaskIdx, option: usize, phase: Phase) -> i64 {
        let seconds = match &self.estimate {
            Estimate::Mean => set.tasks[task].options[option].duration[phase.index()].mean(),
            Estimate::Seconds(table) => table[task][option][phase.index()],
        };
        seconds_to_ticks(seconds, self.tick)
    }

    /// Objective units per tick of task duration for this rejection probability.
    pub fn penalty_per_tick(&self, reject: f64) -> i64 {
        (self.lambda * reject * OBJECTIVE_SCALE as f64).round() as i64
    }
}

/// What has been observed of one task, in ticks. Boundaries that have not been observed yet are
/// `None`; a task with `end` set is completed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Observed {
    pub agent: AgentIdx,
    pub start: i64,
    pub execution_start: Option<i64>,
    pub completion_start: Option<i64>,
    pub end: Option<i64>,
}

impl Observed {
    pub fn is_completed(&self) -> bool {
        self.end.is_some()
    }
}

/// The observed past of an online solve (rule 4): everything observed is fixed and nothing
/// new starts before `now`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frozen {
    pub now: i64,
    pub observed: BTreeMap<TaskIdx, Observed>,
}

/// One agent allowed for one task, with planned ticks per phase.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TaskAgent {
    pub agent: AgentIdx,
    /// Position in the task's `options`.
    pub option: usize,
    pub dur: PerPhase<i64>,
    /// Objective units per tick of this task's length when this agent does it.
    pub penalty: i64,
}

impl TaskAgent {
    pub fn total(&self) -> i64 {
        self.dur.iter().sum()
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct ProblemTask {
    pub id: String,
    pub agents: Vec<TaskAgent>,
    pub after: Vec<TaskIdx>,
    /// Resource bit set per phase.
    pub uses: PerPhase<u64>,
    pub observed: Option<Observed>,
}

impl ProblemTask {
    pub fn agent(&self, agent: AgentIdx) -> Option<&TaskAgent> {
        self.agents.iter().find(|a| a.agent == agent)
    }
}

/// The integer model one solve works on.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    pub agents: Vec<String>,
    pub resources: Vec<String>,
    pub tasks: Vec<ProblemTask>,
    /// Nothing not yet started may start before this tick.
    pub now: i64,
    pub tick: f64,
    pub lambda: f64,
    /// The CoBOS authors' extra rule, for `cobos-paper` only (not the spec's semantics): a task
    /// whose start is a decision starts no earlier than each predecessor starts. Their planner
    /// has it (their overlap_method.py); it mirrors the dispatch rule that a task becomes
    /// available only once its predecessors have started. Off everywhere else.
    pub start_after_predecessors: bool,
}

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ProblemError {
    /// The tick, lambda or an estimate is outside its range.
    #[error("{0}")]
    OutOfRange(OutOfRange),
    /// In-range numbers whose worst schedule would overflow the integer objective.
    #[error(
        "the objective could reach {units:.3e} units ({horizon} ticks of makespan), more than the {max:.3e} the solvers count exactly: use a coarser tick, a smaller lambda or shorter durations",
        max = limits::MAX_OBJECTIVE_UNITS as f64
    )]
    TooLarge { units: f64, horizon: i128 },
    #[error("at most 64 resources are supported, the task set declares {0}")]
    TooManyResources(usize),
    #[error("the duration table has no entry for task {task} option {option}")]
    EstimateShape { task: String, option: usize },
    #[error("observed task index {0} does not exist")]
    UnknownTask(TaskIdx),
    #[error("task {task}: observed agent {agent} is not allowed for it")]
    AgentNotAllowed { task: String, agent: String },
    #[error("task {task}: observed phase times are out of order or after now ({now})")]
    BadObservation { task: String, now: i64 },
    #[error("now must be >= 0, got {0}")]
    BadNow(i64),
}

impl Problem {
    /// Builds the model with no observed past (offline planning).
    pub fn new(set: &TaskSet, params: &PlanParams) -> Result<Problem, ProblemError> {
        Problem::with_frozen(set, params, &Frozen::default())
    }

    /// Builds the model for an online re-solve at `frozen.now`.
    pub fn with_frozen(
        set: &TaskSet,
        params: &PlanParams,
        frozen: &Frozen,
    ) -> Result<Problem, ProblemError> {
        limits::TICK_S
            .check("tick", params.tick)
            .map_err(ProblemError::OutOfRange)?;
        limits::LAMBDA
            .check("lambda", params.lambda)
            .map_err(ProblemError::OutOfRange)?;
        if set.resources.len() > 64 {
            return Err(ProblemError::TooManyResources(set.resources.len()));
        }
        if frozen.now < 0 {
            return Err(ProblemError::BadNow(frozen.now));
        }
        if let Estimate::Seconds(table) = &params.estimate {
            for (t, task) in set.tasks.iter().enumerate() {
                let row = table.get(t);
                for o in 0..task.options.len() {
                    let Some(secs) = row.and_then(|r| r.get(o)) else {
                        return Err(ProblemError::EstimateShape {
                            task: task.id.clone(),
                            option: o,
                        });
                    };
                    for (phase, s) in Phase::ALL.iter().zip(secs) {
                        let field = format!("task {}: {} estimate", task.id, phase.name());
                        limits::ESTIMATE_S
                            .check(&field, *s)
                            .map_err(ProblemError::OutOfRange)?;
                    }
                }
            }
        }
        if let Some(&t) = frozen.observed.keys().find(|&&t| t >= set.tasks.len()) {
            return Err(ProblemError::UnknownTask(t));
        }
        let mut tasks = Vec::with_capacity(set.tasks.len());
        for (t, task) in set.tasks.iter().enumerate() {
            let agents = task
                .options
                .iter()
                .enumerate()
                .map(|(o, opt)| TaskAgent {
                    agent: opt.agent,
                    option: o,
                    dur: Phase::ALL.map(|ph| params.phase_ticks(set, t, o, ph)),
                    penalty: params.penalty_per_tick(opt.reject),
                })
                .collect();
            let uses = Phase::ALL.map(|ph| {
                task.resources[ph.index()]
                    .iter()
                    .fold(0u64, |bits, &r| bits | (1u64 << r))
            });
            let observed = frozen.observed.get(&t).copied();
            if let Some(obs) = observed {
                if task.option_for(obs.agent).is_none() {
                    return Err(ProblemError::AgentNotAllowed {
                        task: task.id.clone(),
                        agent: set
                            .agents
                            .get(obs.agent)
                            .cloned()
                            .unwrap_or_else(|| format!("#{}", obs.agent)),
                    });
                }
                if !observation_is_consistent(&obs, frozen.now) {
                    return Err(ProblemError::BadObservation {
                        task: task.id.clone(),
                        now: frozen.now,
                    });
                }
            }
            tasks.push(ProblemTask {
                id: task.id.clone(),
                agents,
                after: task.after.clone(),
                uses,
                observed,
            });
        }
        let problem = Problem {
            agents: set.agents.clone(),
            resources: set.resources.clone(),
            tasks,
            now: frozen.now,
            tick: params.tick,
            lambda: params.lambda,
            start_after_predecessors: false,
        };
        let (horizon, units) = problem.worst_objective();
        if units > limits::MAX_OBJECTIVE_UNITS as i128 {
            return Err(ProblemError::TooLarge {
                units: units as f64,
                horizon,
            });
        }
        Ok(problem)
    }

    /// The horizon and an upper bound on the objective of any schedule a solver may look at,
    /// in `i128` so that they cannot wrap: the makespan is at most the horizon, a task not
    /// started lasts its planned length, and one under way at most the horizon.
    pub fn worst_objective(&self) -> (i128, i128) {
        let mut h = self.now as i128;
        for t in &self.tasks {
            if let Some(end) = t.observed.and_then(|o| o.end) {
                h = h.max(end as i128);
            }
        }
        for t in &self.tasks {
            if !t.observed.is_some_and(|o| o.is_completed()) {
                h += t
                    .agents
                    .iter()
                    .map(|a| a.total() as i128)
                    .max()
                    .unwrap_or(0);
            }
        }
        let mut units = h * OBJECTIVE_SCALE as i128;
        for t in &self.tasks {
            let penalty = |a: &TaskAgent| a.penalty as i128;
            units += match t.observed {
                None => t
                    .agents
                    .iter()
                    .map(|a| penalty(a) * a.total() as i128)
                    .max()
                    .unwrap_or(0),
                Some(o) => {
                    let p = t.agents.iter().map(penalty).max().unwrap_or(0);
                    p * (o.end.map_or(h, |e| e as i128) - o.start as i128).max(0)
                }
            };
        }
        (h, units)
    }

    /// A time by which some optimal schedule has finished: every task run one after another
    /// after the observed past, each with its slowest agent.
    pub fn horizon(&self) -> i64 {
        let mut h = self.now;
        for t in &self.tasks {
            if let Some(end) = t.observed.and_then(|o| o.end) {
                h = h.max(end);
            }
        }
        for t in &self.tasks {
            if t.observed.is_some_and(|o| o.is_completed()) {
                continue;
            }
            h += t.agents.iter().map(TaskAgent::total).max().unwrap_or(0);
        }
        h
    }

    /// Objective in units for a makespan and a summed penalty.
    pub fn objective_units(makespan: i64, penalty: i64) -> i64 {
        makespan * OBJECTIVE_SCALE + penalty
    }

    /// The same objective in ticks, as the spec reports it.
    pub fn units_to_ticks(units: i64) -> f64 {
        units as f64 / OBJECTIVE_SCALE as f64
    }
}

/// Observed boundaries are ordered, all at or before `now`, and only a completed task has an end.
fn observation_is_consistent(obs: &Observed, now: i64) -> bool {
    let mut last = obs.start;
    if last > now || last < 0 {
        return false;
    }
    let mut open = false;
    for b in [obs.execution_start, obs.completion_start, obs.end] {
        match b {
            Some(_) if open => return false,
            Some(t) => {
                if t < last || t > now {
                    return false;
                }
                last = t;
            }
            None => open = true,
        }
    }
    true
}

impl ProblemTask {
    /// The earliest execution start allowed by the task itself (its agent, observations and
    /// `now`), before any interaction with other tasks.
    pub fn release(&self, ta: &TaskAgent, now: i64) -> i64 {
        match self.observed {
            None => now + ta.dur[0],
            Some(obs) => match obs.execution_start {
                Some(x) => x,
                None => (obs.start + ta.dur[0]).max(now),
            },
        }
    }

    /// Whether the execution start is fixed by observation.
    pub fn execution_observed(&self) -> bool {
        self.observed.is_some_and(|o| o.execution_start.is_some())
    }

    /// The phase boundaries when this task runs on `ta` with execution starting at `x`
    /// (`x` is ignored where the execution start was observed). Unobserved phases take their
    /// planned ticks; a phase under way lasts at least until `now`.
    pub fn times(&self, ta: &TaskAgent, x: i64, now: i64) -> super::TaskTimes {
        let [p, e, c] = ta.dur;
        let t = |start, execution_start, completion_start, end| super::TaskTimes {
            agent: ta.agent,
            start,
            execution_start,
            completion_start,
            end,
        };
        match self.observed {
            None => t(x - p, x, x + e, x + e + c),
            Some(obs) => match (obs.execution_start, obs.completion_start, obs.end) {
                (None, _, _) => t(obs.start, x, x + e, x + e + c),
                (Some(xo), None, _) => {
                    let ce = (xo + e).max(now);
                    t(obs.start, xo, ce, ce + c)
                }
                (Some(xo), Some(ce), None) => t(obs.start, xo, ce, (ce + c).max(now)),
                (Some(xo), Some(ce), Some(end)) => t(obs.start, xo, ce, end),
            },
        }
    }
}
