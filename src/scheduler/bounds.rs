//! Lower bounds on the objective that any solver may report when it cannot prove optimality.

use super::Problem;

/// A bound valid for every schedule of `problem`, in objective units: the longest chain of
/// releases, executions and completions, plus the smallest possible penalty.
pub fn root_bound(problem: &Problem) -> i64 {
    let now = problem.now;
    let mut makespan = now;
    let mut penalty = 0;
    for t in &problem.tasks {
        let best = t
            .agents
            .iter()
            .map(|ta| t.times(ta, t.release(ta, now), now).end)
            .min()
            .unwrap_or(now);
        makespan = makespan.max(best);
        penalty += t.agents.iter().map(|ta| ta.penalty * ta.total()).min().unwrap_or(0);
    }
    Problem::objective_units(makespan, penalty)
}
