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
//! - lower bounds: the area's remaining work; agent loads, which start no earlier than the
//!   agent's first preparation before the area frees up; for two agents, the split of the
//!   allocatable work made of whole tasks (a subset-sum table per set of unplaced tasks), and a
//!   Lagrangian bound on makespan plus rejection penalty; heads plus tails along precedence
//!   chains;
//! - dominance: two partial schedules of the same task set are compared on (agent free times,
//!   resource free times, penalty); one that is no better anywhere is dropped.
//!
//! An opening dive (children in bound order) gives the first schedule. Then the search runs in
//! passes of iterative widening: each pass explores only nodes whose bound is within a
//! threshold, from the root bound upwards, so that a tight bound proves the optimum in a few
//! hundred nodes. Every pass returns the smallest bound it left unexplored, which makes the
//! reported lower bound exact.

mod lower_bounds;
mod memo;

use std::collections::HashMap;
use std::hash::BuildHasherDefault;
use std::time::Instant;

use lower_bounds::{SortedChoices, Split, switch_price};
use memo::{Memo, SetHasher};

use super::{
    Ended, Problem, Schedule, SearchStats, Solution, SolveSettings, Solver, Status, TaskTimes,
    bounds, validate,
};

/// At most this many agents and resources in the fast path (the spec allows 8 agents).
const MAX_AGENTS: usize = 8;
const MAX_RESOURCES: usize = 8;
/// Bit sets of tasks are u128.
const MAX_TASKS: usize = 128;
/// Values in a dominance key: agent and resource free times, and the penalty.
const KEY_WIDTH: usize = MAX_AGENTS + MAX_RESOURCES + 1;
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
            Ok(s) => s.with_node_limit(settings.node_limit),
            Err(Infeasible) => {
                return Solution {
                    status: Status::Infeasible,
                    schedule: None,
                    objective: None,
                    bound: INF,
                    solve_time: started.elapsed(),
                    solver: "exact",
                    stats: SearchStats::default(),
                    ended: Ended::Complete,
                };
            }
        };
        if let Some(inc) = &settings.incumbent
            && let Ok(eval) = validate(problem, inc)
        {
            search.best = Some((eval.objective, inc.clone()));
        }
        let bound = search.run();
        let timed_out = search.timed_out;
        let ended = search.stopped.unwrap_or(Ended::Complete);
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
                let bound = if status == Status::Optimal {
                    obj
                } else {
                    bound
                };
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
            ended,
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
        // The area: a resource every undecided execution occupies (any index will do when
        // nothing is undecided).
        let mut common = u64::MAX;
        for t in problem.tasks.iter().filter(|t| !t.execution_observed()) {
            common &= t.uses[1];
            if t.agents.iter().any(|ta| ta.dur[1] < 1) {
                return None;
            }
        }
        let area = if common == u64::MAX {
            0
        } else if common == 0 {
            return None;
        } else {
            common.trailing_zeros() as usize
        };
        // A resource used both by a completion and by a preparation would leave that pair's
        // order open.
        let prep = problem.tasks.iter().fold(0, |m, t| m | t.uses[0]);
        let comp = problem.tasks.iter().fold(0, |m, t| m | t.uses[2]);
        if prep & comp != 0 {
            return None;
        }
        Some(Shape { area })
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

/// A partial schedule: which open tasks are placed, and what they leave behind. The placed
/// tasks' times live on the search path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Node {
    placed: u128,
    agent_free: [i64; MAX_AGENTS],
    resource_free: [i64; MAX_RESOURCES],
    penalty: i64,
    /// Sums over the unplaced tasks, kept incrementally for the bounds.
    area_work: i64,
    fixed_load: [i64; MAX_AGENTS],
    penalty_floor: i64,
    /// Shortest work of the unplaced tasks with several agents that are not split two ways.
    spread_min: i64,
}

/// Per open task, what the bounds need.
#[derive(Clone, Copy, Debug)]
struct Work {
    /// Shortest task length on each agent (INF where not allowed).
    on: [i64; MAX_AGENTS],
    /// Smallest penalty on each agent (units).
    penalty_on: [i64; MAX_AGENTS],
    min_penalty: i64,
    /// Two agents in the problem and both allowed: split fractionally in the bounds.
    flexible: bool,
}

/// A child of a node: (bound, execution start, open task, choice, node).
type Kid = (i64, i64, usize, usize, Node);

struct Search<'a> {
    problem: &'a Problem,
    shape: Shape,
    open: Vec<Open>,
    work: Vec<Work>,
    /// Flexible tasks by the ratio of their work on agent 0 to agent 1.
    by_ratio: Vec<usize>,
    /// Flexible tasks by the price of agent 0's time at which they switch to agent 1.
    by_switch: Vec<usize>,
    has_edges: bool,
    sorted: SortedChoices,
    /// Open tasks under way (their preparation was observed).
    holders: u128,
    /// The area is used by executions only.
    resources_only_area: bool,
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
    /// (open task, choice, execution start) of the placed tasks, in execution order.
    path: Vec<(usize, usize, i64)>,
    best: Option<(i64, Schedule)>,
    memo: Memo,
    /// This pass explores nodes whose bound is at most this; `deferred` is the smallest
    /// bound it left for the next pass.
    threshold: i64,
    deferred: i64,
    /// Stop the pass at its first complete schedule (the opening dive).
    first_only: bool,
    /// Integer two-agent splits of flexible work, per set of unplaced flexible tasks.
    splits: HashMap<u128, Split, BuildHasherDefault<SetHasher>>,
    /// Table entries in `splits`.
    split_entries: usize,
    /// The flexible work is small enough for the split tables (see `SPLIT_WORK_TICKS`).
    split_fits: bool,
    flexible_mask: u128,
    /// Child buffers per depth.
    kids: Vec<Vec<Kid>>,
    deadline: Instant,
    node_limit: u64,
    timed_out: bool,
    /// What set `timed_out`, and at which node.
    stopped: Option<Ended>,
    nodes: u64,
    solutions: u64,
    dominance: bool,
}

impl<'a> Search<'a> {
    /// Sets up the search in stages: the fixed past, the open tasks with their tails, the
    /// work the bounds divide up, and the root node.
    fn new(
        problem: &'a Problem,
        shape: Shape,
        deadline: Instant,
        dominance: bool,
    ) -> Result<Search<'a>, Infeasible> {
        let fixed = fixed_times(problem);
        let (agent_free, resource_free) = fixed_free_times(problem, &fixed)?;
        let OpenTasks {
            mut open,
            agent_holder,
            resource_holders,
        } = open_tasks(problem, &fixed);
        // Tails along successors, in reverse topological order (preds point backwards).
        let order = topological(&open).ok_or(Infeasible)?;
        set_tails(&mut open, &order);
        let n_agents = problem.agents.len();
        let work = work_of(&open, n_agents);
        let (by_ratio, by_switch) = flexible_orders(&work);
        let root = root_node(&open, &work, agent_free, resource_free, n_agents);
        let has_edges = open.iter().any(|o| o.preds != 0);
        let sorted = SortedChoices::of(&open, n_agents);
        let holders = (0..open.len())
            .filter(|&k| open[k].holder)
            .fold(0u128, |m, k| m | 1 << k);
        let flexible_mask = (0..open.len())
            .filter(|&k| work[k].flexible)
            .fold(0u128, |m, k| m | 1 << k);
        let split_fits = (0..open.len())
            .filter(|&k| work[k].flexible)
            .try_fold(0i64, |sum, k| sum.checked_add(work[k].on[0]))
            .is_some_and(|sum| sum <= lower_bounds::SPLIT_WORK_TICKS);
        Ok(Search {
            problem,
            shape,
            open,
            work,
            by_ratio,
            by_switch,
            has_edges,
            sorted,
            holders,
            resources_only_area: problem
                .tasks
                .iter()
                .all(|t| (t.uses[0] | t.uses[2]) >> shape.area & 1 == 0),
            fixed,
            root,
            agent_holder,
            resource_holders,
            order,
            n_agents,
            n_resources: problem.resources.len(),
            path: Vec::new(),
            best: None,
            memo: Memo::default(),
            threshold: INF,
            deferred: INF,
            first_only: false,
            splits: HashMap::default(),
            split_entries: 0,
            split_fits,
            flexible_mask,
            kids: vec![Vec::new(); problem.tasks.len() + 1],
            deadline,
            node_limit: u64::MAX,
            timed_out: false,
            stopped: None,
            nodes: 0,
            solutions: 0,
            dominance,
        })
    }

    fn with_node_limit(mut self, limit: Option<u64>) -> Self {
        self.node_limit = limit.unwrap_or(u64::MAX);
        self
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
        if !o.holder {
            // (A task under way is first on its agent already.)
            if self.agent_holder[choice.agent] & !others != 0 {
                return None;
            }
            x = x.max(node.agent_free[choice.agent] + p);
            if self.problem.start_after_predecessors {
                // The authors' rule: start no earlier than each placed predecessor (those not
                // open started before now). `path` is the branch that led to `node`.
                for &(j, cj, xj) in &self.path {
                    if o.preds >> j & 1 == 1 && !self.open[j].holder {
                        x = x.max(xj - self.open[j].choices[cj].dur[0] + p);
                    }
                }
            }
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
        let tt = task.times(&task.agents[ch.option], x, self.problem.now);
        let mut next = *node;
        next.placed |= 1 << k;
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
        next.area_work -= o.min_exec;
        next.penalty_floor -= self.work[k].min_penalty;
        if !self.work[k].flexible && !o.holder && o.choices.len() == 1 {
            next.fixed_load[ch.agent] -= self.work[k].on[ch.agent];
        }
        if !self.work[k].flexible && o.choices.len() > 1 {
            next.spread_min -= self.work[k].on[..self.n_agents]
                .iter()
                .copied()
                .min()
                .unwrap_or(0);
        }
        next
    }

    /// Iterative widening: explore everything whose bound is within `threshold`, then widen.
    /// A bound tight to the optimum (the usual case) makes the first passes small, and the
    /// incumbent found in one pass prunes the next. Returns a proven lower bound.
    fn run(&mut self) -> i64 {
        let root = self.root;
        let root_bound = self.lower_bound(&root);
        let root_bound = root_bound.max(self.node_bound(&root, root_bound));
        if self.best.is_none() {
            self.first_only = true;
            self.dfs(&root, root_bound);
            self.first_only = false;
            self.memo.clear();
            if self.best.is_none() && !self.timed_out {
                return INF;
            }
        }
        let mut step = super::OBJECTIVE_SCALE;
        let mut threshold = root_bound;
        // What the completed passes proved.
        let mut proven = root_bound;
        loop {
            self.memo.clear();
            self.threshold = threshold;
            self.deferred = INF;
            let bound = self.dfs(&root, root_bound).max(proven);
            let best = self.best.as_ref().map_or(INF, |(b, _)| *b);
            if self.timed_out || self.deferred >= best || self.deferred == INF {
                return bound.min(best);
            }
            // Everything within the threshold is explored: the optimum is the incumbent or
            // lies beyond the smallest deferred bound.
            proven = proven.max(self.deferred.min(best));
            threshold = self.deferred.max(threshold + step);
            step *= 2;
        }
    }

    /// Explores `node`; returns a lower bound on its subtree (exact when fully explored).
    fn dfs(&mut self, node: &Node, bound: i64) -> i64 {
        self.nodes += 1;
        // The node limit is checked first and on every node, the clock every 16 nodes: a
        // search stopped by the clock at node N stops at the same place with a limit of N.
        // The clock does not cut the opening dive, which is one path down the tree and gives
        // the first schedule: a tiny time limit on a busy machine would otherwise return none.
        if !self.timed_out {
            let at = self.nodes;
            if at >= self.node_limit {
                self.timed_out = true;
                self.stopped = Some(Ended::NodeLimit { at });
            } else if !self.first_only && at & 15 == 0 && Instant::now() >= self.deadline {
                self.timed_out = true;
                self.stopped = Some(Ended::WallCap { at });
            }
        }
        if node.placed == self.all_placed() {
            let (obj, sched) = self.finish();
            if self.best.as_ref().is_none_or(|(b, _)| obj < *b) {
                self.best = Some((obj, sched));
                self.solutions += 1;
            }
            return obj;
        }
        if !self.first_only {
            // The stronger, per-node bound.
            let strong = self.node_bound(node, bound);
            if strong > self.threshold {
                self.deferred = self.deferred.min(strong);
                return strong;
            }
            if self.best.as_ref().is_some_and(|(b, _)| strong >= *b) {
                return strong;
            }
        }
        let unplaced = self.all_placed() & !node.placed;
        let depth = self.path.len();
        let mut kids = std::mem::take(&mut self.kids[depth]);
        kids.clear();
        let mut cand = unplaced;
        while cand != 0 {
            let k = cand.trailing_zeros() as usize;
            cand &= cand - 1;
            if self.open[k].preds & unplaced != 0 {
                continue;
            }
            for (ci, ch) in self.open[k].choices.iter().enumerate() {
                if let Some(x) = self.place(node, k, ch) {
                    let c = self.child(node, k, ci, x);
                    kids.push((self.lower_bound(&c), x, k, ci, c));
                }
            }
        }
        kids.sort_unstable_by_key(|&(lb, x, k, ci, _)| (lb, x, k, ci));
        let mut subtree = INF;
        for &(lb, x, k, ci, kid) in &kids {
            let incumbent = self.best.as_ref().map_or(INF, |(b, _)| *b);
            if self.first_only && incumbent < INF {
                break;
            }
            if lb >= incumbent || self.timed_out {
                subtree = subtree.min(lb);
                continue;
            }
            if lb > self.threshold {
                // Deferred to a wider pass.
                self.deferred = self.deferred.min(lb);
                subtree = subtree.min(lb);
                continue;
            }
            let width = self.n_agents + self.n_resources + 1;
            let (key, raised) = self.dominance_keys(&kid);
            // Under the authors' rule the future also depends on the placed tasks' starts,
            // which the keys leave out: no dominance then.
            if self.dominance
                && !self.problem.start_after_predecessors
                && !self.memo.admit(kid.placed, &key[..width], &raised[..width])
            {
                continue;
            }
            self.path.push((k, ci, x));
            let b = self.dfs(&kid, lb);
            self.path.pop();
            subtree = subtree.min(b);
        }
        self.kids[depth] = kids;
        subtree
    }

    /// What decides a partial schedule's future: agent free times, resource free times and
    /// penalty; and the same with the free times that cannot bind raised to the latest value
    /// they are equivalent to, so that more partial schedules are found dominated.
    fn dominance_keys(&self, node: &Node) -> ([i64; KEY_WIDTH], [i64; KEY_WIDTH]) {
        let m = self.n_agents;
        let r = self.n_resources;
        let mut key = [0i64; KEY_WIDTH];
        key[..m].copy_from_slice(&node.agent_free[..m]);
        key[m..m + r].copy_from_slice(&node.resource_free[..r]);
        key[m + r] = node.penalty;
        let plain = key;
        let unplaced = self.all_placed() & !node.placed;
        if self.holders & unplaced == 0 && unplaced != 0 {
            let area = self.shape.area;
            // Every later execution starts after its agent's free time plus a preparation:
            // an earlier area free time is the same as that bound.
            let mut earliest = INF;
            for a in 0..m {
                if let Some(p) =
                    lower_bounds::first_unplaced(&self.sorted.prep_ascending[a], unplaced)
                {
                    earliest = earliest.min(node.agent_free[a] + p);
                }
            }
            if earliest < INF && self.resources_only_area {
                key[m + area] = key[m + area].max(earliest);
            }
            // An agent that gets another task starts it no earlier than the area allows.
            for a in 0..m {
                if node.fixed_load[a] > 0
                    && let Some(p) =
                        lower_bounds::first_unplaced(&self.sorted.prep_descending[a], unplaced)
                {
                    key[a] = key[a].max(node.resource_free[area] - p);
                }
            }
        }
        (plain, key)
    }

    fn finish(&self) -> (i64, Schedule) {
        let now = self.problem.now;
        let mut tasks: Vec<Option<TaskTimes>> = self.fixed.clone();
        for &(k, ci, x) in &self.path {
            let o = &self.open[k];
            let task = &self.problem.tasks[o.task];
            let ch = &o.choices[ci];
            tasks[o.task] = Some(task.times(&task.agents[ch.option], x, now));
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

/// The times of the tasks whose execution was observed (`None` for the open ones).
fn fixed_times(problem: &Problem) -> Vec<Option<TaskTimes>> {
    let now = problem.now;
    problem
        .tasks
        .iter()
        .map(|t| {
            let obs = t.observed.filter(|o| o.execution_start.is_some())?;
            let ta = t.agent(obs.agent)?;
            Some(t.times(ta, 0, now))
        })
        .collect()
}

/// When each agent and resource is free of the fixed tasks. Infeasible when a forced
/// (unobserved) phase of an observed task collides with another fixed phase, since no
/// decision can move either.
fn fixed_free_times(
    problem: &Problem,
    fixed: &[Option<TaskTimes>],
) -> Result<([i64; MAX_AGENTS], [i64; MAX_RESOURCES]), Infeasible> {
    let mut agent_free = [0i64; MAX_AGENTS];
    let mut resource_free = [0i64; MAX_RESOURCES];
    let mut fixed_phases: Vec<(u64, (i64, i64), bool)> = Vec::new();
    for (i, f) in fixed.iter().enumerate() {
        let Some(tt) = f else { continue };
        let t = &problem.tasks[i];
        agent_free[tt.agent] = agent_free[tt.agent].max(tt.end);
        let seen = [
            true,
            true,
            t.observed.is_some_and(|o| o.completion_start.is_some()),
        ];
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
    Ok((agent_free, resource_free))
}

/// The open tasks, and which of them are under way on each agent and resource.
struct OpenTasks {
    open: Vec<Open>,
    agent_holder: [u128; MAX_AGENTS],
    resource_holders: [u128; MAX_RESOURCES],
}

/// Flattens every task whose execution is still a decision into an [`Open`] (tails are set
/// later, once the order is known).
fn open_tasks(problem: &Problem, fixed: &[Option<TaskTimes>]) -> OpenTasks {
    let now = problem.now;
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
    OpenTasks {
        open,
        agent_holder,
        resource_holders,
    }
}

/// Each open task's tail: its shortest execution and completion, or its execution plus a
/// successor's tail. `order` lists predecessors first, so walking it backwards sees every
/// successor before its predecessors.
fn set_tails(open: &mut [Open], order: &[usize]) {
    for &k in order.iter().rev() {
        let own = open[k].min_exec + open[k].min_completion;
        let succ = (0..open.len())
            .filter(|&s| open[s].preds >> k & 1 == 1)
            .map(|s| open[k].min_exec + open[s].tail)
            .max()
            .unwrap_or(0);
        open[k].tail = own.max(succ);
    }
}

/// Per open task, its shortest length and penalty on each agent, for the bounds.
fn work_of(open: &[Open], n_agents: usize) -> Vec<Work> {
    open.iter()
        .map(|o| {
            let mut w = Work {
                on: [INF; MAX_AGENTS],
                penalty_on: [INF; MAX_AGENTS],
                min_penalty: INF,
                flexible: n_agents == 2 && o.choices.len() == 2 && !o.holder,
            };
            for ch in &o.choices {
                // A task under way is at least as long as its earliest finish makes it.
                let len = if o.holder {
                    ch.release + ch.dur[1] + ch.dur[2] - o.observed_start
                } else {
                    ch.dur.iter().sum()
                };
                w.on[ch.agent] = w.on[ch.agent].min(len);
                w.penalty_on[ch.agent] = w.penalty_on[ch.agent].min(ch.penalty * len);
                w.min_penalty = w.min_penalty.min(ch.penalty * len);
            }
            w
        })
        .collect()
}

/// The flexible tasks in the two orders the two-agent bounds walk: by work ratio, and by
/// switch price.
fn flexible_orders(work: &[Work]) -> (Vec<usize>, Vec<usize>) {
    let mut by_ratio: Vec<usize> = (0..work.len()).filter(|&k| work[k].flexible).collect();
    by_ratio
        .sort_by(|&a, &b| (work[a].on[0] * work[b].on[1]).cmp(&(work[b].on[0] * work[a].on[1])));
    let mut by_switch = by_ratio.clone();
    by_switch.sort_by(|&a, &b| switch_price(&work[a]).total_cmp(&switch_price(&work[b])));
    (by_ratio, by_switch)
}

/// The root: nothing placed, the fixed past's free times, and the bound sums over all open
/// tasks (each child subtracts what it places).
fn root_node(
    open: &[Open],
    work: &[Work],
    agent_free: [i64; MAX_AGENTS],
    resource_free: [i64; MAX_RESOURCES],
    n_agents: usize,
) -> Node {
    let mut root = Node {
        placed: 0,
        agent_free,
        resource_free,
        penalty: 0,
        area_work: 0,
        fixed_load: [0; MAX_AGENTS],
        penalty_floor: 0,
        spread_min: 0,
    };
    for (k, o) in open.iter().enumerate() {
        root.area_work += o.min_exec;
        root.penalty_floor += work[k].min_penalty;
        if !work[k].flexible && !o.holder && o.choices.len() == 1 {
            root.fixed_load[o.choices[0].agent] += work[k].on[o.choices[0].agent];
        }
        if !work[k].flexible && o.choices.len() > 1 {
            root.spread_min += work[k].on[..n_agents].iter().copied().min().unwrap_or(0);
        }
    }
    root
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
