//! How well a plan holds up: the plan executed as it stands ([`FixedPlan`]) in many episodes
//! of the task file's own model (durations from its mixtures, rejections from its
//! probabilities), and the makespans that gives.
//!
//! Episode `k` draws its durations and answers with sim and answer seed `k`, as the study's
//! episodes do, so the same plan and the same count give the same makespans on any machine.

use rayon::prelude::*;

use crate::executive::FixedPlan;
use crate::scheduler::Schedule;
use crate::stats;
use crate::task::TaskSet;

use super::{Response, Scenario, Seeds, SimError, WorldConfig, run};

/// The makespans of `episodes` executions of `plan` (ticks of `tick` seconds), in seconds, in
/// episode order.
pub fn makespans(
    set: &TaskSet,
    plan: &Schedule,
    tick: f64,
    episodes: u64,
) -> Result<Vec<f64>, SimError> {
    let config = WorldConfig {
        tick,
        // Room for durations far above the plan's, whatever the tick.
        max_ticks: plan.makespan().saturating_mul(1000).max(1_000_000),
        ..WorldConfig::default()
    };
    (0..episodes)
        .into_par_iter()
        .map(|k| {
            let seeds = Seeds {
                dist: 0,
                schedule: 0,
                sim: k,
                answer: k,
            };
            let scenario = Scenario::draw(set, 0, seeds, false, Response::Paper);
            let policy = Box::new(FixedPlan::new(plan.clone(), tick));
            run(&scenario, policy, &config).map(|e| e.makespan)
        })
        .collect()
}

/// The p10, p50 and p90 of `makespans` (NaN for none).
pub fn deciles(makespans: &[f64]) -> [f64; 3] {
    [0.1, 0.5, 0.9].map(|q| stats::quantile(makespans, q))
}
