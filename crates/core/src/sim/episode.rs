//! One episode: the executive and the simulated world in a loop, from an empty cell until
//! the last task completes.

use std::time::Instant;

use crate::executive::{ExecError, Executive, Policy};
use crate::scheduler::TaskTimes;
use crate::task::{AgentIdx, TaskSet};

use super::draws::{self, AgentDurations, Answers, Response, Seeds};
use super::truth::Truth;
use super::world::{AreaRule, SimWorld, WorldError};

/// How the world behaves, apart from the seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldConfig {
    pub area: AreaRule,
    pub response: Response,
    /// Same-time changes and dispatch go in this agent order; `None` is the file's order.
    pub priority: Option<Vec<AgentIdx>>,
    /// Seconds per tick.
    pub tick: f64,
    /// An episode still running after this many ticks is stopped as stalled.
    pub max_ticks: i64,
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig {
            area: AreaRule::Reservation,
            response: Response::Paper,
            priority: None,
            tick: 1.0,
            max_ticks: 1_000_000,
        }
    }
}

/// Everything drawn for one episode before it starts.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The job as the executive and the world see it (det_job already applied).
    pub job: TaskSet,
    /// True seconds per task, agent and phase.
    pub truth: AgentDurations,
    pub answers: Answers,
    pub seeds: Seeds,
    pub det_job: bool,
    /// Names the streams (see [`draws::case_scenario`]).
    pub tag: u64,
    /// The planner's one duration sample when it is given (a truth file's `planner.tasks`)
    /// instead of drawn with the schedule seed.
    pub planner: Option<AgentDurations>,
}

impl Scenario {
    pub fn draw(set: &TaskSet, tag: u64, seeds: Seeds, det_job: bool, response: Response) -> Self {
        let truth = draws::durations(set, &mut draws::stream(draws::DURATIONS, tag, seeds.sim));
        let answers = draws::answers(
            set,
            response,
            &mut draws::stream(draws::ANSWERS, tag, seeds.answer),
        );
        let job = if det_job {
            draws::deterministic_job(set, &answers)
        } else {
            set.clone()
        };
        Scenario {
            job,
            truth,
            answers,
            seeds,
            det_job,
            tag,
            planner: None,
        }
    }

    /// The episode `truth` gives: its durations and the human's answers instead of draws, and
    /// its planner sample when it has one. Response times are still drawn with the answer seed.
    pub fn with_truth(
        set: &TaskSet,
        tag: u64,
        seeds: Seeds,
        det_job: bool,
        response: Response,
        truth: &Truth,
    ) -> Self {
        let mut answers = draws::answers(
            set,
            response,
            &mut draws::stream(draws::ANSWERS, tag, seeds.answer),
        );
        let human = set.agent_index("human");
        for (t, rejects) in answers.rejects.iter_mut().enumerate() {
            for (a, r) in rejects.iter_mut().enumerate() {
                *r = Some(a) == human && truth.human_rejects[t];
            }
        }
        let job = if det_job {
            draws::deterministic_job(set, &answers)
        } else {
            set.clone()
        };
        Scenario {
            job,
            truth: truth.durations.clone(),
            answers,
            seeds,
            det_job,
            tag,
            planner: truth.planner.clone(),
        }
    }

    /// The planner's duration samples for this episode: the given sample, or a draw with the
    /// schedule seed.
    pub fn planning_samples(&self) -> AgentDurations {
        if let Some(given) = &self.planner {
            return given.clone();
        }
        draws::durations(
            &self.job,
            &mut draws::stream(draws::DURATIONS, self.tag, self.seeds.schedule),
        )
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Executive(#[from] ExecError),
    #[error(transparent)]
    World(#[from] WorldError),
    #[error("the episode stalled at {at} s: no agent can make progress and nothing is pending")]
    Stalled { at: f64 },
    #[error("the episode did not finish within {0} ticks")]
    TooLong(i64),
}

/// What one episode did.
pub struct Episode {
    pub executive: Executive,
    /// Actual phase times per task, in ticks.
    pub actual: Vec<TaskTimes>,
    /// The first plan, if the policy plans.
    pub first_plan: Option<crate::scheduler::Schedule>,
    pub makespan: f64,
    pub wall_ms: f64,
}

/// Runs `policy` on `scenario` until every task is complete.
pub fn run(
    scenario: &Scenario,
    policy: Box<dyn Policy>,
    config: &WorldConfig,
) -> Result<Episode, SimError> {
    let started = Instant::now();
    let priority = config
        .priority
        .clone()
        .unwrap_or_else(|| (0..scenario.job.agents.len()).collect());
    let mut world = SimWorld::new(
        scenario.job.clone(),
        &scenario.truth,
        scenario.answers.clone(),
        config.response,
        config.area,
        config.tick,
        priority.clone(),
    );
    let mut executive = Executive::with_priority(scenario.job.clone(), policy, priority);
    let mut first_plan = None;
    let mut inbox = Vec::new();
    loop {
        let now = world.seconds(world.now());
        let decision = executive.update(now, &inbox)?;
        if first_plan.is_none() {
            first_plan = executive.policy().plan().cloned();
        }
        if executive.job().all_done() {
            break;
        }
        world.apply(&decision.commands)?;
        let t = world.now();
        // What the world saw at this tick reaches the executive at the next one, as in the
        // paper's tick loop.
        let mut next = world.next_change();
        if world.has_events() {
            next = Some(next.map_or(t + 1, |n| n.min(t + 1)));
        }
        if let Some(w) = decision.wake_at {
            let w = ((w / config.tick) - 1e-9).ceil() as i64;
            if w > t {
                next = Some(next.map_or(w, |n| n.min(w)));
            }
        }
        let Some(next) = next else {
            return Err(SimError::Stalled { at: now });
        };
        if next > config.max_ticks {
            return Err(SimError::TooLong(config.max_ticks));
        }
        world.advance_to(next.max(t + 1));
        inbox = world.take_events();
    }
    let makespan = executive.job().makespan().unwrap_or(0.0);
    let actual = world
        .actual()
        .iter()
        .map(|a| a.expect("every task completed, so every task started"))
        .collect();
    Ok(Episode {
        executive,
        actual,
        first_plan,
        makespan,
        wall_ms: started.elapsed().as_secs_f64() * 1e3,
    })
}
