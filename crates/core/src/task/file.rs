//! Version-1 TOML task files (`docs/task-file.md`): loading with every rule enforced,
//! and writing.
//!
//! Loading is two passes: serde reads the file into position-carrying raw structs
//! ([`raw`]; syntax, types and unknown keys), then [`validate`] applies the spec's rules and
//! builds the [`TaskSet`]. Every error names the file and, where known, the line and column of
//! the offending value or key.

mod raw;
mod validate;
mod write;

use std::fmt;
use std::ops::Range;
use std::path::Path;

use super::model::TaskSet;

/// 1-based line and column (in characters) of a position in a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Position {
    pub line: usize,
    pub column: usize,
}

impl Position {
    /// The position of byte `offset` of `text`; an offset past the end or inside a character
    /// is moved back, so any offset is safe.
    pub fn of_offset(text: &str, offset: usize) -> Position {
        let mut offset = offset.min(text.len());
        while !text.is_char_boundary(offset) {
            offset -= 1;
        }
        let before = &text[..offset];
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        Position {
            line: before.matches('\n').count() + 1,
            column: before[line_start..].chars().count() + 1,
        }
    }
}

/// A task file that cannot be used. `Display` gives `FILE:LINE:COL: problem`, or
/// `FILE: problem` when no position is known.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub struct LoadError {
    pub origin: String,
    pub position: Option<Position>,
    pub message: String,
}

impl LoadError {
    fn new(origin: &str, text: &str, span: Option<Range<usize>>, message: String) -> Self {
        LoadError {
            origin: origin.to_string(),
            position: span.map(|s| Position::of_offset(text, s.start)),
            message,
        }
    }
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.position {
            Some(p) => write!(
                f,
                "{}:{}:{}: {}",
                self.origin, p.line, p.column, self.message
            ),
            None => write!(f, "{}: {}", self.origin, self.message),
        }
    }
}

pub fn load(path: &Path) -> Result<TaskSet, LoadError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| LoadError {
        origin: origin.clone(),
        position: None,
        message: format!("cannot read file: {e}"),
    })?;
    parse(&text, &origin)
}

/// Parses and validates the text of a task file; `origin` names it in errors.
pub fn parse(text: &str, origin: &str) -> Result<TaskSet, LoadError> {
    let raw: raw::RawFile = toml::from_str(text)
        .map_err(|e| LoadError::new(origin, text, e.span(), toml_message(e.message())))?;
    validate::build(raw).map_err(|p| LoadError::new(origin, text, p.span, p.message))
}

/// Writes `set` as a version-1 file; `parse(&to_toml(&set), ..)` gives back an equal set.
pub fn to_toml(set: &TaskSet) -> String {
    write::to_toml(set)
}

/// toml/serde messages, in the file's vocabulary ("key", not "field"), on one line.
fn toml_message(message: &str) -> String {
    let one_line = message.trim().replace('\n', "; ");
    let quote_first = |rest: &str, word: &str| -> Option<String> {
        let (name, tail) = rest.split_once('`')?;
        Some(format!("{word} key {name:?}{tail}"))
    };
    for (prefix, word) in [
        ("unknown field `", "unknown"),
        ("missing field `", "missing"),
    ] {
        if let Some(m) = one_line
            .strip_prefix(prefix)
            .and_then(|rest| quote_first(rest, word))
        {
            return m;
        }
    }
    one_line
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::model::{Block, BlockShape, Duration, Mode, Task, TaskOption};

    /// The spec's example, made consistent (t04, t05 and b00 exist).
    const EXAMPLE: &str = r##"
version = 1
name = "case-6"                      # free text
description = "complex dependencies, allocatable tasks"

agents = ["robot", "human"]
resources = ["assembly_area", "shared_storage"]

[defaults]
resources = { preparation = [], execution = ["assembly_area"], completion = [] }

[[task]]
id = "t00"
agents = ["robot", "human"]
after = ["t04", "t05"]
block = "b00"
resources = { preparation = ["shared_storage"] }
reject = { human = 0.35 }

[task.duration.robot]
preparation = 4.0
execution = [
  { mean = 3.0, std = 0.6, weight = 0.8 },   # normal execution
  { mean = 9.0, std = 5.4, weight = 0.2 },   # failed attempt, redo
]
completion = 2.0
[task.duration.human]
preparation = 5.0
execution = 4.0
completion = 2.0

[[task]]
id = "t04"
agents = ["robot"]
[task.duration.robot]
preparation = 4
execution = 3
completion = 1

[[task]]
id = "t05"
agents = ["human"]
after = ["t04"]
resources = { execution = [] }
[task.duration.human]
preparation = 1
execution = 2.5
completion = 0

[[block]]
id = "b00"
shape = "brick"
size = [0.064, 0.032, 0.019]
color = "#d62728"
start = [0.45, -0.30, 0.0, 0.0]
goal  = [0.50,  0.00, 0.0, 1.5708]
"##;

    fn err(text: &str) -> String {
        match parse(text, "f.toml") {
            Ok(_) => panic!("expected an error for:\n{text}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    // 1.5708 is the spec's literal yaw, not an attempt at pi/2.
    #[allow(clippy::approx_constant)]
    fn spec_example_parses() {
        let set = parse(EXAMPLE, "example.toml").expect("example loads");
        assert_eq!(set.name, "case-6");
        assert_eq!(set.description, "complex dependencies, allocatable tasks");
        assert_eq!(set.agents, ["robot", "human"]);
        assert_eq!(set.resources, ["assembly_area", "shared_storage"]);
        assert_eq!(set.tasks.len(), 3);
        assert_eq!(set.blocks.len(), 1);

        let t00 = &set.tasks[0];
        assert_eq!(t00.id, "t00");
        assert_eq!(t00.after, [1, 2]);
        assert_eq!(t00.block, Some(0));
        // preparation replaced by the task, execution inherited from [defaults].
        assert_eq!(t00.resources, [vec![1], vec![0], vec![]]);
        assert_eq!(t00.options.len(), 2);
        let robot = &t00.options[0];
        assert_eq!(robot.agent, 0);
        assert_eq!(robot.reject, 0.0);
        assert_eq!(robot.duration[0], Duration::fixed(4.0));
        assert_eq!(
            robot.duration[1].modes,
            [
                Mode {
                    mean: 3.0,
                    std: 0.6,
                    weight: 0.8
                },
                Mode {
                    mean: 9.0,
                    std: 5.4,
                    weight: 0.2
                }
            ]
        );
        let human = &t00.options[1];
        assert_eq!(human.agent, 1);
        assert_eq!(human.reject, 0.35);
        assert_eq!(human.duration[1], Duration::fixed(4.0));

        // Integers accepted as seconds.
        assert_eq!(set.tasks[1].options[0].duration[0], Duration::fixed(4.0));
        assert_eq!(set.tasks[1].resources, [vec![], vec![0], vec![]]);
        // A phase key in the task replaces the default, even with an empty list.
        assert!(set.tasks[2].resources.iter().all(Vec::is_empty));
        assert_eq!(set.tasks[2].after, [1]);

        let b = &set.blocks[0];
        assert_eq!(b.shape, BlockShape::Brick);
        assert_eq!(b.size, [0.064, 0.032, 0.019]);
        assert_eq!(b.goal, [0.5, 0.0, 0.0, 1.5708]);
    }

    fn fixed3(p: f64, e: f64, c: f64) -> [Duration; 3] {
        [Duration::fixed(p), Duration::fixed(e), Duration::fixed(c)]
    }

    fn round_trip(set: &TaskSet) {
        let text = to_toml(set);
        let back = parse(&text, "written.toml")
            .unwrap_or_else(|e| panic!("written file does not load: {e}\n{text}"));
        assert_eq!(&back, set, "round trip changed the set; file was:\n{text}");
    }

    #[test]
    fn round_trip_spec_example() {
        round_trip(&parse(EXAMPLE, "example.toml").expect("example loads"));
    }

    #[test]
    fn round_trip_awkward_values() {
        let set = TaskSet {
            name: "quotes \" and \\ and\nnewline".into(),
            description: String::new(),
            agents: vec!["robot arm".into(), "human".into(), "é".into()],
            resources: vec!["a".into(), "b".into()],
            tasks: vec![
                Task {
                    id: "x-1".into(),
                    options: vec![
                        TaskOption {
                            agent: 2,
                            // In range (at most a day) but awkward to write back exactly.
                            duration: fixed3(0.1 + 0.2, 1e-300, 86399.99999999999),
                            reject: 1.0 / 3.0,
                        },
                        TaskOption {
                            agent: 0,
                            duration: [
                                Duration {
                                    // One mode with spread must stay an array.
                                    modes: vec![Mode {
                                        mean: 2.0,
                                        std: 0.5,
                                        weight: 1.0,
                                    }],
                                },
                                Duration {
                                    // Weight off 1 within tolerance: must not become fixed.
                                    modes: vec![Mode {
                                        mean: 2.0,
                                        std: 0.0,
                                        weight: 1.0 - 5e-7,
                                    }],
                                },
                                Duration {
                                    modes: vec![
                                        Mode {
                                            mean: 0.0,
                                            std: 0.0,
                                            weight: 0.7,
                                        },
                                        Mode {
                                            mean: 86_400.0,
                                            std: 3.0,
                                            weight: 0.3,
                                        },
                                    ],
                                },
                            ],
                            reject: 0.0,
                        },
                    ],
                    after: vec![1],
                    block: None,
                    resources: [vec![1, 0], vec![], vec![0]],
                },
                Task {
                    id: "Y_2".into(),
                    options: vec![TaskOption {
                        agent: 1,
                        duration: fixed3(0.0, 7.0, 0.0),
                        reject: 1.0,
                    }],
                    after: vec![],
                    block: Some(1),
                    resources: [vec![], vec![], vec![0]],
                },
            ],
            blocks: vec![
                Block {
                    id: "b0".into(),
                    shape: BlockShape::Cylinder,
                    size: [0.03, 0.03, 0.05],
                    color: "#00FFaa".into(),
                    start: [-0.0, 1e-9, 0.0, -std::f64::consts::PI],
                    goal: [0.5, 0.25, 0.019, 0.0],
                },
                Block {
                    id: "b1".into(),
                    shape: BlockShape::Cube,
                    size: [0.02, 0.02, 0.02],
                    color: "#000000".into(),
                    start: [0.0; 4],
                    goal: [1.0; 4],
                },
            ],
        };
        round_trip(&set);
    }

    #[test]
    fn round_trip_shared_resources_and_minimal() {
        let task = |id: &str, after: Vec<usize>| Task {
            id: id.into(),
            options: vec![TaskOption {
                agent: 0,
                duration: fixed3(1.0, 2.0, 3.0),
                reject: 0.0,
            }],
            after,
            block: None,
            resources: [vec![0], vec![1], vec![]],
        };
        let set = TaskSet {
            name: "shared".into(),
            description: "every task shares its resources".into(),
            agents: vec!["solo".into()],
            resources: vec!["r0".into(), "r1".into()],
            tasks: vec![task("a", vec![]), task("b", vec![0]), task("c", vec![1, 0])],
            blocks: vec![],
        };
        let text = to_toml(&set);
        assert!(text.contains("[defaults]"), "{text}");
        round_trip(&set);

        let empty = TaskSet {
            name: String::new(),
            description: String::new(),
            agents: vec!["a".into()],
            resources: vec![],
            tasks: vec![],
            blocks: vec![],
        };
        round_trip(&empty);
    }

    const HEAD: &str = "version = 1\nname = \"n\"\nagents = [\"r\"]\n";

    fn task(id: &str, after: &str) -> String {
        format!(
            "[[task]]\nid = \"{id}\"\nagents = [\"r\"]\nafter = [{after}]\n\
             [task.duration.r]\npreparation = 1\nexecution = 1\ncompletion = 1\n"
        )
    }

    #[test]
    fn cycle_of_two_is_reported_in_order() {
        let text = format!(
            "{HEAD}{}{}{}",
            task("t01", ""),
            task("t03", "\"t07\""),
            task("t07", "\"t01\", \"t03\"")
        );
        assert_eq!(
            err(&text),
            "f.toml:15:10: dependency cycle: t03 -> t07 -> t03"
        );
    }

    #[test]
    fn cycle_of_three_starts_at_first_task_in_file() {
        // Arrows follow `after` (t1 is after t3), starting at the cycle's first task in file.
        let text = format!(
            "{HEAD}{}{}{}",
            task("t1", "\"t3\""),
            task("t2", "\"t1\""),
            task("t3", "\"t2\"")
        );
        assert_eq!(
            err(&text),
            "f.toml:7:10: dependency cycle: t1 -> t3 -> t2 -> t1"
        );
    }

    #[test]
    fn positions_count_lines_and_characters() {
        let text = "a\né b\n";
        assert_eq!(
            Position::of_offset(text, 0),
            Position { line: 1, column: 1 }
        );
        assert_eq!(
            Position::of_offset(text, 5),
            Position { line: 2, column: 3 }
        );
        // Inside a character or past the end: no panic.
        assert_eq!(Position::of_offset(text, 3).line, 2);
        assert_eq!(Position::of_offset(text, 999).line, 3);
    }

    #[test]
    fn weights_message_is_readable() {
        let text = format!(
            "{HEAD}[[task]]\nid = \"t02\"\nagents = [\"r\"]\n[task.duration.r]\npreparation = 1\n\
             execution = [{{ mean = 1, std = 0, weight = 0.6 }}, {{ mean = 2, std = 0, weight = 0.3 }}]\n\
             completion = 1\n"
        );
        assert_eq!(
            err(&text),
            "f.toml:9:13: task \"t02\": agent \"r\" execution: mode weights sum to 0.9, \
             they must sum to 1 (±1e-6)"
        );
    }

    #[test]
    fn never_panics_on_junk() {
        for text in [
            "",
            "\u{0}",
            "[[task]]",
            "version = 1",
            "version = 1\nname = 1",
            "task = 3",
            "version = 1\nname = \"x\"\nagents = [\"a\"]\n[[task]]\nid = \"t\"\nagents = [\"a\"]\nduration = 5",
            "version = 1\nname = \"x\"\nagents = [\"a\"]\n[[task]]\nid = \"t\"\nagents = [\"a\"]\n[task.duration.a]\npreparation = [1]",
            "version = 1\nname = \"x\"\nagents = [\"a\"]\n[[block]]\nid = \"b\"\nshape = \"cube\"\nsize = []\ncolor = \"#\"\nstart = []\ngoal = []",
        ] {
            assert!(parse(text, "junk").is_err(), "{text:?} should not load");
        }
    }
}
