//! A truth file: the realised durations and the human's answers of one episode, read from a
//! file instead of drawn, so that two implementations can run the very same episode (paired
//! runs, docs/study.md).
//!
//! ```json
//! {"version": 1,
//!  "tasks": {"t00": {"robot": [4, 3, 2], "human": [5, 3, 1], "human_rejects": false}},
//!  "planner": {"tasks": {"t00": {"robot": [6, 3, 2], "human": [4, 4, 1]}}}}
//! ```
//!
//! Times are seconds, `[preparation, execution, completion]`. Every task of the task file has
//! an entry, with a key for exactly the agents the task allows. `human_rejects` (default
//! false) is the answer of the agent named `human` when offered the task; it answers once per
//! task. `planner.tasks` (optional, same shape, `human_rejects` ignored) is the one duration
//! sample that the methods planning on a sample use. Keys not named here are ignored.

use serde_json::{Map, Value};

use crate::task::{AgentDurations, PerPhase, TaskSet};

/// The longest phase a truth file may give: a day, in seconds.
pub const MAX_PHASE_SECONDS: f64 = 86_400.0;

#[derive(Clone, Debug, PartialEq)]
pub struct Truth {
    /// Seconds per task, agent (every agent of the set) and phase. An agent that may not do a
    /// task gets the first allowed agent's values, which nothing reads.
    pub durations: AgentDurations,
    /// Whether the human declines each task when offered.
    pub human_rejects: Vec<bool>,
    /// The planner's one sample, in the same layout, when the file gives one.
    pub planner: Option<AgentDurations>,
}

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TruthError {
    #[error("{origin}:{line}:{column}: not JSON: {message}")]
    Syntax {
        origin: String,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{origin}: {field}: {problem}")]
    Field {
        origin: String,
        field: String,
        problem: String,
    },
}

struct Ctx<'a> {
    origin: &'a str,
}

impl Ctx<'_> {
    fn err(&self, field: impl Into<String>, problem: impl Into<String>) -> TruthError {
        TruthError::Field {
            origin: self.origin.to_string(),
            field: field.into(),
            problem: problem.into(),
        }
    }

    fn object<'v>(
        &self,
        v: Option<&'v Value>,
        field: &str,
    ) -> Result<&'v Map<String, Value>, TruthError> {
        match v {
            None => Err(self.err(field, "missing (an object is required)")),
            Some(Value::Object(m)) => Ok(m),
            Some(other) => Err(self.err(field, format!("is {other}, expected an object"))),
        }
    }

    /// One `[p, e, c]` entry: three finite numbers of seconds in [0, a day].
    fn phases(&self, v: &Value, field: &str) -> Result<PerPhase<f64>, TruthError> {
        let Value::Array(items) = v else {
            return Err(self.err(
                field,
                format!("is {v}, expected [preparation, execution, completion] in seconds"),
            ));
        };
        if items.len() != 3 {
            return Err(self.err(
                field,
                format!(
                    "has {} values, expected 3 (preparation, execution, completion)",
                    items.len()
                ),
            ));
        }
        let mut out = [0.0; 3];
        for (k, item) in items.iter().enumerate() {
            let f = format!("{field}[{k}]");
            let x = item
                .as_f64()
                .ok_or_else(|| self.err(&f, format!("is {item}, expected a number of seconds")))?;
            if !(x.is_finite() && (0.0..=MAX_PHASE_SECONDS).contains(&x)) {
                return Err(self.err(
                    &f,
                    format!(
                        "is {x}, allowed: a finite number of seconds in [0, {MAX_PHASE_SECONDS}]"
                    ),
                ));
            }
            out[k] = x;
        }
        Ok(out)
    }

    /// `tasks` (or `planner.tasks`): every task of the set with exactly its allowed agents.
    fn table(
        &self,
        set: &TaskSet,
        tasks: &Map<String, Value>,
        field: &str,
        with_answers: bool,
    ) -> Result<(AgentDurations, Vec<bool>), TruthError> {
        if let Some(unknown) = tasks.keys().find(|id| set.task_index(id).is_none()) {
            return Err(self.err(
                format!("{field}.{unknown}"),
                format!("no task \"{unknown}\" in the task file"),
            ));
        }
        let human = set.agent_index("human");
        let mut durations = Vec::with_capacity(set.tasks.len());
        let mut rejects = Vec::with_capacity(set.tasks.len());
        for task in &set.tasks {
            let tf = format!("{field}.{}", task.id);
            let entry = self.object(tasks.get(&task.id), &tf)?;
            let mut row: Vec<Option<PerPhase<f64>>> = vec![None; set.agents.len()];
            for (a, name) in set.agents.iter().enumerate() {
                let allowed = task.option_for(a).is_some();
                match (entry.get(name), allowed) {
                    (Some(v), true) => row[a] = Some(self.phases(v, &format!("{tf}.{name}"))?),
                    (None, true) => {
                        return Err(self.err(
                            format!("{tf}.{name}"),
                            "missing: the task allows this agent, so its durations are required",
                        ));
                    }
                    (Some(_), false) => {
                        return Err(self.err(
                            format!("{tf}.{name}"),
                            "the task does not allow this agent: give durations for its agents only",
                        ));
                    }
                    (None, false) => {}
                }
            }
            let first = row.iter().flatten().next().copied().unwrap_or([0.0; 3]);
            durations.push(row.into_iter().map(|r| r.unwrap_or(first)).collect());
            let rejects_it = match entry.get("human_rejects") {
                None => false,
                Some(_) if !with_answers => false,
                Some(Value::Bool(b)) => *b,
                Some(other) => {
                    return Err(self.err(
                        format!("{tf}.human_rejects"),
                        format!("is {other}, expected true or false"),
                    ));
                }
            };
            if rejects_it && human.is_none_or(|h| task.option_for(h).is_none()) {
                return Err(self.err(
                    format!("{tf}.human_rejects"),
                    "is true, but the task does not allow an agent named human",
                ));
            }
            rejects.push(rejects_it);
        }
        Ok((durations, rejects))
    }
}

/// Reads a truth file for `set`. `origin` names the file in messages.
pub fn parse(text: &str, origin: &str, set: &TaskSet) -> Result<Truth, TruthError> {
    let ctx = Ctx { origin };
    let root: Value = serde_json::from_str(text).map_err(|e| TruthError::Syntax {
        origin: origin.to_string(),
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    })?;
    let root = ctx.object(Some(&root), "(top level)")?;
    match root.get("version") {
        Some(v) if v.as_u64() == Some(1) => {}
        Some(v) => return Err(ctx.err("version", format!("is {v}, must be 1"))),
        None => return Err(ctx.err("version", "missing (must be 1)")),
    }
    let tasks = ctx.object(root.get("tasks"), "tasks")?;
    let (durations, human_rejects) = ctx.table(set, tasks, "tasks", true)?;
    let planner = match root.get("planner") {
        None => None,
        Some(p) => {
            let p = ctx.object(Some(p), "planner")?;
            let tasks = ctx.object(p.get("tasks"), "planner.tasks")?;
            Some(ctx.table(set, tasks, "planner.tasks", false)?.0)
        }
    };
    Ok(Truth {
        durations,
        human_rejects,
        planner,
    })
}
