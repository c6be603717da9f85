//! Exhaustive enumeration, the reference for tests on small instances.
//!
//! It assumes nothing about the problem's shape. For every allocation it enumerates every way
//! to order each conflicting pair (two tasks of one agent, two phases on one resource), times
//! each complete choice by longest paths over the difference constraints, and keeps the best.
//! Times only grow as constraints are added, so a partial choice whose objective already
//! reaches the best found is cut: the result is still the exact optimum. Exponential: keep
//! instances to about 8 tasks.

use super::{Problem, Schedule, TaskTimes};

/// The optimum objective (in units) and one optimal schedule, or `None` when infeasible.
pub fn brute_force(problem: &Problem) -> Option<(i64, Schedule)> {
    let n = problem.tasks.len();
    let options: Vec<Vec<usize>> = problem
        .tasks
        .iter()
        .map(|t| {
            (0..t.agents.len())
                .filter(|&o| t.observed.is_none_or(|obs| obs.agent == t.agents[o].agent))
                .collect()
        })
        .collect();
    let mut pick = vec![0usize; n];
    let mut best: Option<(i64, Schedule)> = None;
    loop {
        let alloc: Vec<usize> = (0..n).map(|i| options[i][pick[i]]).collect();
        enumerate_orders(problem, &alloc, &mut best);
        // Next allocation (odometer).
        let mut i = 0;
        while i < n {
            pick[i] += 1;
            if pick[i] < options[i].len() {
                break;
            }
            pick[i] = 0;
            i += 1;
        }
        if i == n {
            break;
        }
    }
    best
}

/// Time points per task: start, execution start, completion start, end. Node 0 is time zero.
fn node(task: usize, point: usize) -> usize {
    1 + 4 * task + point
}

struct Graph {
    edges: Vec<Vec<(usize, i64)>>,
    time: Vec<i64>,
    limit: i64,
}

impl Graph {
    /// Adds `t[to] >= t[from] + w` and restores longest paths; false on a positive cycle.
    fn add(&mut self, from: usize, to: usize, w: i64) -> bool {
        self.edges[from].push((to, w));
        let mut queue = vec![from];
        while let Some(u) = queue.pop() {
            for &(v, w) in &self.edges[u] {
                if self.time[u] + w > self.time[v] {
                    self.time[v] = self.time[u] + w;
                    if self.time[v] > self.limit {
                        return false;
                    }
                    queue.push(v);
                }
            }
        }
        true
    }

    fn fix(&mut self, at: usize, value: i64) -> bool {
        self.add(0, at, value) && self.add(at, 0, -value)
    }
}

/// A pair that must be ordered: interval (a0, a1) before (b0, b1), or the other way round.
struct Disjunction {
    a: (usize, usize),
    b: (usize, usize),
}

fn enumerate_orders(problem: &Problem, alloc: &[usize], best: &mut Option<(i64, Schedule)>) {
    let n = problem.tasks.len();
    let now = problem.now;
    let mut limit = now;
    let mut graph = Graph {
        edges: vec![Vec::new(); 1 + 4 * n],
        time: vec![0; 1 + 4 * n],
        limit: 0,
    };
    // Which phase starts are observed facts, and which phases can have a positive length.
    let mut fact = vec![[false; 3]; n];
    let mut positive = vec![[true; 3]; n];
    for (i, t) in problem.tasks.iter().enumerate() {
        let ta = &t.agents[alloc[i]];
        limit += ta.total();
        if let Some(o) = t.observed {
            for v in [Some(o.start), o.execution_start, o.completion_start, o.end]
                .into_iter()
                .flatten()
            {
                limit = limit.max(v + ta.total());
            }
        }
    }
    graph.limit = limit + 1;
    for (i, t) in problem.tasks.iter().enumerate() {
        let ta = &t.agents[alloc[i]];
        let [s, x, y, f] = [0, 1, 2, 3].map(|k| node(i, k));
        let pts = [s, x, y, f];
        let mut ok = true;
        match t.observed {
            None => {
                ok &= graph.add(0, s, now);
                for k in 0..3 {
                    ok &= graph.add(pts[k], pts[k + 1], ta.dur[k]);
                    ok &= graph.add(pts[k + 1], pts[k], -ta.dur[k]);
                    positive[i][k] = ta.dur[k] > 0;
                }
            }
            Some(o) => {
                let seen = [Some(o.start), o.execution_start, o.completion_start, o.end];
                for k in 0..4 {
                    if let Some(v) = seen[k] {
                        ok &= graph.fix(pts[k], v);
                    }
                }
                for k in 0..3 {
                    fact[i][k] = seen[k].is_some();
                    match (seen[k].is_some(), seen[k + 1].is_some()) {
                        (true, true) => positive[i][k] = seen[k + 1] > seen[k],
                        // A preparation under way lasts at least as planned and until now
                        // (its execution may wait for the area); an execution or completion
                        // under way ends as planned, or now if that has passed.
                        (true, false) if k == 0 => {
                            ok &= graph.add(pts[k], pts[k + 1], ta.dur[k]);
                            ok &= graph.add(0, pts[k + 1], now);
                        }
                        (true, false) => {
                            let started = seen[k].unwrap_or(0);
                            ok &= graph.fix(pts[k + 1], (started + ta.dur[k]).max(now));
                        }
                        _ => {
                            ok &= graph.add(pts[k], pts[k + 1], ta.dur[k]);
                            ok &= graph.add(pts[k + 1], pts[k], -ta.dur[k]);
                            positive[i][k] = ta.dur[k] > 0;
                        }
                    }
                }
            }
        }
        for &j in &t.after {
            if !fact[i][1] {
                ok &= graph.add(node(j, 2), x, 0);
            }
        }
        if !ok {
            return;
        }
    }
    let mut pairs = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let (ti, tj) = (&problem.tasks[i], &problem.tasks[j]);
            let span = |t: usize| (node(t, 0), node(t, 3));
            let any_positive = |t: usize| positive[t].iter().any(|&p| p);
            if ti.agents[alloc[i]].agent == tj.agents[alloc[j]].agent
                && !(fact[i][0] && fact[j][0])
                && any_positive(i)
                && any_positive(j)
            {
                pairs.push(Disjunction {
                    a: span(i),
                    b: span(j),
                });
            }
            for ki in 0..3 {
                for kj in 0..3 {
                    if ti.uses[ki] & tj.uses[kj] != 0
                        && !(fact[i][ki] && fact[j][kj])
                        && positive[i][ki]
                        && positive[j][kj]
                    {
                        pairs.push(Disjunction {
                            a: (node(i, ki), node(i, ki + 1)),
                            b: (node(j, kj), node(j, kj + 1)),
                        });
                    }
                }
            }
        }
    }
    search(problem, alloc, &mut graph, &pairs, 0, best);
}

fn objective(problem: &Problem, alloc: &[usize], time: &[i64]) -> i64 {
    let mut makespan = 0;
    let mut penalty = 0;
    for (i, t) in problem.tasks.iter().enumerate() {
        let (s, f) = (time[node(i, 0)], time[node(i, 3)]);
        makespan = makespan.max(f);
        penalty += t.agents[alloc[i]].penalty * (f - s);
    }
    Problem::objective_units(makespan, penalty)
}

fn search(
    problem: &Problem,
    alloc: &[usize],
    graph: &mut Graph,
    pairs: &[Disjunction],
    depth: usize,
    best: &mut Option<(i64, Schedule)>,
) {
    let obj = objective(problem, alloc, &graph.time);
    if best.as_ref().is_some_and(|(b, _)| obj >= *b) {
        return;
    }
    let Some(pair) = pairs.get(depth) else {
        let tasks = (0..problem.tasks.len())
            .map(|i| TaskTimes {
                agent: problem.tasks[i].agents[alloc[i]].agent,
                start: graph.time[node(i, 0)],
                execution_start: graph.time[node(i, 1)],
                completion_start: graph.time[node(i, 2)],
                end: graph.time[node(i, 3)],
            })
            .collect();
        *best = Some((obj, Schedule { tasks }));
        return;
    };
    for (first, second) in [(pair.a, pair.b), (pair.b, pair.a)] {
        let saved_time = graph.time.clone();
        let from = first.1;
        if graph.add(from, second.0, 0) {
            search(problem, alloc, graph, pairs, depth + 1, best);
        }
        graph.edges[from].pop();
        graph.time = saved_time;
    }
}
