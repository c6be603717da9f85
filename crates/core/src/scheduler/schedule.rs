//! Solver output: the schedule as plain data, and the solve's status and bound.

use serde_json::{Value, json};

use crate::task::AgentIdx;

use super::{OBJECTIVE_SCALE, Problem};

/// Phase boundaries of one task, in ticks: preparation `[start, execution_start)`, execution
/// `[execution_start, completion_start)`, completion `[completion_start, end)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct TaskTimes {
    pub agent: AgentIdx,
    pub start: i64,
    pub execution_start: i64,
    pub completion_start: i64,
    pub end: i64,
}

impl TaskTimes {
    /// The interval of phase `k` (0 preparation, 1 execution, 2 completion).
    pub fn phase(&self, k: usize) -> (i64, i64) {
        match k {
            0 => (self.start, self.execution_start),
            1 => (self.execution_start, self.completion_start),
            _ => (self.completion_start, self.end),
        }
    }
}

/// One timed allocation of every task, indexed like the problem's tasks.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Schedule {
    pub tasks: Vec<TaskTimes>,
}

impl Schedule {
    pub fn makespan(&self) -> i64 {
        self.tasks.iter().map(|t| t.end).max().unwrap_or(0)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// The schedule is proven optimal.
    Optimal,
    /// The time limit was hit; the schedule is the best found.
    Feasible,
    /// Proven: no schedule satisfies the rules.
    Infeasible,
    /// The time limit was hit before any schedule was found.
    Unknown,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Optimal => "optimal",
            Status::Feasible => "feasible",
            Status::Infeasible => "infeasible",
            Status::Unknown => "unknown",
        }
    }
}

/// What ended a solve. A search stopped by its node limit ends the same way on every machine;
/// one stopped by the wall clock does not, and a replay reproduces it from the node it
/// stopped at (see `executive::journal`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ended {
    /// The search ran to its end: the status is proven (optimal or infeasible).
    Complete,
    /// The node limit stopped the search at node `at`.
    NodeLimit { at: u64 },
    /// The wall-clock budget stopped the search at node `at`.
    WallCap { at: u64 },
}

impl Ended {
    pub fn name(self) -> &'static str {
        match self {
            Ended::Complete => "complete",
            Ended::NodeLimit { .. } => "node_limit",
            Ended::WallCap { .. } => "wall_cap",
        }
    }
}

/// Counters a solver reports about its search.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SearchStats {
    pub nodes: u64,
    pub solutions: u64,
}

/// The result of one solve.
#[derive(Clone, Debug)]
pub struct Solution {
    pub status: Status,
    pub schedule: Option<Schedule>,
    /// Objective of `schedule`, in objective units.
    pub objective: Option<i64>,
    /// Best proven lower bound on the objective, in objective units.
    pub bound: i64,
    pub solve_time: std::time::Duration,
    pub solver: &'static str,
    pub stats: SearchStats,
    pub ended: Ended,
}

impl Solution {
    pub fn makespan(&self) -> Option<i64> {
        self.schedule.as_ref().map(Schedule::makespan)
    }

    /// The objective in ticks.
    pub fn objective_ticks(&self) -> Option<f64> {
        self.objective.map(Problem::units_to_ticks)
    }

    /// The lower bound in ticks.
    pub fn lower_bound_ticks(&self) -> f64 {
        Problem::units_to_ticks(self.bound)
    }

    /// Relative gap between objective and bound (0 when proven).
    pub fn gap(&self) -> Option<f64> {
        self.objective
            .map(|o| (o - self.bound).max(0) as f64 / o.max(1) as f64)
    }

    pub fn solve_ms(&self) -> f64 {
        self.solve_time.as_secs_f64() * 1e3
    }

    /// The schedule output of the spec (`--json`).
    pub fn to_json(&self, problem: &Problem) -> Value {
        let round6 = |v: f64| (v * OBJECTIVE_SCALE as f64).round() / OBJECTIVE_SCALE as f64;
        let tasks: Vec<Value> = self
            .schedule
            .iter()
            .flat_map(|s| s.tasks.iter().enumerate())
            .map(|(i, t)| {
                json!({
                    "id": problem.tasks[i].id,
                    "agent": problem.agents[t.agent],
                    "preparation": [t.start, t.execution_start],
                    "execution": [t.execution_start, t.completion_start],
                    "completion": [t.completion_start, t.end],
                })
            })
            .collect();
        json!({
            "status": self.status.name(),
            "objective": self.objective_ticks().map(round6),
            "makespan": self.makespan(),
            // No finite bound exists for an infeasible problem.
            "lower_bound": (self.status != Status::Infeasible).then(|| round6(self.lower_bound_ticks())),
            "solve_ms": (self.solve_ms() * 1e3).round() / 1e3,
            "tick": problem.tick,
            "tasks": tasks,
        })
    }
}
