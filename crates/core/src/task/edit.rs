//! Rewrites durations in a task file's text in place, keeping everything else as it was
//! (comments, order, layout): `tandem calibrate` writes the robot's measured durations back
//! this way. The result is checked by loading it again.

use super::model::{Duration, PerPhase};
use super::{LoadError, TaskSet};

/// Why a task file's durations could not be rewritten.
#[derive(Debug, thiserror::Error)]
pub enum EditError {
    #[error("{origin}: {message}")]
    Syntax { origin: String, message: String },
    #[error("{origin}: no task `{task}`")]
    NoTask { origin: String, task: String },
    #[error("{origin}: task `{task}` does not allow agent `{agent}`")]
    NotAllowed {
        origin: String,
        task: String,
        agent: String,
    },
    #[error("the rewritten file does not load: {0}")]
    Reload(#[from] LoadError),
}

/// `text` (the task file `origin`) with `agent`'s three phase durations of each listed task
/// set to the given ones. Each task must exist and already allow `agent`.
pub fn set_durations(
    text: &str,
    origin: &str,
    agent: &str,
    durations: &[(String, PerPhase<Duration>)],
) -> Result<(String, TaskSet), EditError> {
    let syntax = |message: String| EditError::Syntax {
        origin: origin.to_string(),
        message,
    };
    let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e| syntax(format!("{e}")))?;
    let tasks = doc
        .get_mut("task")
        .and_then(|t| t.as_array_of_tables_mut())
        .ok_or_else(|| syntax("no [[task]] tables".to_string()))?;
    for (id, phases) in durations {
        let task = tasks
            .iter_mut()
            .find(|t| t.get("id").and_then(|v| v.as_str()) == Some(id.as_str()))
            .ok_or_else(|| EditError::NoTask {
                origin: origin.to_string(),
                task: id.clone(),
            })?;
        let allowed = task
            .get("agents")
            .and_then(|a| a.as_array())
            .is_some_and(|a| a.iter().any(|v| v.as_str() == Some(agent)));
        let table = task
            .get_mut("duration")
            .and_then(|d| d.as_table_like_mut())
            .and_then(|d| d.get_mut(agent))
            .and_then(|a| a.as_table_like_mut());
        let Some(table) = table.filter(|_| allowed) else {
            return Err(EditError::NotAllowed {
                origin: origin.to_string(),
                task: id.clone(),
                agent: agent.to_string(),
            });
        };
        for (name, duration) in ["preparation", "execution", "completion"]
            .into_iter()
            .zip(phases)
        {
            table.insert(name, toml_edit::Item::Value(value_of(duration)));
        }
    }
    let out = doc.to_string();
    let set = super::parse(&out, origin)?;
    Ok((out, set))
}

/// A duration as the file format writes it: a number when fixed, else a list of modes.
fn value_of(d: &Duration) -> toml_edit::Value {
    if d.is_fixed() {
        return toml_edit::Value::from(d.modes[0].mean);
    }
    let mut modes = toml_edit::Array::new();
    for m in &d.modes {
        let mut t = toml_edit::InlineTable::new();
        t.insert("mean", m.mean.into());
        t.insert("std", m.std.into());
        t.insert("weight", m.weight.into());
        modes.push(t);
    }
    toml_edit::Value::Array(modes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::model::Mode;

    const FILE: &str = r#"# a comment that stays
version = 1
name = "two"
agents = ["robot", "human"]

[[task]]
id = "a"
agents = ["robot", "human"]
[task.duration.robot]
preparation = 6.0   # modelled
execution = [{ mean = 4.0, std = 0.5, weight = 1.0 }]
completion = 3.0
[task.duration.human]
preparation = 4.0
execution = 3.0
completion = 2.0

[[task]]
id = "b"
agents = ["human"]
[task.duration.human]
preparation = 4.0
execution = 3.0
completion = 2.0
"#;

    fn measured() -> PerPhase<Duration> {
        [
            Duration::fixed(4.5),
            Duration {
                modes: vec![Mode {
                    mean: 1.5,
                    std: 0.2,
                    weight: 1.0,
                }],
            },
            Duration::fixed(0.0),
        ]
    }

    #[test]
    fn the_agents_durations_change_and_nothing_else() {
        let (out, set) =
            set_durations(FILE, "two.toml", "robot", &[("a".into(), measured())]).expect("edit");
        assert!(out.starts_with("# a comment that stays\n"), "{out}");
        let robot = set.agent_index("robot").expect("robot");
        let human = set.agent_index("human").expect("human");
        let a = &set.tasks[set.task_index("a").expect("a")];
        assert_eq!(a.option_for(robot).expect("robot").duration, measured());
        let before = crate::task::parse(FILE, "two.toml").expect("loads");
        let a0 = &before.tasks[before.task_index("a").expect("a")];
        assert_eq!(
            a.option_for(human).expect("human").duration,
            a0.option_for(human).expect("human").duration
        );
        assert_eq!(set.tasks[1], before.tasks[1]);
    }

    #[test]
    fn a_task_that_does_not_allow_the_agent_or_does_not_exist_is_refused() {
        let err = set_durations(FILE, "two.toml", "robot", &[("b".into(), measured())])
            .expect_err("b is the human's");
        assert_eq!(
            err.to_string(),
            "two.toml: task `b` does not allow agent `robot`"
        );
        let err = set_durations(FILE, "two.toml", "robot", &[("z".into(), measured())])
            .expect_err("no z");
        assert_eq!(err.to_string(), "two.toml: no task `z`");
    }
}
