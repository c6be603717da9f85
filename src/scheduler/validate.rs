//! An independent check of a schedule against the rules of the spec. It shares no code with
//! the solvers: it reads the problem's data and the schedule and tests each rule directly.

use crate::task::{PerPhase, TaskSet};

use super::{Frozen, PlanParams, Problem, ProblemError, Schedule};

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
    let mut bad = Vec::new();
    let mut say = |msg: String| bad.push(Violation(msg));
    if schedule.tasks.len() != problem.tasks.len() {
        say(format!(
            "schedule has {} tasks, the problem {}",
            schedule.tasks.len(),
            problem.tasks.len()
        ));
        return Err(bad);
    }
    let now = problem.now;
    let mut penalty = 0i64;
    // Which phase starts are facts rather than decisions.
    let mut fact: Vec<PerPhase<bool>> = vec![[false; 3]; problem.tasks.len()];

    for (i, (task, st)) in problem.tasks.iter().zip(&schedule.tasks).enumerate() {
        let id = &task.id;
        let Some(ta) = task.agents.iter().find(|a| a.agent == st.agent) else {
            say(format!("{id}: agent #{} is not allowed", st.agent));
            continue;
        };
        penalty += ta.penalty * (st.end - st.start);
        let bounds = [st.start, st.execution_start, st.completion_start, st.end];
        if bounds.windows(2).any(|w| w[0] > w[1]) {
            say(format!(
                "{id}: phase boundaries {bounds:?} are not in order"
            ));
            continue;
        }
        match task.observed {
            None => {
                if st.start < now {
                    say(format!("{id}: starts at {} before now ({now})", st.start));
                }
                for k in 0..3 {
                    if bounds[k + 1] - bounds[k] != ta.dur[k] {
                        say(format!(
                            "{id}: phase {k} lasts {} ticks, planned {}",
                            bounds[k + 1] - bounds[k],
                            ta.dur[k]
                        ));
                    }
                }
            }
            Some(obs) => {
                if obs.agent != st.agent {
                    say(format!("{id}: observed agent changed"));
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
                        say(format!(
                            "{id}: observed boundary {k} was {t}, schedule says {}",
                            bounds[k]
                        ));
                    }
                }
                for k in 0..3 {
                    fact[i][k] = seen[k].is_some();
                }
                // The phase under way (first unseen end): a preparation lasts at least as
                // planned and until now (its execution may wait); an execution or completion
                // ends as planned, or now if that has passed. Later phases last as planned.
                if let Some(open) = (1..4).find(|&k| seen[k].is_none()) {
                    let k = open - 1;
                    let earliest = (bounds[k] + ta.dur[k]).max(now);
                    let ok = if k == 0 {
                        bounds[open] >= earliest
                    } else {
                        bounds[open] == earliest
                    };
                    if !ok {
                        say(format!(
                            "{id}: phase {k} under way ends at {}, expected {}{earliest}",
                            bounds[open],
                            if k == 0 { "at least " } else { "" }
                        ));
                    }
                    for k in open..3 {
                        if bounds[k + 1] - bounds[k] != ta.dur[k] {
                            say(format!(
                                "{id}: phase {k} lasts {} ticks, planned {}",
                                bounds[k + 1] - bounds[k],
                                ta.dur[k]
                            ));
                        }
                    }
                }
            }
        }
    }
    let overlap = |a: (i64, i64), b: (i64, i64)| a.0.max(b.0) < a.1.min(b.1);
    let n = problem.tasks.len();
    for i in 0..n {
        for j in i + 1..n {
            let (a, b) = (&schedule.tasks[i], &schedule.tasks[j]);
            let (ti, tj) = (&problem.tasks[i], &problem.tasks[j]);
            // Rule 1: one task at a time per agent.
            if a.agent == b.agent
                && !(fact[i][0] && fact[j][0])
                && overlap((a.start, a.end), (b.start, b.end))
            {
                say(format!(
                    "{} and {} overlap on agent #{}",
                    ti.id, tj.id, a.agent
                ));
            }
            // Rule 2: phases sharing a resource do not overlap.
            for ki in 0..3 {
                for kj in 0..3 {
                    let common = ti.uses[ki] & tj.uses[kj];
                    if common != 0
                        && !(fact[i][ki] && fact[j][kj])
                        && overlap(a.phase(ki), b.phase(kj))
                    {
                        let r = common.trailing_zeros() as usize;
                        say(format!(
                            "{} phase {ki} and {} phase {kj} overlap on resource {}",
                            ti.id, tj.id, problem.resources[r]
                        ));
                    }
                }
            }
        }
    }
    // Rule 3: precedence between execution phases.
    for (i, task) in problem.tasks.iter().enumerate() {
        for &j in &task.after {
            let (a, b) = (&schedule.tasks[i], &schedule.tasks[j]);
            if !fact[i][1] && a.execution_start < b.completion_start {
                say(format!(
                    "{} executes at {} before {} finishes executing at {}",
                    task.id, a.execution_start, problem.tasks[j].id, b.completion_start
                ));
            }
        }
    }
    if !bad.is_empty() {
        return Err(bad);
    }
    let makespan = schedule.makespan();
    Ok(Evaluation {
        makespan,
        penalty,
        objective: Problem::objective_units(makespan, penalty),
    })
}
