//! A sampled future of the job played out as the cell runs it: each agent, when free, starts
//! the first available task of its own plan, and each start fixes the task's execution window
//! against the coworkers' tasks under way (the paper's reservation rule for the shared area).
//!
//! An agent that may decline a task answers when it would start it: one that rejects is free
//! again a tick later, and the task joins the queue of the coworker who may do it, in the
//! plan's order (a re-plan gives it to them).
//!
//! The rollout dispatch scores its alternatives in such futures (`future=world`), where a
//! plan's layout would place every task as early as the plan's resources allow.

use crate::scheduler::Schedule;
use crate::task::{AgentIdx, TaskIdx};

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

/// A task under way at the decision: what has been observed of it, in ticks.
#[derive(Clone, Copy, Debug)]
struct UnderWay {
    start: i64,
    task: TaskIdx,
    agent: AgentIdx,
    execution_start: Option<i64>,
    completion_start: Option<i64>,
}

/// The cell at a decision, as far as it does not depend on the sampled durations: read once
/// per decision, then played out once per sample and alternative.
pub struct Cell<'a> {
    job: &'a JobState,
    now: i64,
    /// The start tick of every started task.
    started: Vec<Option<i64>>,
    /// The tasks done, with their observed windows, for the windows of the preparations under
    /// way.
    done: Vec<(AgentIdx, Running)>,
    /// The tasks under way, in the order they started.
    under_way: Vec<UnderWay>,
    /// Each agent's tasks of its own plan not started, in the plan's order.
    queue: Vec<Vec<TaskIdx>>,
    /// Where an agent that would be asked about a task goes if it declines: the coworker
    /// who gets the task (`None` where the agent is not asked).
    fallback: Vec<Vec<Option<AgentIdx>>>,
    /// The plan's order of the tasks, for a declined task's place in its new queue.
    order: Vec<(i64, i64, TaskIdx)>,
}

impl<'a> Cell<'a> {
    /// The cell of `job` at its current time, with each agent's queue from `plan` (`tick`
    /// seconds per tick).
    pub fn new(job: &'a JobState, plan: &'a Schedule, tick: f64) -> Cell<'a> {
        let set = job.set();
        let agents = set.agents.len();
        let at = |s: f64| (s / tick).round() as i64;
        let mut started = vec![None; set.tasks.len()];
        let mut done = Vec::new();
        let mut under_way = Vec::new();
        for (t, rec) in job.tasks().iter().enumerate() {
            let [p, e, c] = rec.phase_start;
            match rec.status {
                Status::Done { agent } => {
                    let start = at(p.unwrap_or(0.0));
                    let from = e.map_or(start, at);
                    let to = c.map_or(from, at);
                    let end = rec.end.map_or(to, at);
                    started[t] = Some(start);
                    let running = Running {
                        task: t,
                        start,
                        window: (from, to),
                        end,
                    };
                    done.push((agent, running));
                }
                Status::Running { agent, .. } => {
                    let start = at(p.unwrap_or(job.now()));
                    started[t] = Some(start);
                    under_way.push(UnderWay {
                        start,
                        task: t,
                        agent,
                        execution_start: e.map(at),
                        completion_start: c.map(at),
                    });
                }
                _ => {}
            }
        }
        under_way.sort_by_key(|u| (u.start, u.task));
        let mut queue = vec![Vec::new(); agents];
        for (t, c) in plan.tasks.iter().enumerate() {
            if started[t].is_none() && c.agent < agents {
                queue[c.agent].push(t);
            }
        }
        let order: Vec<_> = (0..plan.tasks.len())
            .map(|t| (plan.tasks[t].start, plan.tasks[t].execution_start, t))
            .collect();
        for q in &mut queue {
            q.sort_by_key(|&t| order[t]);
        }
        // As the executive hands over: an offer where the agent may decline and another may
        // do the task; an answer already given is not asked for again.
        let fallback = (0..set.tasks.len())
            .map(|t| {
                let open = matches!(
                    job.tasks()[t].status,
                    Status::Waiting | Status::Offered { .. }
                );
                (0..agents)
                    .map(|a| {
                        let asked = set.tasks[t].option_for(a).is_some_and(|o| o.reject > 0.0);
                        (open && asked)
                            .then(|| job.allowed(t).find(|&b| b != a))
                            .flatten()
                    })
                    .collect()
            })
            .collect();
        Cell {
            job,
            now: at(job.now()),
            started,
            done,
            under_way,
            queue,
            fallback,
            order,
        }
    }

    /// Plays one future out and returns its makespan in ticks, or `None` if it cannot finish
    /// (a task no agent of the plan can start).
    ///
    /// `ticks(t, a)` gives the sampled phase lengths of task `t` for agent `a`, in ticks; a
    /// phase under way must already be drawn given how long it has lasted. `declines(t, a)`
    /// says whether agent `a`, if asked, rejects task `t` in this future. `decided` says
    /// what agents do now: the choices made earlier in this decision (a task handed over, an
    /// agent held back), and last the one being scored. An agent not named follows its plan.
    pub fn makespan(
        &self,
        ticks: impl Fn(TaskIdx, AgentIdx) -> [i64; 3],
        declines: impl Fn(TaskIdx, AgentIdx) -> bool,
        decided: &[(AgentIdx, Choice)],
    ) -> Option<i64> {
        let set = self.job.set();
        let agents = set.agents.len();
        let now = self.now;
        let mut started = self.started.clone();
        let mut current: Vec<Option<Running>> = vec![None; agents];
        // The windows of the tasks under way, each reserved (for a preparation) against the
        // windows fixed when it began.
        let mut history = self.done.clone();
        for u in &self.under_way {
            let [p, e, c] = ticks(u.task, u.agent);
            let (window, end) = match (u.execution_start, u.completion_start) {
                (xs, Some(cs)) => ((xs.unwrap_or(cs), cs), (cs + c).max(now + 1)),
                (Some(xs), None) => {
                    let to = (xs + e).max(now + 1);
                    ((xs, to), to + c)
                }
                (None, None) => {
                    let others = history
                        .iter()
                        .filter(|(o, r)| *o != u.agent && r.start <= u.start && r.end > u.start)
                        .map(|(_, r)| (r.task, r.window));
                    let ready = (u.start + p).max(now + 1);
                    let x = set.reserve_execution(u.task, ready, e, others);
                    ((x, x + e), x + e + c)
                }
            };
            let running = Running {
                task: u.task,
                start: u.start,
                window,
                end,
            };
            history.push((u.agent, running));
            current[u.agent] = Some(running);
        }
        let mut queue = self.queue.clone();
        let mut left = started.iter().filter(|s| s.is_none()).count();
        let mut hold_until = vec![i64::MIN; agents];
        // A declined task reaches its new agent's executive a tick later.
        let mut not_before = vec![i64::MIN; set.tasks.len()];
        let mut asked = vec![false; set.tasks.len()];
        let mut forced: Vec<Option<TaskIdx>> = vec![None; agents];
        for &(a, choice) in decided {
            match choice {
                Choice::Start(t) => forced[a] = Some(t),
                Choice::WaitUntil(until) => hold_until[a] = until,
            }
        }
        let mut t = now;
        // Every round starts or declines at least one task, or moves time on to a change;
        // each task starts once and is declined at most once, so this bound is never reached
        // in a well-formed future.
        for _ in 0..(6 * set.tasks.len() + 8) * (agents + 1) {
            if left == 0 {
                break;
            }
            let mut moved = false;
            for &a in self.job.priority() {
                if current[a].is_some_and(|r| r.end > t) || hold_until[a] > t {
                    continue;
                }
                let ready = |k: TaskIdx| {
                    started[k].is_none()
                        && not_before[k] <= t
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
                moved = true;
                if let Some(b) = self.fallback[k][a].filter(|_| !asked[k]) {
                    asked[k] = true;
                    if declines(k, a) {
                        // Asked and declined: the agent is free at the next tick, and the
                        // task goes to its coworker.
                        hold_until[a] = t + 1;
                        not_before[k] = t + 1;
                        let at = queue[b].partition_point(|&q| self.order[q] < self.order[k]);
                        queue[b].insert(at, k);
                        continue;
                    }
                }
                let [p, e, c] = ticks(k, a);
                let others = current
                    .iter()
                    .enumerate()
                    .filter(|&(o, r)| o != a && r.is_some_and(|r| r.end > t))
                    .filter_map(|(_, r)| r.map(|r| (r.task, r.window)));
                let x = set.reserve_execution(k, t + p, e, others);
                current[a] = Some(Running {
                    task: k,
                    start: t,
                    window: (x, x + e),
                    end: x + e + c,
                });
                started[k] = Some(t);
                left -= 1;
            }
            if left == 0 {
                break;
            }
            if moved {
                // A start at `t` may free a dependent at `t + 1`.
                t += 1;
            } else {
                // The next tick at which anything can change: an agent comes free, a hold
                // ends, or a task started at `t` makes its dependents available.
                t = current
                    .iter()
                    .flatten()
                    .map(|r| r.end)
                    .chain(hold_until.iter().copied())
                    .chain(started.iter().flatten().map(|s| s + 1))
                    .filter(|&x| x > t)
                    .min()?;
            }
        }
        if left > 0 {
            return None;
        }
        // An agent starts a task only once its last one has ended, so each agent's last task
        // ends its share of the job.
        Some(current.iter().flatten().map(|r| r.end).fold(now, i64::max))
    }
}
