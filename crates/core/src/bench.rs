//! `tandem bench solver`: solve-time percentiles and the share proven optimal, per group.

use std::time::Duration;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::scheduler::{Estimate, PlanParams, Problem, SolveSettings, Solver, Status, validate};
use crate::stats::quantile_sorted;
use crate::task::{TaskSet, generate};

/// One group of instances in the table.
pub struct Group {
    pub name: String,
    pub sets: Vec<TaskSet>,
}

/// One row of the table.
#[derive(Clone, Debug)]
pub struct Row {
    pub name: String,
    pub instances: usize,
    pub median_ms: f64,
    pub p90_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
    /// Share proven optimal.
    pub proven: f64,
    /// Share proven or within 1 % of the bound.
    pub within_1pct: f64,
    /// Largest relative gap between objective and bound.
    pub worst_gap: f64,
    /// Schedules the validator rejected (must be 0).
    pub invalid: usize,
    /// Largest time past the limit, in ms.
    pub overshoot_ms: f64,
    /// Search nodes over the group: a noise-free measure of the work done.
    pub nodes: u64,
}

/// The default groups: the eight paper cases (seed 0) and `count` random instances per size.
pub fn default_groups(sizes: &[usize], count: usize, seed: u64) -> Vec<Group> {
    // The study's instances: cases 1-6 and 8, ten distribution seeds each.
    let mut groups = vec![Group {
        name: "paper cases 1-6, 8 × 10 seeds".into(),
        sets: [1, 2, 3, 4, 5, 6, 8]
            .iter()
            .flat_map(|&c| (0..10).filter_map(move |d| generate::case(c, seed + d)))
            .collect(),
    }];
    for &n in sizes {
        groups.push(Group {
            name: format!("random {n} tasks"),
            sets: (0..count as u64)
                .map(|s| generate::random_instance(n, seed.wrapping_mul(1_000_003) + s))
                .collect(),
        });
    }
    groups
}

/// Which durations the benchmark plans with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Planning {
    /// Mixture means (the spec's default estimate).
    Mean,
    /// One seeded sample per task, agent and phase, as the paper's CP-SAT planned.
    Sample,
}

/// Solves every instance of `group` single-threaded and summarises.
pub fn run_group(
    group: &Group,
    solver: &dyn Solver,
    params: &PlanParams,
    planning: Planning,
    seed: u64,
    time_limit: Duration,
) -> Result<Row, String> {
    let mut times = Vec::new();
    let (mut proven, mut close, mut invalid) = (0, 0, 0);
    let mut worst_gap: f64 = 0.0;
    let mut overshoot = f64::NEG_INFINITY;
    let mut nodes = 0;
    for (i, set) in group.sets.iter().enumerate() {
        let mut params = params.clone();
        if planning == Planning::Sample {
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (i as u64).wrapping_mul(0x9e37_79b9));
            params.estimate = Estimate::Seconds(set.sample_durations(&mut rng));
        }
        let problem = Problem::new(set, &params).map_err(|e| format!("{}: {e}", set.name))?;
        let settings = SolveSettings {
            time_limit,
            ..Default::default()
        };
        let sol = solver.solve(&problem, &settings);
        times.push(sol.solve_ms());
        nodes += sol.stats.nodes;
        overshoot = overshoot.max(sol.solve_ms() - time_limit.as_secs_f64() * 1e3);
        if let Some(s) = &sol.schedule
            && validate(&problem, s).is_err()
        {
            invalid += 1;
        }
        let gap = sol.gap().unwrap_or(1.0);
        worst_gap = worst_gap.max(gap);
        if sol.status == Status::Optimal {
            proven += 1;
        }
        if sol.status == Status::Optimal || gap <= 0.01 {
            close += 1;
        }
    }
    times.sort_by(f64::total_cmp);
    let n = group.sets.len().max(1) as f64;
    Ok(Row {
        name: group.name.clone(),
        instances: group.sets.len(),
        median_ms: quantile_sorted(&times, 0.5),
        p90_ms: quantile_sorted(&times, 0.9),
        p99_ms: quantile_sorted(&times, 0.99),
        max_ms: times.last().copied().unwrap_or(f64::NAN),
        proven: proven as f64 / n,
        within_1pct: close as f64 / n,
        worst_gap,
        invalid,
        overshoot_ms: overshoot.max(0.0),
        nodes,
    })
}

/// A Markdown table, as the README shows it.
pub fn table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| instances | n | median ms | p90 ms | p99 ms | max ms | proven optimal | proven or ≤1 % gap | worst gap | past limit ms | nodes |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        out += &format!(
            "| {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} % | {:.1} % | {:.2} % | {:.1} | {} |\n",
            r.name,
            r.instances,
            r.median_ms,
            r.p90_ms,
            r.p99_ms,
            r.max_ms,
            100.0 * r.proven,
            100.0 * r.within_1pct,
            100.0 * r.worst_gap,
            r.overshoot_ms,
            r.nodes
        );
    }
    out
}
