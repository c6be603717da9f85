//! `tandem bench solver`: solve-time percentiles and the share proven optimal, per group.

use std::time::Duration;

use crate::scheduler::{PlanParams, Problem, SolveSettings, Solver, Status, validate};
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
}

/// The default groups: the eight paper cases (seed 0) and `count` random instances per size.
pub fn default_groups(sizes: &[usize], count: usize, seed: u64) -> Vec<Group> {
    let mut groups = vec![Group {
        name: "paper cases 1-8".into(),
        sets: (1..=8).filter_map(|c| generate::case(c, seed)).collect(),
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

/// Nearest-rank percentile of sorted data.
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// Solves every instance of `group` single-threaded and summarises.
pub fn run_group(
    group: &Group,
    solver: &dyn Solver,
    params: &PlanParams,
    time_limit: Duration,
) -> Result<Row, String> {
    let mut times = Vec::new();
    let (mut proven, mut close, mut invalid) = (0, 0, 0);
    let mut worst_gap: f64 = 0.0;
    for set in &group.sets {
        let problem = Problem::new(set, params).map_err(|e| format!("{}: {e}", set.name))?;
        let settings = SolveSettings {
            time_limit,
            incumbent: None,
        };
        let sol = solver.solve(&problem, &settings);
        times.push(sol.solve_ms());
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
        median_ms: percentile(&times, 0.5),
        p90_ms: percentile(&times, 0.9),
        p99_ms: percentile(&times, 0.99),
        max_ms: times.last().copied().unwrap_or(f64::NAN),
        proven: proven as f64 / n,
        within_1pct: close as f64 / n,
        worst_gap,
        invalid,
    })
}

/// A Markdown table, as the README shows it.
pub fn table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| instances | n | median ms | p90 ms | p99 ms | max ms | proven optimal | proven or ≤1 % gap | worst gap |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        out += &format!(
            "| {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.0} % | {:.0} % | {:.2} % |\n",
            r.name,
            r.instances,
            r.median_ms,
            r.p90_ms,
            r.p99_ms,
            r.max_ms,
            100.0 * r.proven,
            100.0 * r.within_1pct,
            100.0 * r.worst_gap
        );
    }
    out
}
