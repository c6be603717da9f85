//! The scheduler: who does which subtask, in what order and when.
//!
//! [`Problem`] is the integer model of `docs/task-file.md` ("Scheduling semantics"),
//! built from a [`TaskSet`](crate::task::TaskSet), planning parameters and the frozen observed
//! past. Solvers implement [`Solver`]; [`validate`] checks any schedule independently of them.

pub mod bounds;
pub mod brute;
pub mod cp;
pub mod exact;
pub mod problem;
pub mod repair;
pub mod schedule;
pub mod validate;

pub use problem::{
    Estimate, Frozen, Observed, PlanParams, Problem, ProblemError, ProblemTask, TaskAgent,
};
pub use schedule::{Ended, Schedule, SearchStats, Solution, Status, TaskTimes};
pub use validate::{Evaluation, Violation, validate};

use std::time::Duration;

/// Objective units per tick. The objective `makespan + lambda * sum reject * (end - s)` is
/// computed exactly in integers: each task agent's penalty per tick is
/// `round(lambda * reject * OBJECTIVE_SCALE)`, so every solver and the validator agree to the
/// last unit.
pub const OBJECTIVE_SCALE: i64 = 1_000_000;

/// How a solve is run.
#[derive(Clone, Debug)]
pub struct SolveSettings {
    /// Wall-clock budget; the solver returns its best schedule and bound when it runs out. Where
    /// results must not depend on the machine it is only a safety cap behind `node_limit`.
    pub time_limit: Duration,
    /// A schedule to start from, such as the previous plan during online re-planning. It is used
    /// only if it is valid for the problem.
    pub incumbent: Option<Schedule>,
    /// A deterministic work budget: the dedicated search stops after this many nodes. A study
    /// that must reproduce bit for bit sets it well inside `time_limit`, so that the machine's
    /// speed never changes a result. Solvers without a node count ignore it.
    pub node_limit: Option<u64>,
}

impl Default for SolveSettings {
    fn default() -> Self {
        SolveSettings {
            time_limit: Duration::from_secs(1),
            incumbent: None,
            node_limit: None,
        }
    }
}

/// An exact solver of [`Problem`].
pub trait Solver: Send + Sync {
    fn name(&self) -> &'static str;
    /// Whether this solver handles the problem's shape (agents, resources, size).
    fn supports(&self, problem: &Problem) -> bool;
    /// Solves to proven optimality, or returns the best found within the time limit.
    fn solve(&self, problem: &Problem, settings: &SolveSettings) -> Solution;
}

/// The default: the dedicated exact search where the shape fits, otherwise the CP model.
#[derive(Clone, Copy, Debug, Default)]
pub struct AutoSolver;

impl Solver for AutoSolver {
    fn name(&self) -> &'static str {
        "auto"
    }

    fn supports(&self, _problem: &Problem) -> bool {
        true
    }

    fn solve(&self, problem: &Problem, settings: &SolveSettings) -> Solution {
        let fast = exact::ExactSearch { dominance: true };
        if fast.supports(problem) {
            fast.solve(problem, settings)
        } else {
            cp::CpSolver.solve(problem, settings)
        }
    }
}

/// Looks a solver up by its CLI name.
pub fn solver_by_name(name: &str) -> Option<Box<dyn Solver>> {
    match name {
        "auto" => Some(Box::new(AutoSolver)),
        "exact" => Some(Box::new(exact::ExactSearch { dominance: true })),
        "cp" => Some(Box::new(cp::CpSolver)),
        _ => None,
    }
}
