//! Every random draw of an episode, each from its own seeded stream.
//!
//! A stream is named by a domain (durations, answers, choices), the scenario (case and
//! dist_seed, or 0 for a task file) and a seed. Durations drawn with seed s are the same
//! whether the simulation draws them as the truth (sim_seed = s) or the planner draws them as
//! its estimate (schedule_seed = s). The paper's code has the same property, and its metric
//! relies on it: schedule_seed 0 plans with the true durations of sim_seed 0.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use crate::task::AgentDurations;
use crate::task::{PerPhase, TaskSet};

/// Stream domains.
pub const DURATIONS: u64 = 0x6475_7261;
pub const ANSWERS: u64 = 0x616e_7377;
pub const CHOICES: u64 = 0x6368_6f69;

/// The seeds of one episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Seeds {
    /// Draws the task set (paper cases; unused for a task file).
    pub dist: u64,
    /// Draws the planner's duration samples and the random baseline's picks.
    pub schedule: u64,
    /// Draws the true durations.
    pub sim: u64,
    /// Draws the human's answers and response times.
    pub answer: u64,
}

impl Seeds {
    /// The paper's convention: the answers come from the simulation's seed.
    pub fn paper(dist: u64, schedule: u64, sim: u64) -> Seeds {
        Seeds {
            dist,
            schedule,
            sim,
            answer: sim,
        }
    }
}

pub fn mix(mut z: u64) -> u64 {
    // splitmix64's finaliser: nearby seeds give unrelated streams.
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The stream of `domain` for `scenario` and `seed`.
pub fn stream(domain: u64, scenario: u64, seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(mix(domain ^ mix(scenario ^ mix(seed))))
}

/// A scenario tag for paper case `case` drawn with `dist_seed`.
pub fn case_scenario(case: u8, dist_seed: u64) -> u64 {
    (case as u64) << 56 ^ dist_seed
}

/// One duration sample per task, agent and phase: per task, each agent in turn, phases in
/// order. An agent that may not do a task still draws (from the task's first option), so that
/// the stream stays aligned when options change (det_job, rejections).
pub fn durations(set: &TaskSet, rng: &mut ChaCha8Rng) -> AgentDurations {
    set.tasks
        .iter()
        .map(|task| {
            (0..set.agents.len())
                .map(|agent| {
                    let option = task.option_for(agent).unwrap_or(&task.options[0]);
                    [0, 1, 2].map(|k| option.duration[k].sample(rng))
                })
                .collect()
        })
        .collect()
}

/// The durations table of `by_agent` in each task's option order, as
/// [`Estimate::Seconds`](crate::scheduler::Estimate::Seconds) wants it.
pub fn per_option(set: &TaskSet, by_agent: &AgentDurations) -> Vec<Vec<PerPhase<f64>>> {
    set.tasks
        .iter()
        .enumerate()
        .map(|(t, task)| task.options.iter().map(|o| by_agent[t][o.agent]).collect())
        .collect()
}

/// How long the human takes to answer an offer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Response {
    /// As the paper's code behaves: an acceptance costs no time and a rejection one tick
    /// (its response-time draw is never read).
    Paper,
    /// A uniform whole number of seconds in `[min, max)` per task, as the paper describes.
    Uniform { min: u32, max: u32 },
}

/// What the human will answer, drawn before the episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Answers {
    /// `rejects[task][agent]`: whether the agent declines the task when offered.
    pub rejects: Vec<Vec<bool>>,
    /// Seconds from offer to answer, per task.
    pub delay: Vec<f64>,
}

/// One Bernoulli draw per task and agent with the option's rejection probability, then one
/// response time per task.
pub fn answers(set: &TaskSet, response: Response, rng: &mut ChaCha8Rng) -> Answers {
    let rejects = set
        .tasks
        .iter()
        .map(|task| {
            (0..set.agents.len())
                .map(|agent| {
                    let u: f64 = rng.random();
                    task.option_for(agent).is_some_and(|o| u < o.reject)
                })
                .collect()
        })
        .collect();
    let delay = set
        .tasks
        .iter()
        .map(|_| match response {
            Response::Paper => 0.0,
            Response::Uniform { min, max } => rng.random_range(min..max.max(min + 1)) as f64,
        })
        .collect();
    Answers { rejects, delay }
}

/// The job with perfect knowledge of the answers (the paper's det_job): an option its agent
/// would reject is removed when another remains, and nobody is asked any more.
pub fn deterministic_job(set: &TaskSet, answers: &Answers) -> TaskSet {
    let mut job = set.clone();
    for (t, task) in job.tasks.iter_mut().enumerate() {
        if task.options.iter().any(|o| !answers.rejects[t][o.agent]) {
            task.options.retain(|o| !answers.rejects[t][o.agent]);
        }
        for o in &mut task.options {
            o.reject = 0.0;
        }
    }
    job
}
