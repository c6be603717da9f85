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
    Ended, OBJECTIVE_SCALE, Observed, Problem, ProblemTask, Schedule, SearchStats, Solution,
    SolveSettings, Solver, Status, TaskAgent, bounds, validate,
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

/// Builds the model: decision variables, then each constraint family in turn (no overlap per
/// agent and resource, precedence, objective). Every step posts to one [`Model`] in a fixed
/// order, so the solver sees the same model (and searches the same way) on every call.
fn build(problem: &Problem, deadline: Instant) -> Result<Built, Stop> {
    let mut b = ModelBuilder {
        problem,
        now: problem.now,
        horizon: problem.horizon(),
        deadline,
        model: Model::default(),
    };
    let tasks = b.decision_variables()?;
    let intervals = Intervals::of(problem, &tasks);
    b.post_no_overlap(&intervals)?;
    b.post_precedence(&tasks)?;
    let (ends, objective_terms) = b.task_ends(&tasks)?;
    let makespan = b.model.new_int_decision(0..=b.horizon.max(0));
    b.post_energy_cuts(&intervals, makespan)?;
    let objective = b.post_objective(ends, objective_terms, makespan)?;
    b.check_time()?;
    Ok(Built {
        model: b.model,
        tasks,
        objective,
    })
}

/// The model under construction and what every constraint family reads.
struct ModelBuilder<'p> {
    problem: &'p Problem,
    now: i64,
    horizon: i64,
    deadline: Instant,
    model: Model,
}

/// Per agent and per resource, the intervals rules 1 and 2 keep apart: decisions (in the
/// cumulatives) and facts (only their ends matter).
struct Intervals {
    agent_decisions: Vec<Vec<DecisionInterval>>,
    agent_facts: Vec<Vec<FactInterval>>,
    resource_decisions: Vec<Vec<DecisionInterval>>,
    resource_facts: Vec<Vec<FactInterval>>,
}

impl ModelBuilder<'_> {
    /// Building checks the deadline between families, since a large model takes a while.
    fn check_time(&self) -> Result<(), Stop> {
        if Instant::now() >= self.deadline {
            return Err(Stop::OutOfTime);
        }
        Ok(())
    }

    /// Decision variables: agent choice and execution start, task by task.
    fn decision_variables(&mut self) -> Result<Vec<TaskVar>, Stop> {
        let problem = self.problem;
        let mut tasks = Vec::with_capacity(problem.tasks.len());
        for task in &problem.tasks {
            let var = match task.observed {
                None => self.open_task(task)?,
                Some(obs) => self.observed_task(task, obs)?,
            };
            tasks.push(var);
            self.check_time()?;
        }
        Ok(tasks)
    }

    /// A task not yet observed: free execution start, and one Boolean per allowed agent when
    /// there is a choice (exactly one true).
    fn open_task(&mut self, task: &ProblemTask) -> Result<TaskVar, Stop> {
        let (now, horizon) = (self.now, self.horizon);
        let lo = task.agents.iter().map(|ta| task.release(ta, now)).min();
        let tail = task.agents.iter().map(|ta| ta.dur[1] + ta.dur[2]).min();
        let (Some(lo), Some(tail)) = (lo, tail) else {
            return Err(Stop::Infeasible); // no allowed agent
        };
        if lo > horizon - tail {
            return Err(Stop::Infeasible);
        }
        let model = &mut self.model;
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
                post_ge(model, o.chosen, x.into(), release.into())?;
            }
            let latest = horizon - o.ta.dur[1] - o.ta.dur[2];
            if latest < horizon - tail {
                post_ge(model, o.chosen, latest.into(), x.into())?;
            }
        }
        Ok(TaskVar {
            kind: Kind::Open,
            x,
            options,
        })
    }

    /// An observed task: its agent is fixed; its execution start is a constant once observed,
    /// a decision while it is still in preparation.
    fn observed_task(&mut self, task: &ProblemTask, obs: Observed) -> Result<TaskVar, Stop> {
        let Some(&ta) = task.agent(obs.agent) else {
            return Err(Stop::Infeasible); // Problem::with_frozen rules this out
        };
        let option = vec![OptionVar { ta, chosen: None }];
        if obs.execution_start.is_some() {
            let x = task.times(&ta, 0, self.now).execution_start;
            Ok(TaskVar {
                kind: Kind::Fixed,
                x: x.into(),
                options: option,
            })
        } else {
            let lo = task.release(&ta, self.now);
            let hi = self.horizon - ta.dur[1] - ta.dur[2];
            if lo > hi {
                return Err(Stop::Infeasible);
            }
            Ok(TaskVar {
                kind: Kind::Preparing,
                x: self.model.new_int_decision(lo..=hi),
                options: option,
            })
        }
    }

    /// Rule 1 (whole tasks per agent) and rule 2 (phases per resource): decisions that meet a
    /// fact come after it; decisions among themselves go into one unit-capacity cumulative.
    fn post_no_overlap(&mut self, iv: &Intervals) -> Result<(), Stop> {
        for (decisions, facts) in iv
            .agent_decisions
            .iter()
            .zip(&iv.agent_facts)
            .chain(iv.resource_decisions.iter().zip(&iv.resource_facts))
        {
            // A decision that meets a fact on the same agent or resource comes after it.
            for d in decisions {
                for f in facts.iter().filter(|f| f.task != d.task) {
                    post_ge(&mut self.model, d.present, d.start.into(), f.end.into())?;
                }
            }
            if decisions.len() > 1 {
                self.model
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
            self.check_time()?;
        }
        Ok(())
    }

    /// Rule 3: execution waits for the end of each predecessor's execution.
    fn post_precedence(&mut self, tasks: &[TaskVar]) -> Result<(), Stop> {
        let problem = self.problem;
        for (task, var) in problem.tasks.iter().zip(tasks) {
            if var.kind == Kind::Fixed {
                continue; // its execution start is a fact
            }
            for &j in &task.after {
                let before = completion_start(&problem.tasks[j], &tasks[j], self.now);
                self.model.linear(var.x).ge(before).post()?;
            }
        }
        Ok(())
    }

    /// Each task's end, and the penalty part of the objective: sum of penalty * task length.
    /// A task with an open agent choice gets its own end variable.
    fn task_ends(&mut self, tasks: &[TaskVar]) -> Result<(Vec<View<i64>>, IntLinearExp), Stop> {
        let now = self.now;
        let mut ends = Vec::with_capacity(tasks.len());
        let mut objective_terms = IntLinearExp::from(0);
        for (task, var) in self.problem.tasks.iter().zip(tasks) {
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
                        let end = self.model.new_int_decision(0..=self.horizon);
                        let mut tail = IntLinearExp::from(var.x);
                        for o in &var.options {
                            let b = o.chosen.map_or(View::from(1), View::from);
                            tail += b * (o.ta.dur[1] + o.ta.dur[2]);
                            objective_terms += b * (o.ta.penalty * o.ta.total());
                        }
                        self.model.linear(end).eq(tail).post()?;
                        ends.push(end);
                    }
                }
            }
        }
        Ok((ends, objective_terms))
    }

    /// Redundant energy cuts: huub's cumulative reasons by time tables only, which says little
    /// while choices are open. Decision intervals of one agent or resource are disjoint and lie in
    /// [now, makespan], so their chosen lengths add up to at most makespan - now.
    fn post_energy_cuts(&mut self, iv: &Intervals, makespan: View<i64>) -> Result<(), Stop> {
        for decisions in iv.agent_decisions.iter().chain(&iv.resource_decisions) {
            if decisions.len() > 1 {
                let mut energy = IntLinearExp::from(0);
                for d in decisions {
                    energy += d.present.map_or(View::from(1), View::from) * d.dur;
                }
                self.model
                    .linear(energy)
                    .le(makespan + (-self.now))
                    .post()?;
            }
        }
        Ok(())
    }

    /// Objective: makespan * SCALE + sum of penalty * task length, within the root bound and
    /// the worst case.
    fn post_objective(
        &mut self,
        ends: Vec<View<i64>>,
        mut objective_terms: IntLinearExp,
        makespan: View<i64>,
    ) -> Result<View<i64>, Stop> {
        let (problem, horizon) = (self.problem, self.horizon);
        let model = &mut self.model;
        if !ends.is_empty() {
            model.maximum(ends).result(makespan).post()?;
        } else {
            model.linear(makespan).eq(0).post()?;
        }
        // Every task charged its largest penalty over the whole horizon; when that loose bound
        // would not fit the integers, the problem's own bound (planned lengths), which
        // `Problem::with_frozen` has checked.
        let penalty_max: i128 = problem
            .tasks
            .iter()
            .map(|t| {
                t.agents.iter().map(|ta| ta.penalty).max().unwrap_or(0) as i128 * horizon as i128
            })
            .sum();
        let loose = horizon as i128 * OBJECTIVE_SCALE as i128 + penalty_max;
        let cap = crate::limits::MAX_OBJECTIVE_UNITS as i128;
        let upper = if loose <= cap {
            loose
        } else {
            problem.worst_objective().1.min(cap)
        } as i64;
        let lower = bounds::root_bound(problem);
        if lower > upper {
            return Err(Stop::Infeasible);
        }
        let objective = model.new_int_decision(lower..=upper);
        objective_terms += sum([(makespan, OBJECTIVE_SCALE)]);
        model.linear(objective).eq(objective_terms).post()?;
        Ok(objective)
    }
}

impl Intervals {
    /// Sorts every (task, option, phase) interval onto its agent and resources.
    fn of(problem: &Problem, tasks: &[TaskVar]) -> Intervals {
        let mut iv = Intervals {
            agent_decisions: vec![Vec::new(); problem.agents.len()],
            agent_facts: vec![Vec::new(); problem.agents.len()],
            resource_decisions: vec![Vec::new(); problem.resources.len()],
            resource_facts: vec![Vec::new(); problem.resources.len()],
        };
        for (i, (task, var)) in problem.tasks.iter().zip(tasks).enumerate() {
            for o in &var.options {
                iv.add_option(problem, i, task, var, o);
            }
        }
        iv
    }

    /// The intervals of task `i` on option `o`: the whole task on its agent, each phase on the
    /// resources it uses.
    fn add_option(
        &mut self,
        problem: &Problem,
        i: usize,
        task: &ProblemTask,
        var: &TaskVar,
        o: &OptionVar,
    ) {
        let now = problem.now;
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
            self.agent_facts[o.ta.agent].push(FactInterval {
                task: i,
                end: bounds[3],
            });
        } else if o.ta.total() > 0 {
            self.agent_decisions[o.ta.agent].push(DecisionInterval {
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
                    self.resource_facts[r].push(FactInterval {
                        task: i,
                        end: bounds[k + 1],
                    });
                } else if fixed_len(k) > 0 {
                    self.resource_decisions[r].push(DecisionInterval {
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
            ended: Ended::Complete,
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

        // The incumbent does not bound the model: huub 100.1 crashed (a segmentation fault in
        // CaDiCaL's conflict analysis) on jobs of tests/cp.rs whose objective was bounded by an
        // optimal incumbent, below it or at most it. The search runs as without one, and its
        // schedules replace the incumbent only where they beat it. One at the root bound is
        // optimal already.
        if incumbent.as_ref().is_some_and(|(_, o)| *o <= root) {
            proven_nothing_better(&mut out);
        } else {
            match build(problem, deadline) {
                Err(Stop::Infeasible) => proven_nothing_better(&mut out),
                Err(Stop::OutOfTime) => {}
                Ok(built) => self.search(problem, built, deadline, &mut out, proven_nothing_better),
            }
        }
        if let Some(s) = &out.schedule {
            debug_assert_eq!(
                validate(problem, s).map(|ev| ev.objective).ok(),
                out.objective
            );
        }
        out.solve_time = entry.elapsed();
        // The CP search has no node limit: short of a proof, the clock stopped it.
        if !matches!(out.status, Status::Optimal | Status::Infeasible) {
            out.ended = Ended::WallCap {
                at: out.stats.nodes,
            };
        }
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
        // The model does not know the incumbent, so a schedule no better is not taken: the
        // incumbent (the executive's last plan) stays unless something beats it.
        let to_beat = out.objective;
        let (status, _) = slv
            .solve()
            .on_solution(|sol| {
                let value = objective.val(sol);
                if to_beat.is_some_and(|b| value >= b) {
                    return;
                }
                let schedule = readout.schedule(problem, &built.tasks, sol);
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
            // Complete: the last solution is optimal, and when it did not beat the incumbent,
            // the incumbent is. Unsatisfiable: no schedule at all.
            HuubStatus::Complete | HuubStatus::Unsatisfiable => proven_nothing_better(out),
            HuubStatus::Satisfied | HuubStatus::Unknown => {}
        }
    }
}
