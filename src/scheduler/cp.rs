//! The general CP model on huub: the reference and fallback solver.
//!
//! Every task `i` gets an execution start `x_i` and, when its agent is still open, one Boolean
//! `b_io` per allowed agent (exactly one true). All phase intervals are affine in `x_i` for a
//! fixed option, so each (task, option, phase) becomes one cumulative entry with usage `b_io`.
//! Observed phases ("facts") are not put into the cumulatives: every decision interval starts at
//! or after `now` and every fact started at or before it, so a decision interval that meets a
//! fact on the same agent or resource must start after the fact's end, a linear constraint.

use std::time::{Duration, Instant};

use huub::model::Model;
use huub::model::View;
use huub::model::expressions::IntLinearExp;
use huub::solver::branchers::{DecisionSelection, DomainSelection, IntBrancher};
use huub::solver::{
    self, SearchStrategy, Solver as HuubSolver, Status as HuubStatus, SwitchTrigger,
    TerminationSignal, Valuation,
};

use super::{
    OBJECTIVE_SCALE, Problem, ProblemTask, Schedule, SearchStats, Solution, SolveSettings, Solver,
    Status, TaskAgent, bounds, validate,
};

/// The CP model of [`Problem`] solved by huub's LCG branch and bound.
#[derive(Clone, Copy, Debug, Default)]
pub struct CpSolver;

/// How a task's execution start and agent are decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// Not observed: agent and `x` free, `start = x - p >= now`.
    Open,
    /// In preparation: agent and start fixed, `x >= max(start + p, now)` free.
    Preparing,
    /// Execution start observed: every boundary is a constant.
    Fixed,
}

/// The model's view of one agent option of one task.
#[derive(Clone, Copy, Debug)]
struct OptionVar {
    ta: TaskAgent,
    /// `None` when this option is certain (the only one, or observed).
    chosen: Option<View<bool>>,
}

#[derive(Clone, Debug)]
struct TaskVar {
    kind: Kind,
    /// Execution start; a constant for [`Kind::Fixed`].
    x: View<i64>,
    options: Vec<OptionVar>,
}

/// An interval whose start is a decision (at or after `now`), for one agent option.
#[derive(Clone, Copy, Debug)]
struct DecisionInterval {
    task: usize,
    start: View<i64>,
    dur: i64,
    /// Present iff this option is chosen; `None` when certain.
    present: Option<View<bool>>,
}

/// An interval whose start was observed: only its end matters to decisions.
#[derive(Clone, Copy, Debug)]
struct FactInterval {
    task: usize,
    end: View<i64>,
}

/// Why building or solving stopped without a search result.
enum Stop {
    /// The constraints are contradictory before search.
    Infeasible,
    /// The deadline passed while building.
    OutOfTime,
}

impl From<huub::constraints::Conflict<View<bool>>> for Stop {
    fn from(_: huub::constraints::Conflict<View<bool>>) -> Self {
        Stop::Infeasible
    }
}

/// The built model and the views needed to read a schedule back.
struct Built {
    model: Model,
    tasks: Vec<TaskVar>,
    objective: View<i64>,
}

fn sum(terms: impl IntoIterator<Item = (View<i64>, i64)>) -> IntLinearExp {
    let mut e = IntLinearExp::from(0);
    for (v, k) in terms {
        if k != 0 {
            e += v * k;
        }
    }
    e
}

/// `cond -> lhs >= rhs`, or unconditionally when `cond` is certain.
fn post_ge(
    model: &mut Model,
    cond: Option<View<bool>>,
    lhs: IntLinearExp,
    rhs: IntLinearExp,
) -> Result<(), Stop> {
    match cond {
        Some(b) => model.linear(lhs).ge(rhs).implied_by(b).post()?,
        None => model.linear(lhs).ge(rhs).post()?,
    }
    Ok(())
}

/// The end of task `t`'s execution (its completion start) as a linear expression.
fn completion_start(task: &ProblemTask, var: &TaskVar, now: i64) -> IntLinearExp {
    match var.kind {
        Kind::Fixed => {
            let o = &var.options[0];
            IntLinearExp::from(task.times(&o.ta, 0, now).completion_start)
        }
        _ => {
            let mut e = IntLinearExp::from(var.x);
            for o in &var.options {
                match o.chosen {
                    Some(b) if o.ta.dur[1] != 0 => e += b * o.ta.dur[1],
                    Some(_) => {}
                    None => e += o.ta.dur[1],
                }
            }
            e
        }
    }
}

fn build(
    problem: &Problem,
    objective_below: Option<i64>,
    deadline: Instant,
) -> Result<Built, Stop> {
    let now = problem.now;
    let horizon = problem.horizon();
    let mut model = Model::default();
    let out_of_time = || Instant::now() >= deadline;

    // Decision variables: agent choice and execution start.
    let mut tasks = Vec::with_capacity(problem.tasks.len());
    for task in &problem.tasks {
        let var = match task.observed {
            None => {
                let lo = task.agents.iter().map(|ta| task.release(ta, now)).min();
                let tail = task.agents.iter().map(|ta| ta.dur[1] + ta.dur[2]).min();
                let (Some(lo), Some(tail)) = (lo, tail) else {
                    return Err(Stop::Infeasible); // no allowed agent
                };
                if lo > horizon - tail {
                    return Err(Stop::Infeasible);
                }
                let x = model.new_int_decision(lo..=horizon - tail);
                let options: Vec<OptionVar> = if task.agents.len() == 1 {
                    vec![OptionVar {
                        ta: task.agents[0],
                        chosen: None,
                    }]
                } else {
                    task.agents
                        .iter()
                        .map(|&ta| OptionVar {
                            ta,
                            chosen: Some(model.new_bool_decision()),
                        })
                        .collect()
                };
                if options.len() > 1 {
                    let mut one = IntLinearExp::from(0);
                    for o in options.iter().filter_map(|o| o.chosen) {
                        one += o;
                    }
                    model.linear(one).eq(1).post()?;
                }
                // Each option's own release and horizon (the domain holds the loosest ones).
                for o in &options {
                    let release = task.release(&o.ta, now);
                    if release > lo {
                        post_ge(&mut model, o.chosen, x.into(), release.into())?;
                    }
                    let latest = horizon - o.ta.dur[1] - o.ta.dur[2];
                    if latest < horizon - tail {
                        post_ge(&mut model, o.chosen, latest.into(), x.into())?;
                    }
                }
                TaskVar {
                    kind: Kind::Open,
                    x,
                    options,
                }
            }
            Some(obs) => {
                let Some(&ta) = task.agent(obs.agent) else {
                    return Err(Stop::Infeasible); // Problem::with_frozen rules this out
                };
                let option = vec![OptionVar { ta, chosen: None }];
                if obs.execution_start.is_some() {
                    let x = task.times(&ta, 0, now).execution_start;
                    TaskVar {
                        kind: Kind::Fixed,
                        x: x.into(),
                        options: option,
                    }
                } else {
                    let lo = task.release(&ta, now);
                    let hi = horizon - ta.dur[1] - ta.dur[2];
                    if lo > hi {
                        return Err(Stop::Infeasible);
                    }
                    TaskVar {
                        kind: Kind::Preparing,
                        x: model.new_int_decision(lo..=hi),
                        options: option,
                    }
                }
            }
        };
        tasks.push(var);
        if out_of_time() {
            return Err(Stop::OutOfTime);
        }
    }

    // Rule 1: whole task intervals per agent. Rule 2: phases per resource.
    let mut agent_decisions: Vec<Vec<DecisionInterval>> = vec![Vec::new(); problem.agents.len()];
    let mut agent_facts: Vec<Vec<FactInterval>> = vec![Vec::new(); problem.agents.len()];
    let mut resource_decisions: Vec<Vec<DecisionInterval>> =
        vec![Vec::new(); problem.resources.len()];
    let mut resource_facts: Vec<Vec<FactInterval>> = vec![Vec::new(); problem.resources.len()];
    for (i, (task, var)) in problem.tasks.iter().zip(&tasks).enumerate() {
        for o in &var.options {
            let [p, e, c] = o.ta.dur;
            let x = var.x;
            // Phase boundaries of this option as views: start, x, completion start, end.
            let bounds: [View<i64>; 4] = match var.kind {
                Kind::Open => [x + (-p), x, x + e, x + (e + c)],
                Kind::Preparing => {
                    let start = task.observed.map_or(0, |obs| obs.start);
                    [start.into(), x, x + e, x + (e + c)]
                }
                Kind::Fixed => {
                    let tt = task.times(&o.ta, 0, now);
                    [tt.start, tt.execution_start, tt.completion_start, tt.end].map(View::from)
                }
            };
            let seen = task
                .observed
                .map(|obs| [Some(obs.start), obs.execution_start, obs.completion_start]);
            let is_fact = |k: usize| seen.is_some_and(|s| s[k].is_some());
            let dur = [p, e, c];
            let fixed_len = |k: usize| match var.kind {
                Kind::Fixed => {
                    let tt = task.times(&o.ta, 0, now);
                    let (a, b) = tt.phase(k);
                    b - a
                }
                _ => dur[k],
            };
            // The whole interval is a fact iff the task was observed at all.
            if task.observed.is_some() {
                agent_facts[o.ta.agent].push(FactInterval {
                    task: i,
                    end: bounds[3],
                });
            } else if o.ta.total() > 0 {
                agent_decisions[o.ta.agent].push(DecisionInterval {
                    task: i,
                    start: bounds[0],
                    dur: o.ta.total(),
                    present: o.chosen,
                });
            }
            for k in 0..3 {
                let uses = task.uses[k];
                for r in (0..problem.resources.len()).filter(|&r| uses & (1u64 << r) != 0) {
                    if is_fact(k) {
                        resource_facts[r].push(FactInterval {
                            task: i,
                            end: bounds[k + 1],
                        });
                    } else if fixed_len(k) > 0 {
                        resource_decisions[r].push(DecisionInterval {
                            task: i,
                            start: bounds[k],
                            dur: fixed_len(k),
                            present: o.chosen,
                        });
                    }
                }
            }
        }
    }
    for (decisions, facts) in agent_decisions
        .iter()
        .zip(&agent_facts)
        .chain(resource_decisions.iter().zip(&resource_facts))
    {
        // A decision that meets a fact on the same agent or resource comes after it.
        for d in decisions {
            for f in facts.iter().filter(|f| f.task != d.task) {
                post_ge(&mut model, d.present, d.start.into(), f.end.into())?;
            }
        }
        if decisions.len() > 1 {
            model
                .cumulative()
                .start_times(decisions.iter().map(|d| d.start).collect())
                .durations(decisions.iter().map(|d| View::from(d.dur)).collect())
                .usages(
                    decisions
                        .iter()
                        .map(|d| d.present.map_or(View::from(1), View::from))
                        .collect(),
                )
                .capacity(1)
                .post()?;
        }
        if out_of_time() {
            return Err(Stop::OutOfTime);
        }
    }

    // Rule 3: execution waits for the end of each predecessor's execution.
    for (task, var) in problem.tasks.iter().zip(&tasks) {
        if var.kind == Kind::Fixed {
            continue; // its execution start is a fact
        }
        for &j in &task.after {
            let before = completion_start(&problem.tasks[j], &tasks[j], now);
            model.linear(var.x).ge(before).post()?;
        }
    }

    // Objective: makespan * SCALE + sum of penalty * task length.
    let mut ends = Vec::with_capacity(tasks.len());
    let mut objective_terms = IntLinearExp::from(0);
    for (task, var) in problem.tasks.iter().zip(&tasks) {
        match var.kind {
            Kind::Fixed => {
                let tt = task.times(&var.options[0].ta, 0, now);
                ends.push(View::from(tt.end));
                objective_terms += var.options[0].ta.penalty * (tt.end - tt.start);
            }
            Kind::Preparing => {
                let ta = var.options[0].ta;
                let tail = ta.dur[1] + ta.dur[2];
                let start = task.observed.map_or(0, |obs| obs.start);
                ends.push(var.x + tail);
                // length = x + tail - start
                objective_terms += sum([(var.x, ta.penalty)]);
                objective_terms += ta.penalty * (tail - start);
            }
            Kind::Open => {
                if let [only] = var.options[..] {
                    ends.push(var.x + (only.ta.dur[1] + only.ta.dur[2]));
                    objective_terms += only.ta.penalty * only.ta.total();
                } else {
                    let end = model.new_int_decision(0..=horizon);
                    let mut tail = IntLinearExp::from(var.x);
                    for o in &var.options {
                        let b = o.chosen.map_or(View::from(1), View::from);
                        tail += b * (o.ta.dur[1] + o.ta.dur[2]);
                        objective_terms += b * (o.ta.penalty * o.ta.total());
                    }
                    model.linear(end).eq(tail).post()?;
                    ends.push(end);
                }
            }
        }
    }
    let makespan = model.new_int_decision(0..=horizon.max(0));
    // Redundant energy cuts: huub's cumulative reasons by time tables only, which says little
    // while choices are open. Decision intervals of one agent or resource are disjoint and lie in
    // [now, makespan], so their chosen lengths add up to at most makespan - now.
    for decisions in agent_decisions.iter().chain(&resource_decisions) {
        if decisions.len() > 1 {
            let mut energy = IntLinearExp::from(0);
            for d in decisions {
                energy += d.present.map_or(View::from(1), View::from) * d.dur;
            }
            model.linear(energy).le(makespan + (-now)).post()?;
        }
    }
    if !ends.is_empty() {
        model.maximum(ends).result(makespan).post()?;
    } else {
        model.linear(makespan).eq(0).post()?;
    }
    let penalty_max: i64 = problem
        .tasks
        .iter()
        .map(|t| t.agents.iter().map(|ta| ta.penalty).max().unwrap_or(0) * horizon)
        .sum();
    let lower = bounds::root_bound(problem);
    let upper = Problem::objective_units(horizon, penalty_max);
    if lower > upper {
        return Err(Stop::Infeasible);
    }
    let objective = model.new_int_decision(lower..=upper);
    objective_terms += sum([(makespan, OBJECTIVE_SCALE)]);
    model.linear(objective).eq(objective_terms).post()?;
    if let Some(bound) = objective_below {
        model.linear(objective).lt(bound).post()?;
    }
    if out_of_time() {
        return Err(Stop::OutOfTime);
    }
    Ok(Built {
        model,
        tasks,
        objective,
    })
}

/// Solver-side views to read one schedule out of a huub solution.
struct Readout {
    x: Vec<solver::View<i64>>,
    chosen: Vec<Vec<Option<solver::View<bool>>>>,
}

impl Readout {
    fn schedule(
        &self,
        problem: &Problem,
        tasks: &[TaskVar],
        sol: solver::Solution<'_>,
    ) -> Schedule {
        let tasks = problem
            .tasks
            .iter()
            .zip(tasks)
            .enumerate()
            .map(|(i, (task, var))| {
                let x = self.x[i].val(sol);
                // Exactly one option is chosen (posted sum = 1); a certain option has no Boolean.
                let o = var
                    .options
                    .iter()
                    .zip(&self.chosen[i])
                    .find(|(_, b)| b.is_none_or(|b| b.val(sol)))
                    .map_or(&var.options[0], |(o, _)| o);
                task.times(&o.ta, x, problem.now)
            })
            .collect();
        Schedule { tasks }
    }
}

impl Solver for CpSolver {
    fn name(&self) -> &'static str {
        "cp"
    }

    fn supports(&self, _problem: &Problem) -> bool {
        true
    }

    fn solve(&self, problem: &Problem, settings: &SolveSettings) -> Solution {
        let entry = Instant::now();
        let deadline = entry + settings.time_limit;
        let root = bounds::root_bound(problem);
        let incumbent = settings.incumbent.as_ref().and_then(|s| {
            validate(problem, s)
                .ok()
                .map(|ev| (s.clone(), ev.objective))
        });
        let mut out = Solution {
            status: Status::Unknown,
            schedule: None,
            objective: None,
            bound: root,
            solve_time: Duration::ZERO,
            solver: "cp",
            stats: SearchStats::default(),
        };
        if let Some((s, obj)) = &incumbent {
            out.status = Status::Feasible;
            out.schedule = Some(s.clone());
            out.objective = Some(*obj);
        }
        // A proof that nothing beats the incumbent makes it optimal; without one, infeasible.
        let proven_nothing_better = |out: &mut Solution| {
            if let Some(obj) = out.objective {
                out.status = Status::Optimal;
                out.bound = obj;
            } else {
                out.status = Status::Infeasible;
            }
        };

        match build(problem, incumbent.as_ref().map(|(_, o)| *o), deadline) {
            Err(Stop::Infeasible) => proven_nothing_better(&mut out),
            Err(Stop::OutOfTime) => {}
            Ok(built) => self.search(problem, built, deadline, &mut out, proven_nothing_better),
        }
        if let Some(s) = &out.schedule {
            debug_assert_eq!(
                validate(problem, s).map(|ev| ev.objective).ok(),
                out.objective
            );
        }
        out.solve_time = entry.elapsed();
        out
    }
}

impl CpSolver {
    fn search(
        &self,
        problem: &Problem,
        mut built: Built,
        deadline: Instant,
        out: &mut Solution,
        proven_nothing_better: impl Fn(&mut Solution),
    ) {
        let lowered: Result<(HuubSolver, _), _> = built.model.lower().restart(true).to_solver();
        let Ok((mut slv, map)) = lowered else {
            // Lowering fails only on a root conflict.
            proven_nothing_better(out);
            return;
        };
        if Instant::now() >= deadline {
            return;
        }
        let readout = Readout {
            x: built.tasks.iter().map(|t| map.get(&mut slv, t.x)).collect(),
            chosen: built
                .tasks
                .iter()
                .map(|t| {
                    t.options
                        .iter()
                        .map(|o| o.chosen.map(|b| map.get(&mut slv, b)))
                        .collect()
                })
                .collect(),
        };
        let objective = map.get(&mut slv, built.objective);
        // Earliest start first gives a list schedule quickly; the SAT search takes over after.
        let starts: Vec<_> = built
            .tasks
            .iter()
            .zip(&readout.x)
            .filter(|(t, _)| t.kind != Kind::Fixed)
            .map(|(_, &x)| x)
            .collect();
        IntBrancher::new_in(
            &mut slv,
            starts,
            DecisionSelection::Smallest,
            DomainSelection::IndomainMin,
        );
        // Alternating with the SAT heuristic (measured on random 20-40 task jobs) proves optimality
        // far more often than the list-schedule brancher alone.
        slv.set_search_strategy(SearchStrategy::Interleaved(SwitchTrigger::Conflicts(500)));
        slv.set_terminate_callback(Some(move || {
            if Instant::now() >= deadline {
                TerminationSignal::Terminate
            } else {
                TerminationSignal::Continue
            }
        }));

        let mut best: Option<(Schedule, i64)> = None;
        let mut improving = 0u64;
        let (status, _) = slv
            .solve()
            .on_solution(|sol| {
                let schedule = readout.schedule(problem, &built.tasks, sol);
                let value = objective.val(sol);
                debug_assert_eq!(
                    validate(problem, &schedule).map(|ev| ev.objective),
                    Ok(value)
                );
                improving += 1;
                best = Some((schedule, value));
            })
            .minimize(objective);
        let stats = slv.solver_statistics();
        out.stats = SearchStats {
            nodes: stats.sat_search_directives + stats.user_search_directives,
            solutions: improving,
        };
        if let Some((schedule, value)) = best {
            out.schedule = Some(schedule);
            out.objective = Some(value);
            out.status = Status::Feasible;
        }
        match status {
            // Complete: the last solution is optimal. Unsatisfiable: nothing below the incumbent.
            HuubStatus::Complete | HuubStatus::Unsatisfiable => proven_nothing_better(out),
            HuubStatus::Satisfied | HuubStatus::Unknown => {}
        }
    }
}
