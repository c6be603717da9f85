//! Lower bounds of the exact search: cheap ones for every child, stronger ones per node.

use super::{INF, MAX_AGENTS, MAX_TASKS, Node, Open, Search, Work};
use crate::scheduler::{OBJECTIVE_SCALE, Problem};

impl Search<'_> {
    /// A lower bound in objective units on every completion of `node`.
    pub(super) fn lower_bound(&self, node: &Node) -> i64 {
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
    pub(super) fn node_bound(&mut self, node: &Node, bound: i64) -> i64 {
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
        if self.n_agents != 2 || self.flexible_mask == 0 || !self.split_fits {
            return bound;
        }
        let load = self.loads(node, unplaced, area_free);
        let flexible = unplaced & self.flexible_mask;
        if !self.splits.contains_key(&flexible) {
            // The tables are rebuilt the same way when needed again, so forgetting them costs
            // time only: memory stays bounded whatever the node limit.
            if self.split_entries > SPLIT_CACHE_ENTRIES {
                self.splits.clear();
                self.split_entries = 0;
            }
            let split = Split::of(&self.work, flexible);
            self.split_entries += split.agent1.len();
            self.splits.insert(flexible, split);
        }
        let work = &self.work;
        let split = &self.splits[&flexible];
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
        let scale = OBJECTIVE_SCALE as f64;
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
}

/// Static orders of the open tasks' choices, so that a bound finds the smallest (or largest)
/// value among the unplaced tasks by skipping the placed ones at the front.
#[derive(Clone, Debug, Default)]
pub(super) struct SortedChoices {
    /// Per agent: (release, task) of tasks not under way, ascending.
    release: Vec<Vec<(i64, usize)>>,
    /// Per agent: (preparation, task), ascending and descending.
    pub(super) prep_ascending: Vec<Vec<(i64, usize)>>,
    pub(super) prep_descending: Vec<Vec<(i64, usize)>>,
    /// (shortest completion, task), ascending.
    completion: Vec<(i64, usize)>,
}

impl SortedChoices {
    pub(super) fn of(open: &[Open], n_agents: usize) -> SortedChoices {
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
pub(super) fn first_unplaced(list: &[(i64, usize)], unplaced: u128) -> Option<i64> {
    list.iter()
        .find(|(_, k)| unplaced >> k & 1 == 1)
        .map(|(v, _)| *v)
}

/// The price of agent 0's time (as a share, with agent 1's at 1 - mu) at which a flexible task
/// becomes cheaper on agent 1.
pub(super) fn switch_price(w: &Work) -> f64 {
    let scale = OBJECTIVE_SCALE as f64;
    (w.penalty_on[1] as f64 + scale * w.on[1] as f64 - w.penalty_on[0] as f64)
        / (scale * (w.on[0] + w.on[1]) as f64)
}

pub(super) fn div_ceil(a: i64, b: i64) -> i64 {
    (a + b - 1).div_euclid(b)
}

/// The largest agent-0 work, in ticks, over all flexible tasks for which the split bound is
/// used: a table has one entry per tick of it. The paper's cases at 1 s ticks need about a
/// thousand; a fine tick on long tasks would need millions per table, so the search does
/// without this bound there (the other bounds keep it exact, only slower to prove).
pub(super) const SPLIT_WORK_TICKS: i64 = 1 << 16;
/// Table entries kept over all sets of unplaced tasks before the cache is emptied.
pub(super) const SPLIT_CACHE_ENTRIES: usize = 1 << 22;

/// The ways to split a set of flexible tasks between two agents, by agent 0's work `w0`:
/// the least agent-1 work and, separately, the least penalty among splits with that `w0`.
/// (Minimising the two separately keeps the table small and the bound valid.)
pub(super) struct Split {
    agent1: Vec<i64>,
    penalty: Vec<i64>,
}

impl Split {
    pub(super) fn of(work: &[Work], flexible: u128) -> Split {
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
