//! An independent check of a schedule against the rules of the spec. It shares no code with
//! the solvers: it reads the problem's data and the schedule and tests each rule directly.

use crate::task::{PerPhase, TaskSet};

use super::{Frozen, Observed, PlanParams, Problem, ProblemError, Schedule, TaskAgent};

/// What a valid schedule scores.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Evaluation {
    pub makespan: i64,
    /// Summed rejection penalty, in objective units.
    pub penalty: i64,
    /// `makespan * OBJECTIVE_SCALE + penalty`.
    pub objective: i64,
}

/// One broken rule, in words.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Violation(pub String);

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// Builds the model from the task file, plan and observed past, then checks the schedule.
pub fn validate_against(
    set: &TaskSet,
    params: &PlanParams,
    frozen: &Frozen,
    schedule: &Schedule,
) -> Result<Result<Evaluation, Vec<Violation>>, ProblemError> {
    let problem = Problem::with_frozen(set, params, frozen)?;
    Ok(validate(&problem, schedule))
}

/// Checks every rule; returns the objective, or every violation found.
pub fn validate(problem: &Problem, schedule: &Schedule) -> Result<Evaluation, Vec<Violation>> {
    let mut check = Checker {
        problem,
        schedule,
        bad: Vec::new(),
        // Which phase starts are facts rather than decisions.
        fact: vec![[false; 3]; problem.tasks.len()],
    };
    if schedule.tasks.len() != problem.tasks.len() {
        check.say(format!(
            "schedule has {} tasks, the problem {}",
            schedule.tasks.len(),
            problem.tasks.len()
        ));
        return Err(check.bad);
    }
    let mut penalty = 0i64;
    for i in 0..problem.tasks.len() {
        if let Some(p) = check.task(i) {
            penalty += p;
        }
    }
    // Violations are reported pair by pair, each pair's agent rule before its resource rule.
    let n = problem.tasks.len();
    for i in 0..n {
        for j in i + 1..n {
            check.one_task_per_agent(i, j);
            check.resource_phases_apart(i, j);
        }
    }
    check.precedence();
    if !check.bad.is_empty() {
        return Err(check.bad);
    }
    let makespan = schedule.makespan();
    Ok(Evaluation {
        makespan,
        penalty,
        objective: Problem::objective_units(makespan, penalty),
    })
}

/// The rules' shared state: the violations found so far, and which phase starts are facts
/// rather than decisions (the overlap rules do not apply between two facts).
struct Checker<'a> {
    problem: &'a Problem,
    schedule: &'a Schedule,
    bad: Vec<Violation>,
    fact: Vec<PerPhase<bool>>,
}

fn overlap(a: (i64, i64), b: (i64, i64)) -> bool {
    a.0.max(b.0) < a.1.min(b.1)
}

impl<'a> Checker<'a> {
    fn say(&mut self, msg: String) {
        self.bad.push(Violation(msg));
    }

    /// Task `i` on its own: an allowed agent, phases in order, and durations as planned or as
    /// observed. Returns the task's penalty, or `None` when its agent is not allowed.
    fn task(&mut self, i: usize) -> Option<i64> {
        let (problem, schedule): (&'a Problem, &'a Schedule) = (self.problem, self.schedule);
        let now = problem.now;
        let (task, st) = (&problem.tasks[i], &schedule.tasks[i]);
        let id = &task.id;
        let Some(ta) = task.agents.iter().find(|a| a.agent == st.agent) else {
            self.say(format!("{id}: agent #{} is not allowed", st.agent));
            return None;
        };
        let penalty = ta.penalty * (st.end - st.start);
        let bounds = [st.start, st.execution_start, st.completion_start, st.end];
        if bounds.windows(2).any(|w| w[0] > w[1]) {
            self.say(format!(
                "{id}: phase boundaries {bounds:?} are not in order"
            ));
            return Some(penalty);
        }
        match task.observed {
            None => {
                if st.start < now {
                    self.say(format!("{id}: starts at {} before now ({now})", st.start));
                }
                self.planned_durations(id, &bounds, ta, 0);
            }
            Some(obs) => self.observed(i, obs, &bounds, ta),
        }
        Some(penalty)
    }

    /// Phases `from..3` last exactly as planned.
    fn planned_durations(&mut self, id: &str, bounds: &[i64; 4], ta: &TaskAgent, from: usize) {
        for k in from..3 {
            if bounds[k + 1] - bounds[k] != ta.dur[k] {
                self.say(format!(
                    "{id}: phase {k} lasts {} ticks, planned {}",
                    bounds[k + 1] - bounds[k],
                    ta.dur[k]
                ));
            }
        }
    }

    /// Rule 4: an observed task keeps its agent and every observed boundary; the phase under
    /// way and the later ones follow from them.
    fn observed(&mut self, i: usize, obs: Observed, bounds: &[i64; 4], ta: &TaskAgent) {
        let (problem, schedule): (&'a Problem, &'a Schedule) = (self.problem, self.schedule);
        let id = &problem.tasks[i].id;
        let st = &schedule.tasks[i];
        if obs.agent != st.agent {
            self.say(format!("{id}: observed agent changed"));
        }
        let seen = [
            Some(obs.start),
            obs.execution_start,
            obs.completion_start,
            obs.end,
        ];
        for k in 0..4 {
            if let Some(t) = seen[k]
                && bounds[k] != t
            {
                self.say(format!(
                    "{id}: observed boundary {k} was {t}, schedule says {}",
                    bounds[k]
                ));
            }
        }
        for k in 0..3 {
            self.fact[i][k] = seen[k].is_some();
        }
        // The phase under way (first unseen end): a preparation lasts at least as
        // planned and until now (its execution may wait); an execution or completion
        // ends as planned, or now if that has passed. Later phases last as planned.
        if let Some(open) = (1..4).find(|&k| seen[k].is_none()) {
            let k = open - 1;
            let earliest = (bounds[k] + ta.dur[k]).max(problem.now);
            let ok = if k == 0 {
                bounds[open] >= earliest
            } else {
                bounds[open] == earliest
            };
            if !ok {
                self.say(format!(
                    "{id}: phase {k} under way ends at {}, expected {}{earliest}",
                    bounds[open],
                    if k == 0 { "at least " } else { "" }
                ));
            }
            self.planned_durations(id, bounds, ta, open);
        }
    }

    /// Rule 1: one task at a time per agent.
    fn one_task_per_agent(&mut self, i: usize, j: usize) {
        let (problem, schedule): (&'a Problem, &'a Schedule) = (self.problem, self.schedule);
        let (a, b) = (&schedule.tasks[i], &schedule.tasks[j]);
        let (ti, tj) = (&problem.tasks[i], &problem.tasks[j]);
        if a.agent == b.agent
            && !(self.fact[i][0] && self.fact[j][0])
            && overlap((a.start, a.end), (b.start, b.end))
        {
            self.say(format!(
                "{} and {} overlap on agent #{}",
                ti.id, tj.id, a.agent
            ));
        }
    }

    /// Rule 2: phases sharing a resource do not overlap.
    fn resource_phases_apart(&mut self, i: usize, j: usize) {
        let (problem, schedule): (&'a Problem, &'a Schedule) = (self.problem, self.schedule);
        let (a, b) = (&schedule.tasks[i], &schedule.tasks[j]);
        let (ti, tj) = (&problem.tasks[i], &problem.tasks[j]);
        for ki in 0..3 {
            for kj in 0..3 {
                let common = ti.uses[ki] & tj.uses[kj];
                if common != 0
                    && !(self.fact[i][ki] && self.fact[j][kj])
                    && overlap(a.phase(ki), b.phase(kj))
                {
                    let r = common.trailing_zeros() as usize;
                    self.say(format!(
                        "{} phase {ki} and {} phase {kj} overlap on resource {}",
                        ti.id, tj.id, problem.resources[r]
                    ));
                }
            }
        }
    }

    /// Rule 3: precedence between execution phases.
    fn precedence(&mut self) {
        let (problem, schedule) = (self.problem, self.schedule);
        for (i, task) in problem.tasks.iter().enumerate() {
            for &j in &task.after {
                let (a, b) = (&schedule.tasks[i], &schedule.tasks[j]);
                if !self.fact[i][1] && a.execution_start < b.completion_start {
                    self.say(format!(
                        "{} executes at {} before {} finishes executing at {}",
                        task.id, a.execution_start, problem.tasks[j].id, b.completion_start
                    ));
                }
                if problem.start_after_predecessors && !self.fact[i][0] && a.start < b.start {
                    self.say(format!(
                        "{} starts at {} before its predecessor {} starts at {} (the authors' rule)",
                        task.id, a.start, problem.tasks[j].id, b.start
                    ));
                }
            }
        }
    }
}
