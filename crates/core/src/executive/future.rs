//! A sampled future of the job played out as the cell runs it: each agent, when free, starts
//! the first available task of its own plan, and each start fixes the task's execution window
//! against the coworkers' tasks under way (the paper's reservation rule for the shared area).
//!
//! The rollout dispatch scores its alternatives in such futures (`future=world`), where a
//! plan's layout would place every task as early as the plan's resources allow.

use crate::scheduler::Schedule;
use crate::task::{AgentIdx, TaskIdx, TaskSet};

use super::{JobState, Status};

/// What the deciding agent does at the decision's tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Choice {
    /// Start this task now.
    Start(TaskIdx),
    /// Start nothing before this tick.
    WaitUntil(i64),
}

#[derive(Clone, Copy, Debug)]
struct Running {
    task: TaskIdx,
    /// The tick the task started.
    start: i64,
    /// Its execution window, `[from, to)`.
    window: (i64, i64),
    end: i64,
}

/// Plays one future out and returns its makespan in ticks, or `None` if it cannot finish
/// (a task no agent of the plan can start).
///
/// `ticks(t, a)` gives the sampled phase lengths of task `t` for agent `a`, in ticks; a phase
/// under way must already be drawn given how long it has lasted. `taken` are the tasks handed
/// over earlier in this decision (they start now, with their plan's agent), and `choice` is
/// what `agent` does now.
pub fn makespan(
    job: &JobState,
    plan: &Schedule,
    tick: f64,
    ticks: impl Fn(TaskIdx, AgentIdx) -> [i64; 3],
    taken: &[TaskIdx],
    agent: AgentIdx,
    choice: Choice,
) -> Option<i64> {
    let set = job.set();
    let n = set.tasks.len();
    let agents = set.agents.len();
    let now = (job.now() / tick).round() as i64;
    let at = |s: f64| (s / tick).round() as i64;
    // The start tick of every started task, and each agent's task under way.
    let mut started: Vec<Option<i64>> = vec![None; n];
    let mut current: Vec<Option<Running>> = vec![None; agents];
    let mut last_end = now;
    let mut history: Vec<(AgentIdx, Running)> = Vec::new();
    for (t, rec) in job.tasks().iter().enumerate() {
        match rec.status {
            Status::Done { agent: a } => {
                let [p, e, c] = rec.phase_start;
                let start = at(p.unwrap_or(0.0));
                let from = e.map_or(start, at);
                let to = c.map_or(from, at);
                let end = rec.end.map_or(to, at);
                started[t] = Some(start);
                history.push((
                    a,
                    Running {
                        task: t,
                        start,
                        window: (from, to),
                        end,
                    },
                ));
            }
            Status::Running { .. } => {
                started[t] = Some(at(rec.phase_start[0].unwrap_or(job.now())));
            }
            _ => {}
        }
    }
    // Tasks under way, in the order they started: a preparation's window is reserved against
    // the windows that were fixed when it began.
    let mut under_way: Vec<(i64, TaskIdx, AgentIdx)> = job
        .tasks()
        .iter()
        .enumerate()
        .filter_map(|(t, rec)| match rec.status {
            Status::Running { agent: a, .. } => Some((started[t]?, t, a)),
            _ => None,
        })
        .collect();
    under_way.sort();
    for &(start, t, a) in &under_way {
        let rec = job.task(t);
        let [p, e, c] = ticks(t, a);
        let running = match (rec.phase_start[1], rec.phase_start[2]) {
            (_, Some(cs)) => {
                let cs = at(cs);
                let from = rec.phase_start[1].map_or(cs, at);
                Running {
                    task: t,
                    start,
                    window: (from, cs),
                    end: (cs + c).max(now + 1),
                }
            }
            (Some(xs), None) => {
                let xs = at(xs);
                let to = (xs + e).max(now + 1);
                Running {
                    task: t,
                    start,
                    window: (xs, to),
                    end: to + c,
                }
            }
            (None, None) => {
                let others = history
                    .iter()
                    .filter(|(o, r)| *o != a && r.start <= start && r.end > start)
                    .map(|(_, r)| *r);
                let ready = (start + p).max(now + 1);
                let x = reserve(set, t, ready, e, others);
                Running {
                    task: t,
                    start,
                    window: (x, x + e),
                    end: x + e + c,
                }
            }
        };
        history.push((a, running));
        current[a] = Some(running);
    }
    // Each agent's queue: its own plan's tasks not started, in the plan's order.
    let mut queue: Vec<Vec<TaskIdx>> = vec![Vec::new(); agents];
    for (t, c) in plan.tasks.iter().enumerate() {
        if started[t].is_none() && c.agent < agents {
            queue[c.agent].push(t);
        }
    }
    for q in &mut queue {
        q.sort_by_key(|&t| (plan.tasks[t].start, plan.tasks[t].execution_start, t));
    }
    let mut left = started.iter().filter(|s| s.is_none()).count();
    let mut hold_until = vec![i64::MIN; agents];
    let mut forced: Vec<Option<TaskIdx>> = vec![None; agents];
    for &t in taken {
        forced[plan.tasks[t].agent] = Some(t);
    }
    match choice {
        Choice::Start(t) => forced[agent] = Some(t),
        Choice::WaitUntil(until) => hold_until[agent] = until,
    }
    let mut t = now;
    // Every round starts at least one task or moves time on to a change, and there are at
    // most `n` starts, so this bound is never reached in a well-formed future.
    for _ in 0..(4 * n + 8) * (agents + 1) {
        if left == 0 {
            break;
        }
        let mut moved = false;
        for &a in job.priority() {
            if current[a].is_some_and(|r| r.end > t) || hold_until[a] > t {
                continue;
            }
            let ready = |k: TaskIdx| {
                started[k].is_none()
                    && set.tasks[k]
                        .after
                        .iter()
                        .all(|&p| started[p].is_some_and(|s| s < t))
            };
            let pick = forced[a]
                .take()
                .filter(|_| t == now)
                .or_else(|| queue[a].iter().copied().find(|&k| ready(k)));
            let Some(k) = pick else {
                continue;
            };
            queue[a].retain(|&q| q != k);
            let [p, e, c] = ticks(k, a);
            let others = current
                .iter()
                .enumerate()
                .filter(|&(o, r)| o != a && r.is_some_and(|r| r.end > t))
                .filter_map(|(_, r)| *r);
            let x = reserve(set, k, t + p, e, others);
            let running = Running {
                task: k,
                start: t,
                window: (x, x + e),
                end: x + e + c,
            };
            started[k] = Some(t);
            current[a] = Some(running);
            last_end = last_end.max(running.end);
            left -= 1;
            moved = true;
        }
        if left == 0 {
            break;
        }
        if !moved {
            // The next tick at which anything can change: an agent comes free, a hold ends,
            // or a task started at `t` makes its dependents available.
            let next = current
                .iter()
                .flatten()
                .map(|r| r.end)
                .chain(hold_until.iter().copied())
                .chain(started.iter().flatten().map(|s| s + 1))
                .filter(|&x| x > t)
                .min()?;
            t = next;
        } else {
            // A start at `t` may free a dependent at `t + 1`.
            t += 1;
        }
    }
    if left > 0 {
        return None;
    }
    for r in current.iter().flatten() {
        last_end = last_end.max(r.end);
    }
    Some(last_end)
}

/// The paper's rule for the area ([`TaskSet::reserve_execution`]) against `others`.
fn reserve(
    set: &TaskSet,
    task: TaskIdx,
    ready: i64,
    e: i64,
    others: impl Iterator<Item = Running> + Clone,
) -> i64 {
    set.reserve_execution(task, ready, e, others.map(|r| (r.task, r.window)))
}
