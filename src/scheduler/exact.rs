//! The dedicated exact search (placeholder until written).

use super::{Problem, Solution, SolveSettings, Solver};

#[derive(Clone, Copy, Debug, Default)]
pub struct ExactSearch;

impl Solver for ExactSearch {
    fn name(&self) -> &'static str {
        "exact"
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
            solver: "exact",
            stats: Default::default(),
        }
    }
}
