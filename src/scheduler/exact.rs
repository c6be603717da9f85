//! The dedicated exact search for the shape of the paper's cell: a few agents and one shared
//! execution area that every execution phase occupies.
//!
//! Because every execution shares one area, the executions form a sequence, and that sequence
//! fixes every other order too: per agent, tasks run in execution order; for two phases on a
//! common resource, the one of the earlier task comes first (the one pair the sequence leaves
//! open, a completion before a later task's preparation on the same resource, is excluded by
//! [`ExactSearch::supports`]). Given the sequence and the agents, the earliest schedule is a
//! longest path, built one task at a time. So the search branches on (next task, its agent),
//! times it at once, and prunes with:
//! - lower bounds: the area's remaining work, agent loads (with a fractional split of the
//!   allocatable tasks between two agents), and heads plus tails along precedence chains;
//! - dominance: two partial schedules of the same task set are compared on (agent free times,
//!   resource free times, penalty); one that is no better anywhere is dropped.
//! Depth-first, children in bound order, so the first dive is a good list schedule and later
//! ones improve it. The subtree bounds it returns make the reported lower bound exact.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::time::Instant;

use super::{
    Problem, Schedule, SearchStats, Solution, SolveSettings, Solver, Status, TaskTimes, bounds,
    validate,
};

/// At most this many agents and resources in the fast path (the spec allows 8 agents).
const MAX_AGENTS: usize = 8;
const MAX_RESOURCES: usize = 8;
/// Bit sets of tasks are u128.
const MAX_TASKS: usize = 128;
/// Stored partial schedules; past this the table stops growing (the search stays exact).
const MEMO_CAPACITY: usize = 3_000_000;
const INF: i64 = i64::MAX / 4;

/// The dedicated branch-and-bound search. See the module documentation.
#[derive(Clone, Copy, Debug)]
pub struct ExactSearch {
    /// Whether to compare partial schedules of the same task set (on by default).
    pub dominance: bool,
}

impl Default for ExactSearch {
    fn default() -> Self {
        ExactSearch { dominance: true }
    }
}

impl Solver for ExactSearch {
    fn name(&self) -> &'static str {
        "exact"
    }

    fn supports(&self, problem: &Problem) -> bool {
        Shape::of(problem).is_some()
    }

    fn solve(&self, problem: &Problem, settings: &SolveSettings) -> Solution {
        let started = Instant::now();
        let deadline = started + settings.time_limit;
        let Some(shape) = Shape::of(problem) else {
            // Not our shape: hand over to the general model.
            return super::cp::CpSolver.solve(problem, settings);
        };
        let mut search = match Search::new(problem, shape, deadline, self.dominance) {
            Ok(s) => s,
            Err(Infeasible) => {
                return Solution {
                    status: Status::Infeasible,
                    schedule: None,
                    objective: None,
                    bound: INF,
                    solve_time: started.elapsed(),
                    solver: "exact",
                    stats: SearchStats::default(),
                };
            }
        };
        if let Some(inc) = &settings.incumbent
            && let Ok(eval) = validate(problem, inc)
        {
            search.best = Some((eval.objective, inc.clone()));
        }
        let root = search.root.clone();
        let bound = search.dfs(&root, 0);
        let timed_out = search.timed_out;
        let stats = SearchStats {
            nodes: search.nodes,
            solutions: search.solutions,
        };
        let best = search.best.take();
        let root_bound = bounds::root_bound(problem);
        let (status, schedule, objective, bound) = match best {
            Some((obj, sched)) => {
                let bound = bound.min(obj).max(root_bound.min(obj));
                let status = if !timed_out || bound >= obj {
                    Status::Optimal
                } else {
                    Status::Feasible
                };
                let bound = if status == Status::Optimal { obj } else { bound };
                (status, Some(sched), Some(obj), bound)
            }
            None if timed_out => (Status::Unknown, None, None, bound.max(root_bound)),
            None => (Status::Infeasible, None, None, INF),
        };
        debug_assert!(
            schedule
                .as_ref()
                .is_none_or(|s| validate(problem, s).map(|e| Some(e.objective)) == Ok(objective)),
            "exact search produced a schedule the validator rejects"
        );
        Solution {
            status,
            schedule,
            objective,
            bound,
            solve_time: started.elapsed(),
            solver: "exact",
            stats,
        }
    }
}

/// What the fast path needs to know about the problem's resources.
#[derive(Clone, Copy, Debug)]
struct Shape {
    /// The resource every undecided execution occupies.
    area: usize,
}

impl Shape {
    fn of(problem: &Problem) -> Option<Shape> {
        if problem.tasks.len() > MAX_TASKS
            || problem.agents.len() > MAX_AGENTS
            || problem.resources.len() > MAX_RESOURCES
        {
            return None;
        }
        let open: Vec<_> = problem
            .tasks
            .iter()
            .filter(|t| !t.execution_observed())
            .collect();
        let mut common = u64::MAX >> (64 - problem.resources.len().max(1));
        if problem.resources.is_empty() {
            common = 0;
        }
        for t in &open {
            common &= t.uses[1];
            if t.agents.iter().any(|ta| ta.dur[1] < 1) {
                return None;
            }
        }
        if common == 0 && !open.is_empty() {
            return None;
        }
        // A resource used both by a completion and by a preparation would leave that pair's
        // order open.
        let prep = problem.tasks.iter().fold(0, |m, t| m | t.uses[0]);
        let comp = problem.tasks.iter().fold(0, |m, t| m | t.uses[2]);
        if prep & comp != 0 {
            return None;
        }
        Some(Shape {
            area: common.trailing_zeros().min(63) as usize,
        })
    }
}

struct Infeasible;

/// One agent choice of an undecided task, flattened for the inner loop.
#[derive(Clone, Copy, Debug)]
struct Choice {
    agent: usize,
    /// Index into the problem task's `agents`.
    option: usize,
    dur: [i64; 3],
    penalty: i64,
    /// Earliest execution start from the task alone (release, observation, fixed predecessors).
    release: i64,
}

#[derive(Clone, Debug)]
struct Open {
    task: usize,
    choices: Vec<Choice>,
    /// Undecided predecessors, as a bit set over open indices.
    preds: u128,
    uses: [u64; 3],
    /// In preparation: the start is observed, the execution start is still a decision.
    holder: bool,
    /// Observed start (holders only).
    observed_start: i64,
    /// Shortest execution-plus-completion to the end of the schedule along successors.
    tail: i64,
    min_exec: i64,
    min_completion: i64,
}

#[derive(Clone, Debug, PartialEq, Eq)]
struct Node {
    placed: u128,
    agent_free: [i64; MAX_AGENTS],
    resource_free: [i64; MAX_RESOURCES],
    penalty: i64,
    /// x (execution start) and choice per open task; set once placed.
    x: Vec<i64>,
    choice: Vec<u8>,
}

struct Search<'a> {
    problem: &'a Problem,
    shape: Shape,
    open: Vec<Open>,
    /// Fixed times of the tasks whose execution was observed.
    fixed: Vec<Option<TaskTimes>>,
    root: Node,
    /// Per agent, the open task that is under way on it (must be placed first).
    agent_holder: [u128; MAX_AGENTS],
    /// Per resource, the open tasks whose observed preparation holds it.
    resource_holders: [u128; MAX_RESOURCES],
    /// Open tasks, predecessors first.
    order: Vec<usize>,
    n_agents: usize,
    n_resources: usize,
    best: Option<(i64, Schedule)>,
    memo: Memo,
    deadline: Instant,
    timed_out: bool,
    nodes: u64,
    solutions: u64,
    dominance: bool,
}

impl<'a> Search<'a> {
    fn new(
        problem: &'a Problem,
        shape: Shape,
        deadline: Instant,
        dominance: bool,
    ) -> Result<Search<'a>, Infeasible> {
        let now = problem.now;
        let fixed: Vec<Option<TaskTimes>> = problem
            .tasks
            .iter()
            .map(|t| {
                let obs = t.observed.filter(|o| o.execution_start.is_some())?;
                let ta = t.agent(obs.agent)?;
                Some(t.times(ta, 0, now))
            })
            .collect();
        let open_of: Vec<Option<usize>> = {
            let mut k = 0;
            fixed
                .iter()
                .map(|f| {
                    f.is_none().then(|| {
                        k += 1;
                        k - 1
                    })
                })
                .collect()
        };
        let mut agent_free = [0i64; MAX_AGENTS];
        let mut resource_free = [0i64; MAX_RESOURCES];
        let mut fixed_phases: Vec<(u64, (i64, i64), bool)> = Vec::new();
        for (i, f) in fixed.iter().enumerate() {
            let Some(tt) = f else { continue };
            let t = &problem.tasks[i];
            agent_free[tt.agent] = agent_free[tt.agent].max(tt.end);
            let obs = t.observed.expect("fixed tasks are observed");
            let seen = [true, true, obs.completion_start.is_some()];
            for k in 0..3 {
                let (a, b) = tt.phase(k);
                if b > a && t.uses[k] != 0 {
                    fixed_phases.push((t.uses[k], (a, b), seen[k]));
                    for r in bits(t.uses[k]) {
                        resource_free[r] = resource_free[r].max(b);
                    }
                }
            }
        }
        // A forced (unobserved) phase of an observed task may collide with another fixed phase.
        for (a, pa) in fixed_phases.iter().enumerate() {
            for pb in &fixed_phases[a + 1..] {
                let both_facts = pa.2 && pb.2;
                if !both_facts && pa.0 & pb.0 != 0 && pa.1.0.max(pb.1.0) < pa.1.1.min(pb.1.1) {
                    return Err(Infeasible);
                }
            }
        }
        let mut agent_holder = [0u128; MAX_AGENTS];
        let mut resource_holders = [0u128; MAX_RESOURCES];
        let mut open = Vec::new();
        for (i, t) in problem.tasks.iter().enumerate() {
            if fixed[i].is_some() {
                continue;
            }
            let k = open.len();
            let holder = t.observed.is_some();
            let fixed_ready = t
                .after
                .iter()
                .filter_map(|&j| fixed[j].map(|f| f.completion_start))
                .max()
                .unwrap_or(0);
            let mut preds = 0u128;
            for &j in &t.after {
                if let Some(oj) = open_of[j] {
                    preds |= 1 << oj;
                }
            }
            let choices: Vec<Choice> = t
                .agents
                .iter()
                .filter(|ta| t.observed.is_none_or(|o| o.agent == ta.agent))
                .map(|ta| Choice {
                    agent: ta.agent,
                    option: ta.option,
                    dur: ta.dur,
                    penalty: ta.penalty,
                    release: t.release(ta, now).max(fixed_ready),
                })
                .collect();
            let mut observed_start = 0;
            if let Some(obs) = t.observed {
                agent_holder[obs.agent] |= 1 << k;
                for r in bits(t.uses[0]) {
                    resource_holders[r] |= 1 << k;
                }
                observed_start = obs.start;
            }
            open.push(Open {
                task: i,
                min_exec: choices.iter().map(|c| c.dur[1]).min().unwrap_or(0),
                min_completion: choices.iter().map(|c| c.dur[2]).min().unwrap_or(0),
                choices,
                preds,
                uses: t.uses,
                holder,
                observed_start,
                tail: 0,
            });
        }
        // Tails along successors, in reverse topological order (preds point backwards).
        let order = topological(&open).ok_or(Infeasible)?;
        for &k in order.iter().rev() {
            let own = open[k].min_exec + open[k].min_completion;
            let succ = (0..open.len())
                .filter(|&s| open[s].preds >> k & 1 == 1)
                .map(|s| open[k].min_exec + open[s].tail)
                .max()
                .unwrap_or(0);
            open[k].tail = own.max(succ);
        }
        let m = open.len();
        let root = Node {
            placed: 0,
            agent_free,
            resource_free,
            penalty: 0,
            x: vec![0; m],
            choice: vec![0; m],
        };
        Ok(Search {
            problem,
            shape,
            open,
            fixed,
            root,
            agent_holder,
            resource_holders,
            order,
            n_agents: problem.agents.len(),
            n_resources: problem.resources.len(),
            best: None,
            memo: Memo::default(),
            deadline,
            timed_out: false,
            nodes: 0,
            solutions: 0,
            dominance,
        })
    }

    fn all_placed(&self) -> u128 {
        if self.open.len() == 128 {
            u128::MAX
        } else {
            (1u128 << self.open.len()) - 1
        }
    }

    /// The earliest execution start for open task `k` on `choice` after `node`, if allowed.
    fn place(&self, node: &Node, k: usize, choice: &Choice) -> Option<i64> {
        let o = &self.open[k];
        let others = node.placed | 1 << k;
        let [p, e, c] = choice.dur;
        let mut x = choice.release;
        if o.holder {
            // Its preparation is under way; it is first on its agent already.
        } else {
            if self.agent_holder[choice.agent] & !others != 0 {
                return None;
            }
            x = x.max(node.agent_free[choice.agent] + p);
        }
        for (phase, offset) in [(0usize, p), (1, 0), (2, -e)] {
            let len = [p, e, c][phase];
            if len == 0 || (phase == 0 && o.holder) {
                continue;
            }
            for r in bits(o.uses[phase]) {
                if self.resource_holders[r] & !others != 0 {
                    return None;
                }
                x = x.max(node.resource_free[r] + offset);
            }
        }
        Some(x)
    }

    fn child(&self, node: &Node, k: usize, ci: usize, x: i64) -> Node {
        let o = &self.open[k];
        let ch = &o.choices[ci];
        let task = &self.problem.tasks[o.task];
        let ta = &task.agents[ch.option];
        let tt = task.times(ta, x, self.problem.now);
        let mut next = node.clone();
        next.placed |= 1 << k;
        next.x[k] = x;
        next.choice[k] = ci as u8;
        next.agent_free[ch.agent] = tt.end;
        for phase in 0..3 {
            let (a, b) = tt.phase(phase);
            let fact = phase == 0 && o.holder;
            if b > a || fact {
                for r in bits(o.uses[phase]) {
                    next.resource_free[r] = next.resource_free[r].max(b);
                }
            }
        }
        next.penalty += ch.penalty * (tt.end - tt.start);
        next
    }

    /// A lower bound in objective units on every completion of `node`.
    fn lower_bound(&self, node: &Node) -> i64 {
        let unplaced = self.all_placed() & !node.placed;
        let now = self.problem.now;
        let makespan_now = node.agent_free[..self.n_agents]
            .iter()
            .copied()
            .max()
            .unwrap_or(0);
        let mut makespan = makespan_now.max(now);
        let mut penalty = node.penalty;
        // Area: remaining executions back to back, then the shortest completion.
        let area = self.shape.area;
        let area_free = if self.resource_holders[area] & unplaced != 0 {
            now
        } else {
            node.resource_free[area].max(now)
        };
        let mut area_work = 0;
        let mut min_tail = INF;
        // Agent loads: base plus fixed work; allocatable work kept aside.
        let mut load = [0i64; MAX_AGENTS];
        for a in 0..self.n_agents {
            load[a] = node.agent_free[a].max(now);
        }
        // An agent with a task under way starts its remaining work with that task.
        for &k in &self.order {
            let o = &self.open[k];
            if o.holder && unplaced >> k & 1 == 1 {
                let ch = &o.choices[0];
                load[ch.agent] = ch.release + ch.dur[1] + ch.dur[2];
            }
        }
        let mut flexible: Vec<(i64, i64)> = Vec::new();
        let mut flexible_min_sum = 0;
        let two_agents = self.n_agents == 2;
        // Heads: earliest execution starts, predecessors first.
        let mut head = [0i64; MAX_TASKS];
        for &k in &self.order {
            let o = &self.open[k];
            if unplaced >> k & 1 == 0 {
                continue;
            }
            area_work += o.min_exec;
            min_tail = min_tail.min(o.min_completion);
            let mut best_pen = INF;
            let mut work = [INF; MAX_AGENTS];
            let mut release = INF;
            for ch in &o.choices {
                let len = if o.holder {
                    ch.release + ch.dur[1] + ch.dur[2] - o.observed_start
                } else {
                    ch.dur.iter().sum()
                };
                best_pen = best_pen.min(ch.penalty * len);
                work[ch.agent] = work[ch.agent].min(len);
                release = release.min(ch.release);
            }
            penalty += best_pen;
            if o.holder {
                // Counted in the agent's base above.
            } else if o.choices.len() == 1 {
                let a = o.choices[0].agent;
                load[a] += work[a];
            } else if two_agents && work[0] < INF && work[1] < INF {
                flexible.push((work[0], work[1]));
            } else {
                flexible_min_sum += work[..self.n_agents].iter().copied().min().unwrap_or(0);
            }
            let mut h = release.max(area_free);
            let mut preds = o.preds & unplaced;
            while preds != 0 {
                let j = preds.trailing_zeros() as usize;
                preds &= preds - 1;
                h = h.max(head[j] + self.open[j].min_exec);
            }
            head[k] = h;
            makespan = makespan.max(h + o.tail);
        }
        if unplaced != 0 {
            makespan = makespan.max(area_free + area_work + min_tail);
        }
        let agents_max = load[..self.n_agents].iter().copied().max().unwrap_or(0);
        makespan = makespan.max(agents_max);
        if !flexible.is_empty() {
            makespan = makespan.max(split_two(load[0], load[1], &mut flexible));
        }
        if flexible_min_sum > 0 || (!two_agents && !flexible.is_empty()) {
            let total: i64 = load[..self.n_agents].iter().sum::<i64>()
                + flexible_min_sum
                + flexible.iter().map(|&(a, b)| a.min(b)).sum::<i64>();
            makespan = makespan.max(div_ceil(total, self.n_agents as i64));
        }
        Problem::objective_units(makespan, penalty)
    }

    /// Explores `node`; returns a lower bound on its subtree (exact when fully explored).
    fn dfs(&mut self, node: &Node, depth: usize) -> i64 {
        self.nodes += 1;
        if self.nodes & 255 == 0 && Instant::now() >= self.deadline {
            self.timed_out = true;
        }
        if node.placed == self.all_placed() {
            let (obj, sched) = self.finish(node);
            if self.best.as_ref().is_none_or(|(b, _)| obj < *b) {
                self.best = Some((obj, sched));
                self.solutions += 1;
            }
            return obj;
        }
        let unplaced = self.all_placed() & !node.placed;
        let mut children: Vec<(i64, i64, usize, usize)> = Vec::new();
        let mut cand = unplaced;
        while cand != 0 {
            let k = cand.trailing_zeros() as usize;
            cand &= cand - 1;
            if self.open[k].preds & unplaced != 0 {
                continue;
            }
            for (ci, ch) in self.open[k].choices.iter().enumerate() {
                if let Some(x) = self.place(node, k, ch) {
                    children.push((0, x, k, ci));
                }
            }
        }
        let mut kids: Vec<(i64, i64, Node)> = children
            .into_iter()
            .map(|(_, x, k, ci)| {
                let c = self.child(node, k, ci, x);
                (self.lower_bound(&c), x, c)
            })
            .collect();
        kids.sort_by_key(|(lb, x, _)| (*lb, *x));
        let mut subtree = INF;
        for (lb, _, kid) in kids {
            let incumbent = self.best.as_ref().map_or(INF, |(b, _)| *b);
            if lb >= incumbent || self.timed_out {
                subtree = subtree.min(lb);
                continue;
            }
            if self.dominance && !self.memo.admit(&kid, self.n_agents, self.n_resources) {
                continue;
            }
            let b = self.dfs(&kid, depth + 1);
            subtree = subtree.min(b);
        }
        subtree
    }

    fn finish(&self, node: &Node) -> (i64, Schedule) {
        let now = self.problem.now;
        let mut tasks: Vec<Option<TaskTimes>> = self.fixed.clone();
        for (k, o) in self.open.iter().enumerate() {
            let task = &self.problem.tasks[o.task];
            let ch = &o.choices[node.choice[k] as usize];
            tasks[o.task] = Some(task.times(&task.agents[ch.option], node.x[k], now));
        }
        let tasks: Vec<TaskTimes> = tasks.into_iter().flatten().collect();
        let mut penalty = 0;
        for (t, tt) in self.problem.tasks.iter().zip(&tasks) {
            let ta = t.agent(tt.agent).map_or(0, |a| a.penalty);
            penalty += ta * (tt.end - tt.start);
        }
        let schedule = Schedule { tasks };
        let obj = Problem::objective_units(schedule.makespan(), penalty);
        (obj, schedule)
    }
}

/// The fractional optimum of splitting tasks `(work on agent 0, work on agent 1)` between two
/// agents already loaded `l0` and `l1`: a lower bound on the larger final load.
fn split_two(l0: i64, l1: i64, tasks: &mut [(i64, i64)]) -> i64 {
    // Agent 0 takes the tasks it is relatively fastest at; the LP optimum splits one task.
    tasks.sort_by(|a, b| (a.0 * b.1).cmp(&(b.0 * a.1)));
    let mut left = l0 as f64;
    let mut right = l1 as f64 + tasks.iter().map(|t| t.1 as f64).sum::<f64>();
    for &(w0, w1) in tasks.iter() {
        let (w0, w1) = (w0 as f64, w1 as f64);
        if left + w0 <= right - w1 {
            left += w0;
            right -= w1;
            continue;
        }
        // Split this task: left + y w0 = right - y w1.
        let y = ((right - left) / (w0 + w1)).clamp(0.0, 1.0);
        let m = (left + y * w0).max(right - y * w1);
        return (m - 1e-9).ceil() as i64;
    }
    (left.max(right) - 1e-9).ceil() as i64
}

fn div_ceil(a: i64, b: i64) -> i64 {
    (a + b - 1).div_euclid(b)
}

fn bits(mut m: u64) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (m != 0).then(|| {
            let r = m.trailing_zeros() as usize;
            m &= m - 1;
            r
        })
    })
}

fn topological(open: &[Open]) -> Option<Vec<usize>> {
    let mut done = 0u128;
    let mut order = Vec::with_capacity(open.len());
    while order.len() < open.len() {
        let before = order.len();
        for (k, o) in open.iter().enumerate() {
            if done >> k & 1 == 0 && o.preds & !done == 0 {
                order.push(k);
                done |= 1 << k;
            }
        }
        if order.len() == before {
            return None;
        }
    }
    Some(order)
}

/// A multiplicative hasher for the u128 task sets.
#[derive(Default)]
struct SetHasher(u64);

impl Hasher for SetHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(5) ^ b as u64).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
        }
    }
    fn write_u128(&mut self, v: u128) {
        let h = (v as u64) ^ ((v >> 64) as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        self.0 = (h ^ (h >> 29)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        self.0 ^= self.0 >> 32;
    }
}

/// Partial schedules seen so far, per task set: their (agent free, resource free, penalty).
#[derive(Default)]
struct Memo {
    map: HashMap<u128, Vec<Vec<i64>>, BuildHasherDefault<SetHasher>>,
    stored: usize,
}

impl Memo {
    /// False when a stored partial schedule of the same tasks is at least as good everywhere;
    /// otherwise stores `node` (dropping the ones it dominates) and returns true.
    fn admit(&mut self, node: &Node, n_agents: usize, n_resources: usize) -> bool {
        let key: Vec<i64> = node.agent_free[..n_agents]
            .iter()
            .chain(&node.resource_free[..n_resources])
            .copied()
            .chain([node.penalty])
            .collect();
        let full = self.stored >= MEMO_CAPACITY;
        let entry = self.map.entry(node.placed).or_default();
        if entry
            .iter()
            .any(|old| old.iter().zip(&key).all(|(o, k)| o <= k))
        {
            return false;
        }
        if !full {
            let before = entry.len();
            entry.retain(|old| !old.iter().zip(&key).all(|(o, k)| k <= o));
            self.stored -= before - entry.len();
            entry.push(key);
            self.stored += 1;
        }
        true
    }
}
