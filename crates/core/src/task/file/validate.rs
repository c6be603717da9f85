//! The rules of `docs/task-file.md` on top of the raw file: every name resolved,
//! every number checked, and the `TaskSet` built. The first problem found is reported, with
//! the position of the value (or key) that is wrong.

use std::collections::HashMap;

use super::raw::{RawAgentDuration, RawBlock, RawDuration, RawFile, RawResources, RawTask, S};
use crate::limits::{self, Range};
use crate::task::model::{
    Block, BlockShape, Duration, Mode, PerPhase, Phase, Task, TaskOption, TaskSet,
};

/// Most agents a file may declare (spec: 1..=8).
pub(super) const MAX_AGENTS: usize = 8;
/// Tolerance on the sum of mode weights (spec: ±1e-6).
pub(super) const WEIGHT_TOLERANCE: f64 = 1e-6;

/// A problem and where it is; `file.rs` turns it into a `LoadError`.
#[derive(Debug)]
pub(super) struct Problem {
    pub span: Option<std::ops::Range<usize>>,
    pub message: String,
}

type Result<T> = std::result::Result<T, Problem>;

fn at<T>(span: std::ops::Range<usize>, message: String) -> Result<T> {
    Err(Problem {
        span: Some(span),
        message,
    })
}

/// Ids of tasks and blocks: `[A-Za-z0-9_-]+`.
pub(super) fn is_valid_id(id: &str) -> bool {
    !id.is_empty()
        && id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

/// A count (of tasks, resources) within its range.
fn count(range: &Range, what: &str, n: usize, span: std::ops::Range<usize>) -> Result<()> {
    range
        .check_count(what, n as u64)
        .map(|_| ())
        .or_else(|e| at(span, e.to_string()))
}

/// A number within its range; the error names the field and the range, at the value.
fn in_range(range: &Range, field: String, value: &S<f64>) -> Result<f64> {
    range
        .check(&field, *value.get_ref())
        .or_else(|e| at(value.span(), e.to_string()))
}

fn check_id(kind: &str, id: &S<String>) -> Result<()> {
    if id.get_ref().is_empty() {
        return at(id.span(), format!("{kind} id is empty"));
    }
    if !is_valid_id(id.get_ref()) {
        return at(
            id.span(),
            format!(
                "{kind} id {:?} is not valid: ids use only A-Z, a-z, 0-9, '_' and '-'",
                id.get_ref()
            ),
        );
    }
    Ok(())
}

/// A list of unique, non-empty names (agents or resources), with its index.
fn name_list(what: &str, list: &[S<String>]) -> Result<(Vec<String>, HashMap<String, usize>)> {
    let mut names = Vec::with_capacity(list.len());
    let mut index = HashMap::with_capacity(list.len());
    for name in list {
        if name.get_ref().is_empty() {
            return at(name.span(), format!("{what} name is empty"));
        }
        if index.insert(name.get_ref().clone(), names.len()).is_some() {
            return at(
                name.span(),
                format!("duplicate {what} {:?}", name.get_ref()),
            );
        }
        names.push(name.get_ref().clone());
    }
    Ok((names, index))
}

pub(super) fn build(raw: RawFile) -> Result<TaskSet> {
    let missing = |key: &str| Problem {
        span: None,
        message: format!("missing key {key:?}"),
    };
    let version = raw.version.as_ref().ok_or_else(|| Problem {
        span: None,
        message: "missing key \"version\" (this loader reads `version = 1`)".into(),
    })?;
    if *version.get_ref() != 1 {
        return at(
            version.span(),
            format!(
                "unsupported version {}, this loader reads version 1",
                version.get_ref()
            ),
        );
    }

    let name = raw.name.ok_or_else(|| missing("name"))?;
    let agents_raw = raw.agents.as_ref().ok_or_else(|| missing("agents"))?;
    if agents_raw.get_ref().is_empty() {
        return at(
            agents_raw.span(),
            "agents is empty, at least one agent is required".into(),
        );
    }
    if agents_raw.get_ref().len() > MAX_AGENTS {
        return at(
            agents_raw.span(),
            format!(
                "{} agents declared, at most {MAX_AGENTS} are allowed",
                agents_raw.get_ref().len()
            ),
        );
    }
    let (agents, agent_index) = name_list("agent", agents_raw.get_ref())?;
    let (resources, resource_index) = match &raw.resources {
        Some(list) => {
            count(
                &limits::RESOURCES,
                "resources",
                list.get_ref().len(),
                list.span(),
            )?;
            name_list("resource", list.get_ref())?
        }
        None => (Vec::new(), HashMap::new()),
    };
    // Counts before anything is built from them: a file of a million tasks is refused, not
    // scheduled for hours. (The first table past the limit is blamed.)
    if let Some(t) = raw.task.get(limits::TASKS.hi as usize) {
        count(&limits::TASKS, "[[task]] tables", raw.task.len(), t.span())?;
    }
    if let Some(b) = raw.block.get(limits::TASKS.hi as usize) {
        count(
            &limits::TASKS,
            "[[block]] tables",
            raw.block.len(),
            b.span(),
        )?;
    }
    let names = Names {
        agent: &agent_index,
        resource: &resource_index,
    };

    let defaults: PerPhase<Vec<usize>> =
        match raw.defaults.as_ref().and_then(|d| d.resources.as_ref()) {
            Some(res) => {
                let mut out: PerPhase<Vec<usize>> = Default::default();
                for phase in Phase::ALL {
                    if let Some(list) = res.phases()[phase.index()] {
                        out[phase.index()] = names.resources("[defaults]", phase, list)?;
                    }
                }
                out
            }
            None => Default::default(),
        };

    // Ids first, so that `after` and `block` can be resolved in any order.
    let mut task_index: HashMap<&str, usize> = HashMap::with_capacity(raw.task.len());
    for (i, task) in raw.task.iter().enumerate() {
        let id = &task.get_ref().id;
        check_id("task", id)?;
        if task_index.insert(id.get_ref().as_str(), i).is_some() {
            return at(id.span(), format!("duplicate task id {:?}", id.get_ref()));
        }
    }
    let mut blocks = Vec::with_capacity(raw.block.len());
    let mut block_index: HashMap<&str, usize> = HashMap::with_capacity(raw.block.len());
    for (i, block) in raw.block.iter().enumerate() {
        let id = &block.get_ref().id;
        check_id("block", id)?;
        if block_index.insert(id.get_ref().as_str(), i).is_some() {
            return at(id.span(), format!("duplicate block id {:?}", id.get_ref()));
        }
        blocks.push(build_block(block.get_ref())?);
    }

    let mut tasks = Vec::with_capacity(raw.task.len());
    for task in &raw.task {
        tasks.push(build_task(
            task.get_ref(),
            &names,
            &task_index,
            &block_index,
            &defaults,
        )?);
    }
    check_cycles(&raw.task, &tasks)?;

    Ok(TaskSet {
        name: name.into_inner(),
        description: raw.description.map(S::into_inner).unwrap_or_default(),
        agents,
        resources,
        tasks,
        blocks,
    })
}

struct Names<'a> {
    agent: &'a HashMap<String, usize>,
    resource: &'a HashMap<String, usize>,
}

impl Names<'_> {
    /// One phase's resource list: declared, no repeats.
    fn resources(&self, owner: &str, phase: Phase, list: &[S<String>]) -> Result<Vec<usize>> {
        let mut out = Vec::with_capacity(list.len());
        for name in list {
            let Some(&r) = self.resource.get(name.get_ref()) else {
                return at(
                    name.span(),
                    format!(
                        "{owner}: resource {:?} is not declared in resources",
                        name.get_ref()
                    ),
                );
            };
            if out.contains(&r) {
                return at(
                    name.span(),
                    format!(
                        "{owner}: {} lists resource {:?} twice",
                        phase.name(),
                        name.get_ref()
                    ),
                );
            }
            out.push(r);
        }
        Ok(out)
    }
}

fn build_task(
    raw: &RawTask,
    names: &Names,
    task_index: &HashMap<&str, usize>,
    block_index: &HashMap<&str, usize>,
    defaults: &PerPhase<Vec<usize>>,
) -> Result<Task> {
    let id = raw.id.get_ref();
    let owner = format!("task {id:?}");

    // Allowed agents, in the order written: that is the order of `Task::options`.
    if raw.agents.get_ref().is_empty() {
        return at(
            raw.agents.span(),
            format!("{owner}: agents is empty, at least one allowed agent is required"),
        );
    }
    let mut allowed: Vec<usize> = Vec::with_capacity(raw.agents.get_ref().len());
    for name in raw.agents.get_ref() {
        let Some(&a) = names.agent.get(name.get_ref()) else {
            return at(
                name.span(),
                format!(
                    "{owner}: agent {:?} is not declared in agents",
                    name.get_ref()
                ),
            );
        };
        if allowed.contains(&a) {
            return at(
                name.span(),
                format!("{owner}: agent {:?} is listed twice", name.get_ref()),
            );
        }
        allowed.push(a);
    }

    let mut after = Vec::with_capacity(raw.after.len());
    for dep in &raw.after {
        if dep.get_ref() == id {
            return at(dep.span(), format!("{owner}: after names the task itself"));
        }
        let Some(&j) = task_index.get(dep.get_ref().as_str()) else {
            return at(
                dep.span(),
                format!("{owner}: after names unknown task {:?}", dep.get_ref()),
            );
        };
        if after.contains(&j) {
            return at(
                dep.span(),
                format!("{owner}: after names {:?} twice", dep.get_ref()),
            );
        }
        after.push(j);
    }

    let block = match &raw.block {
        Some(b) => match block_index.get(b.get_ref().as_str()) {
            Some(&k) => Some(k),
            None => {
                return at(
                    b.span(),
                    format!(
                        "{owner}: block {:?} is not declared (no [[block]] has that id)",
                        b.get_ref()
                    ),
                );
            }
        },
        None => None,
    };

    // A phase key in the task replaces the default for that phase; absent keys inherit.
    let mut resources = defaults.clone();
    let own = raw.resources.as_ref().map(RawResources::phases);
    if let Some(own) = own {
        for phase in Phase::ALL {
            if let Some(list) = own[phase.index()] {
                resources[phase.index()] = names.resources(&owner, phase, list)?;
            }
        }
    }

    let empty = Vec::new();
    let durations = raw.duration.as_ref().map_or(&empty, |d| &d.0);
    for (agent, _) in durations {
        check_named_agent(&owner, "duration", agent, names, &allowed)?;
    }
    let rejects = raw.reject.as_ref().map_or(&[][..], |r| &r.0[..]);
    for (agent, p) in rejects {
        check_named_agent(&owner, "reject", agent, names, &allowed)?;
        in_range(
            &limits::PROBABILITY,
            format!("{owner}: reject probability for {:?}", agent.get_ref()),
            p,
        )?;
    }

    let mut options = Vec::with_capacity(allowed.len());
    for (name, &a) in raw.agents.get_ref().iter().zip(&allowed) {
        let Some((key, table)) = durations
            .iter()
            .find(|(k, _)| k.get_ref() == name.get_ref())
        else {
            return at(
                name.span(),
                format!(
                    "{owner}: agent {:?} has no duration table [task.duration.{}]",
                    name.get_ref(),
                    name.get_ref()
                ),
            );
        };
        let duration = build_durations(&owner, key, table)?;
        let reject = rejects
            .iter()
            .find(|(k, _)| k.get_ref() == name.get_ref())
            .map_or(0.0, |(_, p)| *p.get_ref());
        options.push(TaskOption {
            agent: a,
            duration,
            reject,
        });
    }

    Ok(Task {
        id: id.clone(),
        options,
        after,
        block,
        resources,
    })
}

/// An agent named as a key of `duration` or `reject` must be declared and allowed for the
/// task: a table for an agent that cannot do the task is almost certainly a typo.
fn check_named_agent(
    owner: &str,
    what: &str,
    agent: &S<String>,
    names: &Names,
    allowed: &[usize],
) -> Result<()> {
    match names.agent.get(agent.get_ref()) {
        None => at(
            agent.span(),
            format!(
                "{owner}: {what} names agent {:?}, which is not declared in agents",
                agent.get_ref()
            ),
        ),
        Some(a) if !allowed.contains(a) => at(
            agent.span(),
            format!(
                "{owner}: {what} names agent {:?}, which is not one of the task's agents",
                agent.get_ref()
            ),
        ),
        Some(_) => Ok(()),
    }
}

fn build_durations(
    owner: &str,
    agent: &S<String>,
    table: &RawAgentDuration,
) -> Result<PerPhase<Duration>> {
    let mut out: [Option<Duration>; 3] = [None, None, None];
    for phase in Phase::ALL {
        let Some(raw) = table.phases()[phase.index()] else {
            return at(
                agent.span(),
                format!(
                    "{owner}: agent {:?} has no {} duration",
                    agent.get_ref(),
                    phase.name()
                ),
            );
        };
        let context = format!("{owner}: agent {:?} {}", agent.get_ref(), phase.name());
        out[phase.index()] = Some(build_duration(&context, raw)?);
    }
    match out {
        [Some(p), Some(e), Some(c)] => Ok([p, e, c]),
        // Unreachable: every phase was filled or returned an error above.
        _ => Err(Problem {
            span: Some(agent.span()),
            message: format!(
                "{owner}: agent {:?} has incomplete durations",
                agent.get_ref()
            ),
        }),
    }
}

/// A duration, a mode's mean or a mode's std: seconds in [`limits::DURATION_S`].
fn check_seconds(context: &str, what: &str, value: &S<f64>) -> Result<f64> {
    in_range(&limits::DURATION_S, format!("{context}: {what}"), value)
}

/// A mode's weight: above 0 and at most 1 (the weights then sum to 1).
fn check_weight(context: &str, value: &S<f64>) -> Result<f64> {
    let v = *value.get_ref();
    if v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        at(
            value.span(),
            format!(
                "{context}: weight {} is out of range (0, 1]",
                limits::number(v)
            ),
        )
    }
}

fn build_duration(context: &str, raw: &S<RawDuration>) -> Result<Duration> {
    match raw.get_ref() {
        RawDuration::Fixed(v) => {
            let v = check_seconds(context, "duration", &S::new(raw.span(), *v))?;
            Ok(Duration::fixed(v))
        }
        RawDuration::Modes(modes) => {
            if modes.is_empty() {
                return at(
                    raw.span(),
                    format!("{context}: the mode list is empty, give at least one mode"),
                );
            }
            let mut out = Vec::with_capacity(modes.len());
            for (k, mode) in modes.iter().enumerate() {
                let m = mode.get_ref();
                let ctx = format!("{context} mode {}", k + 1);
                out.push(Mode {
                    mean: check_seconds(&ctx, "mean", &m.mean)?,
                    std: check_seconds(&ctx, "std", &m.std)?,
                    weight: check_weight(&ctx, &m.weight)?,
                });
            }
            let sum: f64 = out.iter().map(|m| m.weight).sum();
            if (sum - 1.0).abs() > WEIGHT_TOLERANCE {
                return at(
                    raw.span(),
                    format!(
                        "{context}: mode weights sum to {}, they must sum to 1 (±1e-6)",
                        short(sum)
                    ),
                );
            }
            Ok(Duration { modes: out })
        }
    }
}

/// A float for a message: 0.8999999999999999 reads as 0.9.
fn short(v: f64) -> String {
    let s = format!("{v:.9}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

fn build_block(raw: &RawBlock) -> Result<Block> {
    let owner = format!("block {:?}", raw.id.get_ref());
    let shape = match raw.shape.get_ref().as_str() {
        "brick" => BlockShape::Brick,
        "cube" => BlockShape::Cube,
        "cylinder" => BlockShape::Cylinder,
        other => {
            return at(
                raw.shape.span(),
                format!("{owner}: shape {other:?} is not one of brick, cube, cylinder"),
            );
        }
    };
    let size: [f64; 3] = fixed_numbers(&owner, "size", &raw.size, XYZ, &[limits::BLOCK_SIZE_M; 3])?;
    if !is_color(raw.color.get_ref()) {
        return at(
            raw.color.span(),
            format!(
                "{owner}: color {:?} is not of the form #rrggbb",
                raw.color.get_ref()
            ),
        );
    }
    let start: [f64; 4] = fixed_numbers(&owner, "start", &raw.start, XYZ_YAW, &PLACE)?;
    let goal: [f64; 4] = fixed_numbers(&owner, "goal", &raw.goal, XYZ_YAW, &PLACE)?;
    Ok(Block {
        id: raw.id.get_ref().clone(),
        shape,
        size,
        color: raw.color.get_ref().clone(),
        start,
        goal,
    })
}

fn is_color(s: &str) -> bool {
    let b = s.as_bytes();
    b.len() == 7 && b[0] == b'#' && b[1..].iter().all(u8::is_ascii_hexdigit)
}

const XYZ: &[&str] = &["x", "y", "z"];
const XYZ_YAW: &[&str] = &["x", "y", "z", "yaw"];
/// The ranges of a block's `start` and `goal`: a position in the table frame and a yaw.
const PLACE: [Range; 4] = [
    limits::BLOCK_POSITION_M,
    limits::BLOCK_POSITION_M,
    limits::BLOCK_POSITION_M,
    limits::ANGLE_RAD,
];

/// An array of exactly N numbers, the k-th named `names[k]` and within `ranges[k]`.
fn fixed_numbers<const N: usize>(
    owner: &str,
    what: &str,
    raw: &S<Vec<S<f64>>>,
    names: &[&str],
    ranges: &[Range; N],
) -> Result<[f64; N]> {
    let list = raw.get_ref();
    if list.len() != N {
        return at(
            raw.span(),
            format!(
                "{owner}: {what} must have {N} numbers ({}), found {}",
                names.join(", "),
                list.len()
            ),
        );
    }
    let mut out = [0.0; N];
    for (k, (slot, v)) in out.iter_mut().zip(list).enumerate() {
        *slot = in_range(&ranges[k], format!("{owner}: {what} {}", names[k]), v)?;
    }
    Ok(out)
}

/// Finds one cycle of `after` edges, if any, and reports it as `a -> b -> a` where `a -> b`
/// means "a is after b" (the way the file reads), starting at the cycle's first task in file
/// order. Iterative so a long chain cannot overflow the stack.
fn check_cycles(raw: &[S<RawTask>], tasks: &[Task]) -> Result<()> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        Open,
        Done,
    }
    let mut mark = vec![Mark::New; tasks.len()];
    for root in 0..tasks.len() {
        if mark[root] != Mark::New {
            continue;
        }
        // (task, next edge to follow)
        let mut stack: Vec<(usize, usize)> = vec![(root, 0)];
        mark[root] = Mark::Open;
        while let Some(top) = stack.last_mut() {
            let (node, edge) = *top;
            let Some(&next) = tasks[node].after.get(edge) else {
                mark[node] = Mark::Done;
                stack.pop();
                continue;
            };
            top.1 += 1;
            match mark[next] {
                Mark::New => {
                    mark[next] = Mark::Open;
                    stack.push((next, 0));
                }
                Mark::Open => {
                    let from = stack.iter().position(|&(t, _)| t == next).unwrap_or(0);
                    let mut cycle: Vec<usize> = stack[from..].iter().map(|&(t, _)| t).collect();
                    let first = (0..cycle.len()).min_by_key(|&k| cycle[k]).unwrap_or(0);
                    cycle.rotate_left(first);
                    return report_cycle(raw, tasks, &cycle);
                }
                Mark::Done => {}
            }
        }
    }
    Ok(())
}

fn report_cycle(raw: &[S<RawTask>], tasks: &[Task], cycle: &[usize]) -> Result<()> {
    let mut ids: Vec<&str> = cycle.iter().map(|&t| tasks[t].id.as_str()).collect();
    if let Some(&first) = ids.first() {
        ids.push(first);
    }
    let message = format!("dependency cycle: {}", ids.join(" -> "));
    // Blame the `after` entry of the cycle's first task that leads into the cycle.
    let span = match (cycle.first(), cycle.get(1).or(cycle.first())) {
        (Some(&a), Some(&b)) => tasks[a]
            .after
            .iter()
            .position(|&j| j == b)
            .and_then(|k| raw[a].get_ref().after.get(k))
            .map(|s| s.span()),
        _ => None,
    };
    Err(Problem { span, message })
}
