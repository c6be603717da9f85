//! The general CP model on huub (placeholder until written).

use super::{Problem, Solution, SolveSettings, Solver};

#[derive(Clone, Copy, Debug, Default)]
pub struct CpSolver;

impl Solver for CpSolver {
    fn name(&self) -> &'static str {
        "cp"
    }
    fn supports(&self, _problem: &Problem) -> bool {
        true
    }
    fn solve(&self, _problem: &Problem, _settings: &SolveSettings) -> Solution {
        Solution {
            status: super::Status::Unknown,
            schedule: None,
            objective: None,
            bound: 0,
            solve_time: std::time::Duration::ZERO,
            solver: "cp",
            stats: Default::default(),
        }
    }
}
