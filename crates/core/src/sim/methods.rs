//! The study's methods by name, and how each is set up for an episode.
//!
//! - `cobos-paper`: the paper's CoBOS as its code runs it: pure makespan, one duration sample
//!   per task and agent drawn with the schedule seed, re-planned when an agent is idle or a
//!   task is rejected, in the authors' planner model
//!   ([`AuthorsModel`](crate::executive::cobos::AuthorsModel)).
//! - `cobos`: our default (see [`improved`]).
//! - `ra`, `md`, `da`: the baselines, ranking by the same planning samples as the paper's.
//!
//! A `cobos` or `cobos-paper` name may carry settings after colons, for experiments:
//! `cobos:estimate=mean:lambda=0.5:overrun=false:rollout=16:margin=2:hold=false` (estimate
//! `mean`, `sample`, `qNN`, a quantile in percent, or `truth`; `rollout=0` is the paper's
//! dispatch; `hold=true` starts no task before the plan's start for it, `hold=area` only one
//! that would take the area's turn of a coworker's task, `hold=rollout` (the default) when the
//! rollout's samples say waiting pays, see [`Hold`](crate::executive::cobos::Hold);
//! `elapsed=false` plans a phase under way at its plain mean, not at its mean given how long
//! it has lasted; `future=plan` lays the rollout's futures out in the plan's order instead of
//! playing them out as the cell runs them). `estimate=truth` plans
//! on the episode's realised durations: an oracle no cell can run, there to measure what
//! knowing the durations is worth. Each number
//! has its range in [`crate::limits`]: lambda [`LAMBDA`](crate::limits::LAMBDA), rollout
//! [`ROLLOUT_SAMPLES`](crate::limits::ROLLOUT_SAMPLES), margin
//! [`MARGIN_TICKS`](crate::limits::MARGIN_TICKS), qNN
//! [`QUANTILE_PERCENT`](crate::limits::QUANTILE_PERCENT).

use std::time::Duration;

use crate::executive::baselines::TaskDurations;
use crate::executive::cobos::{Future, Hold, NODE_LIMIT, WALL_CAP};
use crate::executive::{Cobos, CobosConfig, Da, Dispatch, Md, Policy, Ra};
use crate::limits::{self, Range};
use crate::scheduler::{Estimate, PlanParams};
use crate::task::{AgentDurations, TaskSet};

use super::draws::{self, per_option};
use super::episode::Scenario;

/// The paper's five methods, in the study's default order.
pub const DEFAULT_METHODS: [&str; 5] = ["cobos", "cobos-paper", "ra", "md", "da"];

/// How the planner estimates durations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlanEstimate {
    Mean,
    /// One draw per task and agent with the schedule seed (the paper).
    Sample,
    /// This quantile of each phase's mixture.
    Quantile(f64),
    /// The episode's realised durations (an oracle, for measuring what information is worth).
    Truth,
}

/// A parsed method name.
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    Cobos {
        estimate: PlanEstimate,
        lambda: f64,
        overrun: bool,
        /// Rollout samples per dispatch (0: the paper's first-available rule).
        rollout: usize,
        /// Ticks a rollout must gain to overrule the plan.
        margin: f64,
        /// When a task the plan starts later is held back ([`Hold`]).
        hold: Hold,
        /// Plan a phase under way at its mean given its elapsed time
        /// ([`CobosConfig::elapsed`]; with the mean estimate only).
        elapsed: bool,
        /// How the rollout plays a sampled future out ([`Future`]).
        future: Future,
        /// In the cell's futures, the idle agents choose together ([`CobosConfig::joint`]).
        joint: bool,
        /// The cell's futures draw the human's answers ([`CobosConfig::answers`]).
        answers: bool,
    },
    Ra,
    Md,
    Da,
}

/// Our `cobos` defaults, chosen by the numbers in docs/study.md: plan on the mixture means
/// (a phase under way at its mean given how long it has lasted) with the rejection term
/// (lambda 1), re-plan on overruns, and dispatch by a 128-sample rollout, its futures played
/// out as the cell runs them (answers drawn, the idle agents choosing together), that
/// overrules the plan's next tasks, or holds them back until the plan's start, for a mean
/// gain of over a quarter of a tick.
pub fn improved() -> Method {
    Method::Cobos {
        estimate: PlanEstimate::Mean,
        lambda: 1.0,
        overrun: true,
        rollout: 128,
        margin: 0.25,
        hold: Hold::Rollout,
        elapsed: true,
        future: Future::World,
        joint: true,
        answers: true,
    }
}

/// The paper-faithful CoBOS.
pub fn paper() -> Method {
    Method::Cobos {
        estimate: PlanEstimate::Sample,
        lambda: 0.0,
        overrun: false,
        rollout: 0,
        margin: 0.0,
        hold: Hold::Never,
        elapsed: false,
        future: Future::Plan,
        joint: false,
        answers: false,
    }
}

/// The method names and settings, for messages.
const SPEC: &str = "cobos, cobos-paper, ra, md or da (cobos:estimate=mean|sample|qNN|truth:lambda=X:overrun=true|false:rollout=N:margin=X:hold=false|true|area|rollout:elapsed=true|false:future=plan|world:joint=true|false:answers=true|false)";

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum UnknownMethod {
    #[error("unknown method \"{0}\": expected {SPEC}")]
    Name(String),
    #[error("method \"{method}\": {problem}")]
    Setting { method: String, problem: String },
}

impl Method {
    pub fn parse(name: &str) -> Result<Method, UnknownMethod> {
        let bad = || UnknownMethod::Name(name.to_string());
        let setting_error = |problem: String| UnknownMethod::Setting {
            method: name.to_string(),
            problem,
        };
        // A number of setting `key`, within `range`.
        let number = |key: &str, value: &str, range: &Range| -> Result<f64, UnknownMethod> {
            let v: f64 = value
                .parse()
                .map_err(|_| setting_error(format!("{key}={value} is not a number")))?;
            range
                .check(key, v)
                .map_err(|e| setting_error(e.to_string()))
        };
        let (base, settings) = name.split_once(':').unwrap_or((name, ""));
        let mut method = match base {
            "cobos" => improved(),
            "cobos-paper" => paper(),
            "ra" => Method::Ra,
            "md" => Method::Md,
            "da" => Method::Da,
            _ => return Err(bad()),
        };
        for setting in settings.split(':').filter(|s| !s.is_empty()) {
            let Method::Cobos {
                estimate,
                lambda,
                overrun,
                rollout,
                margin,
                hold,
                elapsed,
                future,
                joint,
                answers,
            } = &mut method
            else {
                return Err(bad());
            };
            let (key, value) = setting.split_once('=').ok_or_else(bad)?;
            match key {
                "estimate" => {
                    *estimate = match value {
                        "mean" => PlanEstimate::Mean,
                        "sample" => PlanEstimate::Sample,
                        "truth" => PlanEstimate::Truth,
                        q if q.starts_with('q') => PlanEstimate::Quantile(
                            number("estimate q", &q[1..], &limits::QUANTILE_PERCENT)? / 100.0,
                        ),
                        _ => return Err(bad()),
                    }
                }
                "lambda" => *lambda = number("lambda", value, &limits::LAMBDA)?,
                "hold" => {
                    *hold = match value {
                        "false" => Hold::Never,
                        "true" => Hold::Plan,
                        "area" => Hold::Area,
                        "rollout" => Hold::Rollout,
                        _ => {
                            return Err(setting_error(format!(
                                "hold={value} is not true, false, area or rollout"
                            )));
                        }
                    }
                }
                "overrun" => *overrun = value.parse().map_err(|_| bad())?,
                "elapsed" => *elapsed = value.parse().map_err(|_| bad())?,
                "joint" => *joint = value.parse().map_err(|_| bad())?,
                "answers" => *answers = value.parse().map_err(|_| bad())?,
                "future" => {
                    *future = match value {
                        "plan" => Future::Plan,
                        "world" => Future::World,
                        _ => {
                            return Err(setting_error(format!(
                                "future={value} is not plan or world"
                            )));
                        }
                    }
                }
                "rollout" => {
                    let n: u64 = value.parse().map_err(|_| {
                        setting_error(format!("rollout={value} is not a whole number"))
                    })?;
                    limits::ROLLOUT_SAMPLES
                        .check_count("rollout", n)
                        .map_err(|e| setting_error(e.to_string()))?;
                    *rollout = n as usize;
                }
                "margin" => *margin = number("margin", value, &limits::MARGIN_TICKS)?,
                _ => return Err(bad()),
            }
        }
        Ok(method)
    }
}

/// Solver budgets of the online planner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Budget {
    /// The wall-clock cap of a re-plan: a safety net, large enough that the node limit ends
    /// every solve of the paper's cases.
    pub time: Duration,
    /// Search nodes per re-plan; keeps results independent of the machine's speed.
    pub nodes: Option<u64>,
}

impl Default for Budget {
    fn default() -> Self {
        Budget {
            time: WALL_CAP,
            nodes: Some(NODE_LIMIT),
        }
    }
}

/// Each phase's quantile `q`, per task and agent.
pub fn quantiles(set: &TaskSet, q: f64) -> AgentDurations {
    set.tasks
        .iter()
        .map(|t| {
            (0..set.agents.len())
                .map(|a| {
                    let o = t.option_for(a).unwrap_or(&t.options[0]);
                    [0, 1, 2].map(|k| o.duration[k].quantile(q))
                })
                .collect()
        })
        .collect()
}

/// The policy `name` for `scenario`.
pub fn build(
    name: &str,
    scenario: &Scenario,
    budget: Budget,
) -> Result<Box<dyn Policy>, UnknownMethod> {
    let job = &scenario.job;
    Ok(match Method::parse(name)? {
        Method::Cobos {
            estimate,
            lambda,
            overrun,
            rollout,
            margin,
            hold,
            elapsed,
            future,
            joint,
            answers,
        } => {
            let estimate = match estimate {
                PlanEstimate::Mean => Estimate::Mean,
                PlanEstimate::Sample => {
                    Estimate::Seconds(per_option(job, &scenario.planning_samples()))
                }
                PlanEstimate::Quantile(q) => Estimate::Seconds(per_option(job, &quantiles(job, q))),
                PlanEstimate::Truth => Estimate::Seconds(per_option(job, &scenario.truth)),
            };
            Box::new(Cobos::new(CobosConfig {
                name: name.to_string(),
                params: PlanParams {
                    lambda,
                    tick: 1.0,
                    estimate,
                },
                budget: budget.time,
                node_limit: budget.nodes,
                replan_on_overrun: overrun,
                dispatch: if rollout == 0 {
                    Dispatch::FirstAvailable
                } else {
                    Dispatch::Rollout {
                        samples: rollout,
                        candidates: 6,
                        margin,
                    }
                },
                rollout_seed: draws::mix(
                    draws::CHOICES ^ scenario.tag ^ draws::mix(scenario.seeds.schedule),
                ),
                hold,
                elapsed,
                future,
                joint,
                answers,
                // The authors' planner model goes with their method's name, whatever its
                // settings; `cobos` plans in the spec's model.
                authors: name
                    .starts_with("cobos-paper")
                    .then_some(crate::executive::cobos::AuthorsModel::FULL),
            }))
        }
        Method::Ra => Box::new(Ra::new(draws::stream(
            draws::CHOICES,
            scenario.tag,
            scenario.seeds.schedule,
        ))),
        Method::Md => Box::new(Md::new(TaskDurations(scenario.planning_samples()))),
        Method::Da => Box::new(Da::new(TaskDurations(scenario.planning_samples()))),
    })
}

/// Agents named `human` first, as the paper's code serves them; `None` when there is none.
pub fn human_first(set: &TaskSet) -> Option<Vec<usize>> {
    let human = set.agent_index("human")?;
    let mut order = vec![human];
    order.extend((0..set.agents.len()).filter(|&a| a != human));
    Some(order)
}
