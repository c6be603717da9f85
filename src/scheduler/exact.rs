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
        let bound = search.run();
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

/// Static orders of the open tasks' choices, so that a bound finds the smallest (or largest)
/// value among the unplaced tasks by skipping the placed ones at the front.
#[derive(Clone, Debug, Default)]
struct SortedChoices {
    /// Per agent: (release, task) of tasks not under way, ascending.
    release: Vec<Vec<(i64, usize)>>,
    /// Per agent: (preparation, task), ascending and descending.
    prep_ascending: Vec<Vec<(i64, usize)>>,
    prep_descending: Vec<Vec<(i64, usize)>>,
    /// (shortest completion, task), ascending.
    completion: Vec<(i64, usize)>,
}

impl SortedChoices {
    fn of(open: &[Open], n_agents: usize) -> SortedChoices {
        let mut s = SortedChoices {
            release: vec![Vec::new(); n_agents],
            prep_ascending: vec![Vec::new(); n_agents],
            prep_descending: vec![Vec::new(); n_agents],
            completion: Vec::new(),
        };
        for (k, o) in open.iter().enumerate() {
            s.completion.push((o.min_completion, k));
            if o.holder {
                continue;
            }
            for ch in &o.choices {
                s.release[ch.agent].push((ch.release, k));
                s.prep_ascending[ch.agent].push((ch.dur[0], k));
                s.prep_descending[ch.agent].push((ch.dur[0], k));
            }
        }
        for a in 0..n_agents {
            s.release[a].sort_unstable();
            s.prep_ascending[a].sort_unstable();
            s.prep_descending[a].sort_unstable_by(|x, y| y.cmp(x));
        }
        s.completion.sort_unstable();
        s
    }
}

/// The first value in `list` whose task is unplaced.
fn first_unplaced(list: &[(i64, usize)], unplaced: u128) -> Option<i64> {
    list.iter()
        .find(|(_, k)| unplaced >> k & 1 == 1)
        .map(|(v, _)| *v)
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
    flexible_mask: u128,
    /// Child buffers per depth.
    kids: Vec<Vec<Kid>>,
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
        let n_agents = problem.agents.len();
        let work: Vec<Work> = open
            .iter()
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
            .collect();
        let mut by_ratio: Vec<usize> = (0..open.len()).filter(|&k| work[k].flexible).collect();
        by_ratio.sort_by(|&a, &b| {
            (work[a].on[0] * work[b].on[1]).cmp(&(work[b].on[0] * work[a].on[1]))
        });
        let mut by_switch = by_ratio.clone();
        by_switch.sort_by(|&a, &b| switch_price(&work[a]).total_cmp(&switch_price(&work[b])));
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
        let has_edges = open.iter().any(|o| o.preds != 0);
        let sorted = SortedChoices::of(&open, n_agents);
        let holders = (0..open.len())
            .filter(|&k| open[k].holder)
            .fold(0u128, |m, k| m | 1 << k);
        let flexible_mask = (0..open.len())
            .filter(|&k| work[k].flexible)
            .fold(0u128, |m, k| m | 1 << k);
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
            flexible_mask,
            kids: vec![Vec::new(); problem.tasks.len() + 1],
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
        if !o.holder {
            // (A task under way is first on its agent already.)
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

    /// A lower bound in objective units on every completion of `node`.
    fn lower_bound(&self, node: &Node) -> i64 {
        let unplaced = self.all_placed() & !node.placed;
        let now = self.problem.now;
        let m = self.n_agents;
        let mut makespan = node.agent_free[..m]
            .iter()
            .copied()
            .max()
            .unwrap_or(0)
            .max(now);
        if unplaced == 0 {
            return Problem::objective_units(makespan, node.penalty);
        }
        let area_free = self.area_free(node, unplaced);
        let load = self.loads(node, unplaced, area_free);
        // Earliest next execution: per agent, no sooner than its earliest release and than its
        // free time plus its shortest preparation; a task under way at its own release.
        let mut first = INF;
        for a in 0..m {
            let (Some(release), Some(prep)) = (
                first_unplaced(&self.sorted.release[a], unplaced),
                first_unplaced(&self.sorted.prep_ascending[a], unplaced),
            ) else {
                continue;
            };
            first = first.min(release.max(node.agent_free[a] + prep));
        }
        let mut holders = self.holders & unplaced;
        while holders != 0 {
            let k = holders.trailing_zeros() as usize;
            holders &= holders - 1;
            first = first.min(self.open[k].choices[0].release);
        }
        let min_completion = first_unplaced(&self.sorted.completion, unplaced).unwrap_or(0);
        let flexible_min = node.spread_min;
        makespan = makespan.max(first.max(area_free) + node.area_work + min_completion);
        makespan = makespan.max(load[..m].iter().copied().max().unwrap_or(0));
        let mut objective = 0;
        if m == 2 {
            makespan = makespan.max(self.split_two(load[0], load[1], unplaced));
            objective = self.priced_split(load[0], load[1], node, unplaced);
        }
        if flexible_min > 0 {
            let total: i64 = load[..m].iter().sum::<i64>() + flexible_min;
            makespan = makespan.max(div_ceil(total, m as i64));
        }
        objective.max(Problem::objective_units(
            makespan,
            node.penalty + node.penalty_floor,
        ))
    }

    /// When the area is next free (or `now` while a task under way holds it).
    fn area_free(&self, node: &Node, unplaced: u128) -> i64 {
        let area = self.shape.area;
        if self.resource_holders[area] & unplaced != 0 {
            self.problem.now
        } else {
            node.resource_free[area].max(self.problem.now)
        }
    }

    /// Per agent, the earliest end of the work only it can do. It starts when the agent is
    /// free, and no earlier than its first preparation before the area is free (its next
    /// execution follows every placed one). A task under way comes first.
    fn loads(&self, node: &Node, unplaced: u128, area_free: i64) -> [i64; MAX_AGENTS] {
        let now = self.problem.now;
        let m = self.n_agents;
        let mut longest_prep = [-1i64; MAX_AGENTS];
        for a in 0..m {
            longest_prep[a] =
                first_unplaced(&self.sorted.prep_descending[a], unplaced).unwrap_or(-1);
        }
        let mut load = [0i64; MAX_AGENTS];
        for a in 0..m {
            let mut base = node.agent_free[a].max(now);
            if node.fixed_load[a] > 0 {
                base = base.max(area_free - longest_prep[a]);
            }
            load[a] = base + node.fixed_load[a];
        }
        let mut holders = 0u128;
        for a in 0..m {
            holders |= self.agent_holder[a];
        }
        let mut pending = holders & unplaced;
        while pending != 0 {
            let k = pending.trailing_zeros() as usize;
            pending &= pending - 1;
            let ch = &self.open[k].choices[0];
            load[ch.agent] =
                ch.release.max(area_free) + ch.dur[1] + ch.dur[2] + node.fixed_load[ch.agent];
        }
        load
    }

    /// `bound` raised by the bounds too costly for every child: heads plus tails along
    /// precedence chains, and the integer split of the flexible work between two agents (the
    /// loads are made of whole tasks, which often rules out a perfect balance).
    fn node_bound(&mut self, node: &Node, bound: i64) -> i64 {
        let unplaced = self.all_placed() & !node.placed;
        let area_free = self.area_free(node, unplaced);
        let mut bound = bound;
        if self.has_edges {
            let chain = self.chain_bound(node, unplaced, area_free);
            bound = bound.max(Problem::objective_units(
                chain,
                node.penalty + node.penalty_floor,
            ));
        }
        if self.n_agents != 2 || self.flexible_mask == 0 {
            return bound;
        }
        let load = self.loads(node, unplaced, area_free);
        let flexible = unplaced & self.flexible_mask;
        let work = &self.work;
        let split = self
            .splits
            .entry(flexible)
            .or_insert_with(|| Split::of(work, flexible));
        // Penalties outside the flexible tasks are known exactly or by their floor.
        let mut other_penalty = node.penalty + node.penalty_floor;
        let mut rest = flexible;
        while rest != 0 {
            let k = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            other_penalty -= work[k].min_penalty;
        }
        let best = (0..split.agent1.len())
            .filter(|&l0| split.agent1[l0] < INF)
            .map(|l0| {
                let makespan = (load[0] + l0 as i64).max(load[1] + split.agent1[l0]);
                Problem::objective_units(makespan, split.penalty[l0])
            })
            .min()
            .unwrap_or(INF);
        bound.max(best.saturating_add(other_penalty))
    }

    /// Heads plus tails along precedence chains.
    fn chain_bound(&self, node: &Node, unplaced: u128, area_free: i64) -> i64 {
        let mut head = [0i64; MAX_TASKS];
        let mut bound = 0;
        for &k in &self.order {
            if unplaced >> k & 1 == 0 {
                continue;
            }
            let o = &self.open[k];
            let mut h = INF;
            for ch in &o.choices {
                let ready = if o.holder {
                    ch.release
                } else {
                    ch.release.max(node.agent_free[ch.agent] + ch.dur[0])
                };
                h = h.min(ready);
            }
            h = h.max(area_free);
            let mut preds = o.preds & unplaced;
            while preds != 0 {
                let j = preds.trailing_zeros() as usize;
                preds &= preds - 1;
                h = h.max(head[j] + self.open[j].min_exec);
            }
            head[k] = h;
            bound = bound.max(h + o.tail);
        }
        bound
    }

    /// The fractional optimum of splitting the unplaced flexible tasks between the two agents
    /// already loaded `l0` and `l1`: a bound on the larger final load.
    fn split_two(&self, l0: i64, l1: i64, unplaced: u128) -> i64 {
        let mut left = l0 as f64;
        let mut right = l1 as f64;
        for &k in &self.by_ratio {
            if unplaced >> k & 1 == 1 {
                right += self.work[k].on[1] as f64;
            }
        }
        // Agent 0 takes the tasks it is relatively fastest at; the LP optimum splits one.
        for &k in &self.by_ratio {
            if unplaced >> k & 1 == 0 {
                continue;
            }
            let (w0, w1) = (self.work[k].on[0] as f64, self.work[k].on[1] as f64);
            if left + w0 <= right - w1 {
                left += w0;
                right -= w1;
                continue;
            }
            let y = ((right - left) / (w0 + w1)).clamp(0.0, 1.0);
            let m = (left + y * w0).max(right - y * w1);
            return (m - 1e-9).ceil() as i64;
        }
        (left.max(right) - 1e-9).ceil() as i64
    }

    /// The Lagrangian bound on makespan plus penalty with the flexible tasks split between two
    /// agents: for every price mu of agent 0's time, `mu * load0 + (1 - mu) * load1 + penalties`
    /// is below the objective; the best mu is at a switch point.
    fn priced_split(&self, l0: i64, l1: i64, node: &Node, unplaced: u128) -> i64 {
        let scale = super::OBJECTIVE_SCALE as f64;
        let fixed_penalty = (node.penalty + node.penalty_floor) as f64;
        let (mut w_left, mut p_left, mut w_right, mut p_right) = (0.0, 0.0, 0.0, 0.0);
        let mut fixed_floor = fixed_penalty;
        for &k in &self.by_switch {
            if unplaced >> k & 1 == 1 {
                let w = &self.work[k];
                // Start with mu = 0: agent 0's time is free, every task on agent 0.
                w_left += w.on[0] as f64;
                p_left += w.penalty_on[0] as f64;
                fixed_floor -= w.min_penalty as f64;
            }
        }
        let g = |mu: f64, wl: f64, pl: f64, wr: f64, pr: f64| {
            scale * (mu * (l0 as f64 + wl) + (1.0 - mu) * (l1 as f64 + wr)) + pl + pr
        };
        // Sweep mu upwards; a task moves to agent 1 at its switch price, so at every mu
        // evaluated each task sits on its cheaper side, as the bound requires.
        let mut best = f64::NEG_INFINITY;
        let mut at_zero = false;
        for &k in &self.by_switch {
            if unplaced >> k & 1 == 0 {
                continue;
            }
            let w = &self.work[k];
            let mu = switch_price(w);
            if mu > 1.0 {
                break;
            }
            if mu >= 0.0 {
                if !at_zero {
                    best = best.max(g(0.0, w_left, p_left, w_right, p_right));
                    at_zero = true;
                }
                best = best.max(g(mu, w_left, p_left, w_right, p_right));
            }
            w_left -= w.on[0] as f64;
            p_left -= w.penalty_on[0] as f64;
            w_right += w.on[1] as f64;
            p_right += w.penalty_on[1] as f64;
        }
        if !at_zero {
            best = best.max(g(0.0, w_left, p_left, w_right, p_right));
        }
        best = best.max(g(1.0, w_left, p_left, w_right, p_right));
        (best + fixed_floor - 1.0).floor() as i64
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
        if self.nodes & 255 == 0 && Instant::now() >= self.deadline {
            self.timed_out = true;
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
            if self.dominance && !self.memo.admit(&kid, self.n_agents, self.n_resources) {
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

/// The price of agent 0's time (as a share, with agent 1's at 1 - mu) at which a flexible task
/// becomes cheaper on agent 1.
fn switch_price(w: &Work) -> f64 {
    let scale = super::OBJECTIVE_SCALE as f64;
    (w.penalty_on[1] as f64 + scale * w.on[1] as f64 - w.penalty_on[0] as f64)
        / (scale * (w.on[0] + w.on[1]) as f64)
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

/// The ways to split a set of flexible tasks between two agents, by agent 0's work `w0`:
/// the least agent-1 work and, separately, the least penalty among splits with that `w0`.
/// (Minimising the two separately keeps the table small and the bound valid.)
struct Split {
    agent1: Vec<i64>,
    penalty: Vec<i64>,
}

impl Split {
    fn of(work: &[Work], flexible: u128) -> Split {
        let mut split = Split {
            agent1: vec![0],
            penalty: vec![0],
        };
        let mut rest = flexible;
        while rest != 0 {
            let k = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            let w = &work[k];
            let w0 = w.on[0] as usize;
            let mut agent1 = vec![INF; split.agent1.len() + w0];
            let mut penalty = vec![INF; split.agent1.len() + w0];
            for l0 in 0..split.agent1.len() {
                if split.agent1[l0] >= INF {
                    continue;
                }
                // To agent 1, or to agent 0.
                agent1[l0] = agent1[l0].min(split.agent1[l0] + w.on[1]);
                penalty[l0] = penalty[l0].min(split.penalty[l0] + w.penalty_on[1]);
                agent1[l0 + w0] = agent1[l0 + w0].min(split.agent1[l0]);
                penalty[l0 + w0] = penalty[l0 + w0].min(split.penalty[l0] + w.penalty_on[0]);
            }
            split = Split { agent1, penalty };
        }
        split
    }
}

/// Partial schedules seen so far, per task set: their (agent free, resource free, penalty),
/// flattened `width` values each.
#[derive(Default)]
struct Memo {
    map: HashMap<u128, Vec<i64>, BuildHasherDefault<SetHasher>>,
    stored: usize,
}

impl Memo {
    fn clear(&mut self) {
        self.map.clear();
        self.stored = 0;
    }

    /// False when a stored partial schedule of the same tasks is at least as good everywhere;
    /// otherwise stores `node` (dropping the ones it dominates) and returns true.
    fn admit(&mut self, node: &Node, n_agents: usize, n_resources: usize) -> bool {
        let mut key = [0i64; MAX_AGENTS + MAX_RESOURCES + 1];
        let width = n_agents + n_resources + 1;
        key[..n_agents].copy_from_slice(&node.agent_free[..n_agents]);
        key[n_agents..n_agents + n_resources].copy_from_slice(&node.resource_free[..n_resources]);
        key[width - 1] = node.penalty;
        let key = &key[..width];
        let full = self.stored >= MEMO_CAPACITY;
        let entry = self.map.entry(node.placed).or_default();
        if entry
            .chunks_exact(width)
            .any(|old| old.iter().zip(key).all(|(o, k)| o <= k))
        {
            return false;
        }
        if !full {
            // Drop what the new one dominates, then store it.
            let mut write = 0;
            for read in (0..entry.len()).step_by(width) {
                let dominated = entry[read..read + width]
                    .iter()
                    .zip(key)
                    .all(|(o, k)| k <= o);
                if !dominated {
                    entry.copy_within(read..read + width, write);
                    write += width;
                }
            }
            self.stored -= (entry.len() - write) / width;
            entry.truncate(write);
            entry.extend_from_slice(key);
            self.stored += 1;
        }
        true
    }
}
