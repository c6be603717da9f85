//! Writing a `TaskSet` as a version-1 file that loads back to an equal set.

use std::fmt::Write;

use super::validate::is_valid_id;
use crate::task::model::{Block, Duration, PerPhase, Phase, Task, TaskSet};

pub(super) fn to_toml(set: &TaskSet) -> String {
    let mut out = String::new();
    // `write!` into a String cannot fail; the results are ignored on purpose.
    let _ = writeln!(out, "version = 1");
    let _ = writeln!(out, "name = {}", string(&set.name));
    if !set.description.is_empty() {
        let _ = writeln!(out, "description = {}", string(&set.description));
    }
    let _ = writeln!(out);
    let _ = writeln!(out, "agents = {}", string_list(set.agents.iter()));
    if !set.resources.is_empty() {
        let _ = writeln!(out, "resources = {}", string_list(set.resources.iter()));
    }

    // A phase whose resources every task shares goes to [defaults], as the spec's example
    // does; the rest is written per task. An all-empty phase needs neither.
    let shared: [Option<&Vec<usize>>; 3] = Phase::ALL.map(|p| {
        let first = set.tasks.first().map(|t| &t.resources[p.index()])?;
        let same = set.tasks.iter().all(|t| &t.resources[p.index()] == first);
        (same && !first.is_empty()).then_some(first)
    });
    if shared.iter().any(Option::is_some) {
        let parts: Vec<String> = Phase::ALL
            .iter()
            .filter_map(|p| {
                shared[p.index()].map(|list| format!("{} = {}", p.name(), resources(set, list)))
            })
            .collect();
        let _ = writeln!(out);
        let _ = writeln!(out, "[defaults]");
        let _ = writeln!(out, "resources = {{ {} }}", parts.join(", "));
    }

    for task in &set.tasks {
        write_task(&mut out, set, task, &shared);
    }
    for block in &set.blocks {
        write_block(&mut out, block);
    }
    out
}

fn write_task(out: &mut String, set: &TaskSet, task: &Task, shared: &[Option<&Vec<usize>>; 3]) {
    let agent_name = |a: usize| set.agents.get(a).map_or("?", String::as_str);
    let _ = writeln!(out);
    let _ = writeln!(out, "[[task]]");
    let _ = writeln!(out, "id = {}", string(&task.id));
    let _ = writeln!(
        out,
        "agents = {}",
        string_list(task.options.iter().map(|o| agent_name(o.agent)))
    );
    if !task.after.is_empty() {
        let ids = task
            .after
            .iter()
            .map(|&j| set.tasks.get(j).map_or("?", |t| t.id.as_str()));
        let _ = writeln!(out, "after = {}", string_list(ids));
    }
    if let Some(b) = task.block {
        let id = set.blocks.get(b).map_or("?", |b| b.id.as_str());
        let _ = writeln!(out, "block = {}", string(id));
    }
    let own: Vec<String> = Phase::ALL
        .iter()
        .filter(|p| shared[p.index()].is_none() && !task.resources[p.index()].is_empty())
        .map(|p| {
            format!(
                "{} = {}",
                p.name(),
                resources(set, &task.resources[p.index()])
            )
        })
        .collect();
    if !own.is_empty() {
        let _ = writeln!(out, "resources = {{ {} }}", own.join(", "));
    }
    let rejects: Vec<String> = task
        .options
        .iter()
        .filter(|o| o.reject > 0.0)
        .map(|o| format!("{} = {}", key(agent_name(o.agent)), float(o.reject)))
        .collect();
    if !rejects.is_empty() {
        let _ = writeln!(out, "reject = {{ {} }}", rejects.join(", "));
    }
    for option in &task.options {
        let _ = writeln!(out, "[task.duration.{}]", key(agent_name(option.agent)));
        write_durations(out, &option.duration);
    }
}

fn write_durations(out: &mut String, durations: &PerPhase<Duration>) {
    for phase in Phase::ALL {
        let d = &durations[phase.index()];
        match d.modes.as_slice() {
            // Only an exact `Duration::fixed` may be written as a plain number.
            [m] if m.std == 0.0 && m.weight == 1.0 => {
                let _ = writeln!(out, "{} = {}", phase.name(), float(m.mean));
            }
            modes => {
                let _ = writeln!(out, "{} = [", phase.name());
                for m in modes {
                    let _ = writeln!(
                        out,
                        "  {{ mean = {}, std = {}, weight = {} }},",
                        float(m.mean),
                        float(m.std),
                        float(m.weight)
                    );
                }
                let _ = writeln!(out, "]");
            }
        }
    }
}

fn write_block(out: &mut String, block: &Block) {
    let _ = writeln!(out);
    let _ = writeln!(out, "[[block]]");
    let _ = writeln!(out, "id = {}", string(&block.id));
    let _ = writeln!(out, "shape = {}", string(block.shape.name()));
    let _ = writeln!(out, "size = {}", floats(&block.size));
    let _ = writeln!(out, "color = {}", string(&block.color));
    let _ = writeln!(out, "start = {}", floats(&block.start));
    let _ = writeln!(out, "goal = {}", floats(&block.goal));
}

fn resources(set: &TaskSet, list: &[usize]) -> String {
    string_list(
        list.iter()
            .map(|&r| set.resources.get(r).map_or("?", String::as_str)),
    )
}

/// Shortest text that reads back as the same f64 (Rust's `{:?}` is shortest-round-trip and
/// always has a `.` or exponent, so TOML sees a float), in TOML's spelling for non-finite.
fn float(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{v:?}")
    }
}

fn floats(values: &[f64]) -> String {
    let parts: Vec<String> = values.iter().map(|&v| float(v)).collect();
    format!("[{}]", parts.join(", "))
}

fn string_list<I>(items: I) -> String
where
    I: IntoIterator,
    I::Item: AsRef<str>,
{
    let parts: Vec<String> = items.into_iter().map(|s| string(s.as_ref())).collect();
    format!("[{}]", parts.join(", "))
}

/// A bare key when TOML allows one, else a quoted key.
fn key(name: &str) -> String {
    if is_valid_id(name) {
        name.to_string()
    } else {
        string(name)
    }
}

/// A TOML basic string.
fn string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}
