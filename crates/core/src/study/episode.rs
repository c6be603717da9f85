//! One study episode, and the paper's normaliser.

use std::time::Duration;

use crate::scheduler::exact::ExactSearch;
use crate::scheduler::{Estimate, PlanParams, Problem, SolveSettings, Solver, Status};
use crate::sim::draws::{self, per_option};
use crate::sim::{self, Scenario, Seeds, WorldConfig, methods};
use crate::task::generate;

use super::record::{EpisodeKey, EpisodeRecord};

/// What a makespan is normalised by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bound {
    /// The paper's code: CoBOS's plan at t = 0 with perfect knowledge of the durations and
    /// answers (see [`lower_bound`]). A true lower bound, and independent of the grid.
    Truth,
    /// The reference measurement's reading: the smallest first plan of `cobos-paper` with
    /// det_job over the grid's schedule seeds. It shrinks as more seeds are run.
    MinPlan,
}

/// The first plan's makespan of `cobos-paper` with det_job for one schedule seed.
pub fn paper_plan_makespan(
    case: u8,
    dist_seed: u64,
    schedule_seed: u64,
    sim_seed: u64,
    world: &WorldConfig,
    budget: methods::Budget,
) -> Option<f64> {
    use crate::executive::JobState;
    let set = generate::case(case, dist_seed)?;
    let tag = draws::case_scenario(case, dist_seed);
    let seeds = Seeds::paper(dist_seed, schedule_seed, sim_seed);
    let scenario = Scenario::draw(&set, tag, seeds, true, world.response);
    let mut policy = methods::build("cobos-paper", &scenario, budget).ok()?;
    let job = JobState::with_priority(scenario.job.clone(), methods::human_first(&set)?);
    policy.decide(&job, &[]);
    policy.stats().first_makespan
}

/// The paper's normaliser for a case, dist_seed and sim_seed: CoBOS's makespan at t = 0 with
/// perfect knowledge of the durations and of the human's answers (its code takes the plan of
/// the episode whose schedule seed equals the sim seed, which plans with the true durations).
pub fn lower_bound(
    case: u8,
    dist_seed: u64,
    sim_seed: u64,
    world: &WorldConfig,
) -> Option<(f64, bool)> {
    let set = generate::case(case, dist_seed)?;
    let tag = draws::case_scenario(case, dist_seed);
    let scenario = Scenario::draw(
        &set,
        tag,
        Seeds::paper(dist_seed, sim_seed, sim_seed),
        true,
        world.response,
    );
    let params = PlanParams {
        lambda: 0.0,
        tick: world.tick,
        estimate: Estimate::Seconds(per_option(&scenario.job, &scenario.truth)),
    };
    let problem = Problem::new(&scenario.job, &params).ok()?;
    // A fixed node budget keeps the bound the same on every machine.
    let solution = ExactSearch::default().solve(
        &problem,
        &SolveSettings {
            time_limit: Duration::from_secs(60),
            node_limit: Some(20_000_000),
            ..Default::default()
        },
    );
    let makespan = solution.makespan()? as f64 * world.tick;
    Some((makespan, solution.status == Status::Optimal))
}

/// What running an episode measured besides its record.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Solves {
    /// Every re-plan time, in milliseconds.
    pub ms: Vec<f64>,
    /// Re-plans the wall-clock cap stopped before their node limit.
    pub wall_capped: u32,
}

/// Runs one episode of the grid.
pub fn run_episode(
    key: &EpisodeKey,
    bound: f64,
    world: &WorldConfig,
    budget: methods::Budget,
) -> Result<(EpisodeRecord, Solves), String> {
    let label = || {
        format!(
            "case {} {} dist {} schedule {} sim {} det_job {}",
            key.case, key.method, key.dist_seed, key.schedule_seed, key.sim_seed, key.det_job
        )
    };
    let set = generate::case(key.case, key.dist_seed)
        .ok_or_else(|| format!("unknown case {}", key.case))?;
    let tag = draws::case_scenario(key.case, key.dist_seed);
    let seeds = Seeds::paper(key.dist_seed, key.schedule_seed, key.sim_seed);
    let scenario = Scenario::draw(&set, tag, seeds, key.det_job, world.response);
    let policy = methods::build(&key.method, &scenario, budget).map_err(|e| e.to_string())?;
    let mut world = world.clone();
    world.priority = methods::human_first(&set);
    let episode = sim::run(&scenario, policy, &world).map_err(|e| format!("{}: {e}", label()))?;
    let stats = episode.executive.policy().stats();
    let mut sorted = stats.solve_ms.clone();
    sorted.sort_by(f64::total_cmp);
    let record = EpisodeRecord {
        key: key.clone(),
        planned_makespan: stats.first_makespan,
        final_makespan: episode.makespan,
        normalized_makespan: episode.makespan / bound,
        rejections: episode.executive.job().rejections(),
        replans: stats.solve_ms.len() as u32,
        solve_ms_p50: if sorted.is_empty() {
            0.0
        } else {
            sorted[sorted.len() / 2]
        },
        solve_ms_max: sorted.last().copied().unwrap_or(0.0),
        wall_ms: episode.wall_ms,
    };
    Ok((
        record,
        Solves {
            ms: stats.solve_ms,
            wall_capped: stats.wall_capped,
        },
    ))
}
