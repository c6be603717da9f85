//! A greedy schedule that keeps the order of a previous plan: the warm start of an online
//! re-plan and the executive's fallback when the solver misses its budget.
//!
//! Serial schedule generation: observed facts first, then the tasks in progress, then the rest
//! in the previous plan's order of execution start (kept topological); each task goes to its
//! planned agent if still allowed (else the agent that finishes it first) and at the earliest
//! execution start that conflicts with nothing placed before it.

use super::{Problem, ProblemTask, Schedule, TaskAgent, TaskTimes, validate};

/// Reserved intervals of one agent or resource.
#[derive(Default, Clone)]
struct Busy(Vec<(i64, i64)>);

impl Busy {
    /// The end of the first reserved interval that overlaps `[a, b)`, if any.
    fn conflict(&self, a: i64, b: i64) -> Option<i64> {
        if a >= b {
            return None;
        }
        self.0
            .iter()
            .filter(|&&(s, e)| s < b && a < e)
            .map(|&(_, e)| e)
            .max()
    }

    fn reserve(&mut self, a: i64, b: i64) {
        if a < b {
            self.0.push((a, b));
        }
    }
}

struct Placer<'a> {
    problem: &'a Problem,
    agents: Vec<Busy>,
    resources: Vec<Busy>,
    placed: Vec<Option<TaskTimes>>,
}

impl Placer<'_> {
    /// Earliest conflict-free times of `task` on `ta`, or `None` if none is found.
    fn earliest(&self, task: &ProblemTask, ta: &TaskAgent) -> Option<TaskTimes> {
        let now = self.problem.now;
        let mut x = task.release(ta, now);
        for &p in &task.after {
            let pred = self.placed[p]?;
            x = x.max(pred.completion_start);
            if self.problem.start_after_predecessors && task.observed.is_none() {
                x = x.max(pred.start + ta.dur[0]);
            }
        }
        // Each round moves x past one conflict; the number of intervals bounds the rounds.
        let limit = 4 * (self.problem.tasks.len() + 1) * (self.resources.len() + 2);
        for _ in 0..limit {
            let t = task.times(ta, x, now);
            let mut shift = 0;
            if let Some(e) = self.agents[ta.agent].conflict(t.start, t.end) {
                shift = shift.max(e - t.start);
            }
            for k in 0..3 {
                let (a, b) = t.phase(k);
                for r in 0..self.resources.len() {
                    if task.uses[k] >> r & 1 == 1
                        && let Some(e) = self.resources[r].conflict(a, b)
                    {
                        shift = shift.max(e - a);
                    }
                }
            }
            if shift == 0 {
                return Some(t);
            }
            if task.execution_observed() {
                return None;
            }
            x += shift;
        }
        None
    }

    fn reserve(&mut self, i: usize, t: TaskTimes) {
        let task = &self.problem.tasks[i];
        self.agents[t.agent].reserve(t.start, t.end);
        for k in 0..3 {
            let (a, b) = t.phase(k);
            for r in 0..self.resources.len() {
                if task.uses[k] >> r & 1 == 1 {
                    self.resources[r].reserve(a, b);
                }
            }
        }
        self.placed[i] = Some(t);
    }
}

/// A valid schedule in the order of `hint` (or in index order without one), or `None` when
/// the greedy pass finds none.
pub fn serial(problem: &Problem, hint: Option<&Schedule>) -> Option<Schedule> {
    let n = problem.tasks.len();
    let hint = hint.filter(|h| h.tasks.len() == n);
    let mut placer = Placer {
        problem,
        agents: vec![Busy::default(); problem.agents.len()],
        resources: vec![Busy::default(); problem.resources.len()],
        placed: vec![None; n],
    };
    let now = problem.now;
    // Facts and tasks in progress first; they keep their agents.
    let mut order: Vec<usize> = (0..n)
        .filter(|&i| problem.tasks[i].observed.is_some())
        .collect();
    // Facts, then tasks in preparation by when they started: the earlier starter has the
    // area first, as in the cell.
    order.sort_by_key(|&i| {
        let t = &problem.tasks[i];
        (
            !t.execution_observed(),
            t.observed.map_or(0, |o| o.start),
            i,
        )
    });
    for &i in &order {
        let task = &problem.tasks[i];
        let obs = task.observed?;
        let ta = task.agent(obs.agent)?;
        let t = if task.execution_observed() {
            task.times(ta, 0, now)
        } else {
            placer.earliest(task, ta)?
        };
        placer.reserve(i, t);
    }
    // The rest by the hint's execution start, predecessors first.
    let key = |i: usize| hint.map_or(0, |h| h.tasks[i].execution_start);
    let mut left: Vec<usize> = (0..n).filter(|&i| placer.placed[i].is_none()).collect();
    while !left.is_empty() {
        let pos = left
            .iter()
            .enumerate()
            .filter(|&(_, &i)| {
                problem.tasks[i]
                    .after
                    .iter()
                    .all(|&p| placer.placed[p].is_some())
            })
            .min_by_key(|&(_, &i)| (key(i), i))
            .map(|(pos, _)| pos)?;
        let i = left.swap_remove(pos);
        let task = &problem.tasks[i];
        let planned = hint.and_then(|h| task.agent(h.tasks[i].agent));
        let t = match planned {
            Some(ta) => placer.earliest(task, ta)?,
            None => task
                .agents
                .iter()
                .filter_map(|ta| placer.earliest(task, ta))
                .min_by_key(|t| (t.end, t.agent))?,
        };
        placer.reserve(i, t);
    }
    let schedule = Schedule {
        tasks: placer.placed.into_iter().collect::<Option<Vec<_>>>()?,
    };
    validate(problem, &schedule).ok().map(|_| schedule)
}
