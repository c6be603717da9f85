//! Lower bounds on the objective that any solver may report when it cannot prove optimality.

use super::Problem;

/// A bound valid for every schedule of `problem`, in objective units: the longest chain of
/// releases, executions and completions, plus the smallest possible penalty.
pub fn root_bound(problem: &Problem) -> i64 {
    let now = problem.now;
    let mut makespan = now;
    let mut penalty = 0;
    for t in &problem.tasks {
        // Earliest timing of each agent choice on its own; the task's length there is minimal too.
        let earliest = t
            .agents
            .iter()
            .map(|ta| (ta, t.times(ta, t.release(ta, now), now)));
        let end = earliest.clone().map(|(_, tt)| tt.end).min().unwrap_or(now);
        makespan = makespan.max(end);
        penalty += earliest
            .map(|(ta, tt)| ta.penalty * (tt.end - tt.start))
            .min()
            .unwrap_or(0);
    }
    Problem::objective_units(makespan, penalty)
}
