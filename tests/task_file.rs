//! The loader's rules, one malformed file each, checked through the real `tandem check`:
//! exit code 2, the file named, the position of the offending value where it is knowable,
//! and a phrase naming the problem.

use std::path::PathBuf;
use std::process::{Command, Output};

/// A small consistent file; every bad case is this with one edit, so positions below are
/// the line numbers of this text (written at the left margin to keep columns obvious).
const GOOD: &str = r##"version = 1
name = "good"
description = "a small consistent file"
agents = ["robot", "human"]
resources = ["area", "storage"]

[defaults]
resources = { execution = ["area"] }

[[task]]
id = "t01"
agents = ["robot", "human"]
block = "b00"
resources = { preparation = ["storage"] }
reject = { human = 0.25 }
[task.duration.robot]
preparation = 4
execution = [
  { mean = 3.0, std = 0.6, weight = 0.8 },
  { mean = 9.0, std = 5.4, weight = 0.2 },
]
completion = 2.0
[task.duration.human]
preparation = 5.0
execution = 4.0
completion = 2.0

[[task]]
id = "t02"
agents = ["human"]
after = ["t01"]
[task.duration.human]
preparation = 1
execution = 2
completion = 1

[[task]]
id = "t03"
agents = ["robot"]
after = ["t02"]
[task.duration.robot]
preparation = 1
execution = 2
completion = 1

[[block]]
id = "b00"
shape = "brick"
size = [0.064, 0.032, 0.019]
color = "#d62728"
start = [0.45, -0.30, 0.0, 0.0]
goal = [0.50, 0.00, 0.0, 1.5708]
"##;

/// GOOD with `from` (which must occur exactly once) replaced by `to`.
fn edit(from: &str, to: &str) -> String {
    assert_eq!(
        GOOD.matches(from).count(),
        1,
        "{from:?} must occur once in GOOD"
    );
    GOOD.replacen(from, to, 1)
}

/// A fresh directory per test, so parallel tests never share a file.
fn write_case(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tandem-task-file-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create temp dir");
    let path = dir.join("case.toml");
    std::fs::write(&path, text).expect("write case");
    path
}

fn check(path: &PathBuf) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("check")
        .arg(path)
        .output()
        .expect("run tandem")
}

/// Asserts that `tandem check` rejects `text` with exit code 2, naming the file, at
/// `FILE:pos:` when `pos` is given, with `phrase` in the message.
fn expect_error(name: &str, text: &str, pos: Option<&str>, phrase: &str) {
    let path = write_case(name, text);
    let out = check(&path);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "exit code; stderr:\n{stderr}");
    let file = path.display().to_string();
    assert!(
        stderr.contains(&file),
        "stderr does not name {file}:\n{stderr}"
    );
    match pos {
        Some(pos) => {
            let at = format!("{file}:{pos}: ");
            assert!(stderr.contains(&at), "expected position {pos}:\n{stderr}");
        }
        None => {
            let at = format!("{file}: ");
            assert!(stderr.contains(&at), "expected no position:\n{stderr}");
        }
    }
    assert!(stderr.contains(phrase), "expected {phrase:?} in:\n{stderr}");
    let _ = std::fs::remove_dir_all(path.parent().expect("temp dir"));
}

macro_rules! bad {
    ($name:ident, $text:expr, $pos:expr, $phrase:expr) => {
        #[test]
        fn $name() {
            expect_error(stringify!($name), &$text, $pos, $phrase);
        }
    };
}

#[test]
fn good_file_exits_0_with_one_line_summary() {
    let path = write_case("good", GOOD);
    let out = check(&path);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "stderr:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(stdout.lines().count(), 1, "{stdout}");
    assert!(
        stdout.starts_with(&format!(
            "{}: ok: \"good\", 3 tasks (1 allocatable), 2 edges",
            path.display()
        )),
        "{stdout}"
    );
    assert!(
        stdout.contains("2 agents, 2 resources, 1 blocks"),
        "{stdout}"
    );
    let _ = std::fs::remove_dir_all(path.parent().expect("temp dir"));
}

// --- syntax, keys, types ---
bad!(
    syntax_error,
    edit("name = \"good\"", "name = \"good"),
    Some("2:13"),
    "invalid basic string"
);
bad!(
    unknown_top_level_key,
    edit("description =", "descriptoin ="),
    Some("3:1"),
    "unknown key \"descriptoin\""
);
bad!(
    unknown_task_key,
    edit("block = \"b00\"", "blok = \"b00\""),
    Some("13:1"),
    "unknown key \"blok\""
);
bad!(
    unknown_duration_key,
    edit("preparation = 4\n", "prep = 4\n"),
    Some("17:1"),
    "unknown key \"prep\""
);
bad!(
    unknown_defaults_phase,
    edit("{ execution = [\"area\"] }", "{ exection = [\"area\"] }"),
    Some("8:15"),
    "unknown key \"exection\""
);
bad!(
    wrong_type_agents,
    edit(
        "agents = [\"robot\", \"human\"]\nres",
        "agents = \"robot\"\nres"
    ),
    Some("4:10"),
    "invalid type"
);
bad!(
    wrong_type_duration,
    edit("execution = 4.0", "execution = \"4\""),
    Some("25:13"),
    "invalid type"
);
bad!(
    missing_name,
    edit("name = \"good\"\n", ""),
    None,
    "missing key \"name\""
);
bad!(
    mode_missing_std,
    edit(
        "{ mean = 3.0, std = 0.6, weight = 0.8 }",
        "{ mean = 3.0, weight = 0.8 }"
    ),
    Some("19:3"),
    "missing key \"std\""
);

// --- version ---
bad!(
    wrong_version,
    edit("version = 1", "version = 2"),
    Some("1:11"),
    "unsupported version 2"
);
bad!(
    missing_version,
    edit("version = 1\n", ""),
    None,
    "missing key \"version\""
);

// --- agents and resources ---
bad!(
    no_agents,
    edit("agents = [\"robot\", \"human\"]\nres", "agents = []\nres"),
    Some("4:10"),
    "at least one agent is required"
);
bad!(
    more_than_8_agents,
    edit(
        "agents = [\"robot\", \"human\"]\nres",
        "agents = [\"robot\", \"human\", \"a\", \"b\", \"c\", \"d\", \"e\", \"f\", \"g\"]\nres"
    ),
    Some("4:10"),
    "9 agents declared, at most 8 are allowed"
);
bad!(
    duplicate_agent,
    edit(
        "agents = [\"robot\", \"human\"]\nres",
        "agents = [\"robot\", \"robot\"]\nres"
    ),
    Some("4:20"),
    "duplicate agent \"robot\""
);
bad!(
    empty_agent_name,
    edit(
        "agents = [\"robot\", \"human\"]\nres",
        "agents = [\"robot\", \"\"]\nres"
    ),
    Some("4:20"),
    "agent name is empty"
);
bad!(
    duplicate_resource,
    edit("[\"area\", \"storage\"]", "[\"area\", \"area\"]"),
    Some("5:22"),
    "duplicate resource \"area\""
);

// --- task ids, agents, after, cycles, blocks ---
bad!(
    duplicate_task_id,
    edit("id = \"t02\"", "id = \"t01\""),
    Some("29:6"),
    "duplicate task id \"t01\""
);
bad!(
    bad_task_id_chars,
    edit("id = \"t03\"", "id = \"t 3\""),
    Some("38:6"),
    "task id \"t 3\" is not valid"
);
bad!(
    undeclared_agent_in_task,
    edit("agents = [\"robot\"]\nafter", "agents = [\"robto\"]\nafter"),
    Some("39:11"),
    "task \"t03\": agent \"robto\" is not declared in agents"
);
bad!(
    empty_task_agents,
    edit("agents = [\"human\"]", "agents = []"),
    Some("30:10"),
    "task \"t02\": agents is empty"
);
bad!(
    duplicate_task_agent,
    edit("agents = [\"human\"]", "agents = [\"human\", \"human\"]"),
    Some("30:20"),
    "agent \"human\" is listed twice"
);
bad!(
    unknown_after,
    edit("after = [\"t02\"]", "after = [\"t99\"]"),
    Some("40:10"),
    "task \"t03\": after names unknown task \"t99\""
);
bad!(
    self_after,
    edit("after = [\"t02\"]", "after = [\"t03\"]"),
    Some("40:10"),
    "task \"t03\": after names the task itself"
);
bad!(
    duplicate_after,
    edit("after = [\"t01\"]", "after = [\"t01\", \"t01\"]"),
    Some("31:17"),
    "after names \"t01\" twice"
);
bad!(
    cycle_of_two,
    edit("block = \"b00\"", "block = \"b00\"\nafter = [\"t02\"]"),
    Some("14:10"),
    "dependency cycle: t01 -> t02 -> t01"
);
bad!(
    cycle_of_three,
    edit("block = \"b00\"", "block = \"b00\"\nafter = [\"t03\"]"),
    Some("14:10"),
    "dependency cycle: t01 -> t03 -> t02 -> t01"
);
bad!(
    unknown_block,
    edit("block = \"b00\"", "block = \"b01\""),
    Some("13:9"),
    "task \"t01\": block \"b01\" is not declared"
);

// --- resources ---
bad!(
    undeclared_resource_in_task,
    edit("[\"storage\"] }", "[\"storag\"] }"),
    Some("14:30"),
    "task \"t01\": resource \"storag\" is not declared"
);
bad!(
    undeclared_resource_in_defaults,
    edit("[\"area\"] }", "[\"aera\"] }"),
    Some("8:28"),
    "[defaults]: resource \"aera\" is not declared"
);
bad!(
    repeated_resource_in_phase,
    edit("[\"storage\"] }", "[\"storage\", \"storage\"] }"),
    Some("14:41"),
    "preparation lists resource \"storage\" twice"
);

// --- reject ---
bad!(
    reject_above_1,
    edit("human = 0.25", "human = 1.5"),
    Some("15:20"),
    "task \"t01\": reject probability for \"human\" 1.5 is out of range [0, 1]"
);
bad!(
    reject_negative,
    edit("human = 0.25", "human = -0.1"),
    Some("15:20"),
    "reject probability for \"human\" -0.1 is out of range [0, 1]"
);
bad!(
    reject_nan,
    edit("human = 0.25", "human = nan"),
    Some("15:20"),
    "\"human\" NaN is out of range [0, 1]"
);
bad!(
    reject_undeclared_agent,
    edit("human = 0.25", "humna = 0.25"),
    Some("15:12"),
    "reject names agent \"humna\", which is not declared"
);
bad!(
    reject_for_non_allowed_agent,
    edit(
        "after = [\"t02\"]\n",
        "after = [\"t02\"]\nreject = { human = 0.5 }\n"
    ),
    Some("41:12"),
    "task \"t03\": reject names agent \"human\", which is not one of the task's agents"
);

// --- durations ---
bad!(
    missing_duration_table,
    edit(
        "agents = [\"robot\"]\nafter",
        "agents = [\"robot\", \"human\"]\nafter"
    ),
    Some("39:20"),
    "task \"t03\": agent \"human\" has no duration table"
);
bad!(
    duration_for_non_allowed_agent,
    edit(
        "agents = [\"robot\", \"human\"]\nblock",
        "agents = [\"robot\"]\nblock"
    ),
    Some("23:16"),
    "task \"t01\": duration names agent \"human\", which is not one of the task's agents"
);
bad!(
    missing_phase,
    edit(
        "completion = 1\n\n[[task]]\nid = \"t03\"",
        "\n[[task]]\nid = \"t03\""
    ),
    Some("32:16"),
    "task \"t02\": agent \"human\" has no completion duration"
);
bad!(
    negative_duration,
    edit("preparation = 5.0", "preparation = -5.0"),
    Some("24:15"),
    "task \"t01\": agent \"human\" preparation: duration -5 is out of range [0, 86400] s"
);
bad!(
    nan_duration,
    edit("execution = 4.0", "execution = nan"),
    Some("25:13"),
    "execution: duration NaN is out of range [0, 86400] s"
);
bad!(
    inf_duration,
    edit(
        "completion = 2.0\n[task.duration.human]",
        "completion = inf\n[task.duration.human]"
    ),
    Some("22:14"),
    "completion: duration inf is out of range [0, 86400] s"
);
bad!(
    inf_mean,
    edit("{ mean = 9.0,", "{ mean = inf,"),
    Some("20:12"),
    "execution mode 2: mean inf is out of range [0, 86400] s"
);
bad!(
    negative_mean,
    edit("{ mean = 3.0,", "{ mean = -3.0,"),
    Some("19:12"),
    "mode 1: mean -3 is out of range [0, 86400] s"
);
bad!(
    negative_std,
    edit("std = 0.6", "std = -0.6"),
    Some("19:23"),
    "mode 1: std -0.6 is out of range [0, 86400] s"
);
bad!(
    zero_weight,
    edit("weight = 0.2", "weight = 0"),
    Some("20:37"),
    "mode 2: weight 0 is out of range (0, 1]"
);
bad!(
    weights_not_summing_to_1,
    edit("weight = 0.2", "weight = 0.1"),
    Some("18:13"),
    "task \"t01\": agent \"robot\" execution: mode weights sum to 0.9, they must sum to 1 (±1e-6)"
);
bad!(
    empty_mode_list,
    edit(
        "execution = 2\ncompletion = 1\n\n[[task]]\nid = \"t03\"",
        "execution = []\ncompletion = 1\n\n[[task]]\nid = \"t03\""
    ),
    Some("34:13"),
    "the mode list is empty"
);

// --- blocks ---
bad!(
    bad_block_shape,
    edit("\"brick\"", "\"sphere\""),
    Some("48:9"),
    "block \"b00\": shape \"sphere\" is not one of brick, cube, cylinder"
);
bad!(
    bad_color,
    edit("\"#d62728\"", "\"d62728\""),
    Some("50:9"),
    "color \"d62728\" is not of the form #rrggbb"
);
bad!(
    bad_color_digit,
    edit("\"#d62728\"", "\"#d6272g\""),
    Some("50:9"),
    "is not of the form #rrggbb"
);
bad!(
    zero_size,
    edit("[0.064, 0.032, 0.019]", "[0.064, 0, 0.019]"),
    Some("49:16"),
    "block \"b00\": size y 0 is out of range [0.001, 1] m"
);
bad!(
    short_size,
    edit("[0.064, 0.032, 0.019]", "[0.064, 0.032]"),
    Some("49:8"),
    "size must have 3 numbers (x, y, z), found 2"
);
bad!(
    short_start,
    edit("[0.45, -0.30, 0.0, 0.0]", "[0.45, -0.30, 0.0]"),
    Some("51:9"),
    "start must have 4 numbers"
);
bad!(
    inf_goal,
    edit("[0.50, 0.00, 0.0, 1.5708]", "[0.50, 0.00, inf, 1.5708]"),
    Some("52:21"),
    "block \"b00\": goal z inf is out of range [-5, 5] m"
);
bad!(
    bad_block_id,
    edit("id = \"b00\"", "id = \"b.0\""),
    Some("47:6"),
    "block id \"b.0\" is not valid"
);
bad!(
    duplicate_block_id,
    format!(
        "{GOOD}\n[[block]]\nid = \"b00\"\nshape = \"cube\"\nsize = [1, 1, 1]\ncolor = \"#000000\"\nstart = [0, 0, 0, 0]\ngoal = [0, 0, 0, 0]\n"
    ),
    Some("55:6"),
    "duplicate block id \"b00\""
);
bad!(
    missing_agents,
    edit("agents = [\"robot\", \"human\"]\nres", "res"),
    None,
    "missing key \"agents\""
);

// --- ranges (crates/core/src/limits.rs; docs/task-file.md, "Ranges") ---
bad!(
    duration_above_a_day,
    edit("preparation = 5.0", "preparation = 86400.001"),
    Some("24:15"),
    "task \"t01\": agent \"human\" preparation: duration 86400.001 is out of range [0, 86400] s"
);
bad!(
    mean_of_1e13_seconds,
    edit("{ mean = 9.0,", "{ mean = 1e13,"),
    Some("20:12"),
    "execution mode 2: mean 1e13 is out of range [0, 86400] s"
);
bad!(
    std_above_a_day,
    edit("std = 0.6", "std = 1e9"),
    Some("19:23"),
    "mode 1: std 1e9 is out of range [0, 86400] s"
);
bad!(
    weight_above_1,
    edit("weight = 0.2", "weight = 1.5"),
    Some("20:37"),
    "mode 2: weight 1.5 is out of range (0, 1]"
);
bad!(
    block_larger_than_a_metre,
    edit("[0.064, 0.032, 0.019]", "[0.064, 0.032, 2]"),
    Some("49:23"),
    "block \"b00\": size z 2 is out of range [0.001, 1] m"
);
bad!(
    block_start_off_the_table,
    edit("[0.45, -0.30, 0.0, 0.0]", "[6.0, -0.30, 0.0, 0.0]"),
    Some("51:10"),
    "block \"b00\": start x 6 is out of range [-5, 5] m"
);
bad!(
    yaw_beyond_a_turn,
    edit("1.5708]", "7.0]"),
    Some("52:26"),
    "block \"b00\": goal yaw 7 is out of range [-6.283185307179586, 6.283185307179586] rad"
);

/// GOOD with `n` resources declared.
fn with_resources(n: usize) -> String {
    let names: Vec<String> = std::iter::once("\"area\"".to_string())
        .chain(std::iter::once("\"storage\"".to_string()))
        .chain((2..n).map(|k| format!("\"r{k}\"")))
        .collect();
    edit(
        "resources = [\"area\", \"storage\"]",
        &format!("resources = [{}]", names.join(", ")),
    )
}

#[test]
fn at_most_64_resources() {
    let path = write_case("resources-64", &with_resources(64));
    let out = check(&path);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    expect_error(
        "resources-65",
        &with_resources(65),
        Some("5:13"),
        "resources 65 is out of range [0, 64]",
    );
}

#[test]
fn at_most_1000_tasks() {
    let task = |k: usize| {
        format!(
            "[[task]]\nid = \"x{k}\"\nagents = [\"robot\"]\n[task.duration.robot]\n\
             preparation = 1\nexecution = 1\ncompletion = 1\n"
        )
    };
    let head = "version = 1\nname = \"many\"\nagents = [\"robot\"]\n";
    let file = |n: usize| format!("{head}{}", (0..n).map(task).collect::<String>());
    let path = write_case("tasks-1000", &file(1000));
    let out = check(&path);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The 1001st table is blamed: line 4 + 1000 tables of 7 lines.
    expect_error(
        "tasks-1001",
        &file(1001),
        Some("7004:1"),
        "[[task]] tables 1001 is out of range [0, 1000]",
    );
}

#[test]
fn the_edges_of_every_range_load() {
    let text = edit("preparation = 5.0", "preparation = 86400")
        .replace("{ mean = 9.0, std = 5.4,", "{ mean = 86400, std = 86400,")
        .replace("human = 0.25", "human = 1")
        .replace("[0.064, 0.032, 0.019]", "[1, 0.001, 1]")
        .replace("[0.45, -0.30, 0.0, 0.0]", "[5, -5, 5, -6.283185307179586]")
        .replace(
            "[0.50, 0.00, 0.0, 1.5708]",
            "[-5, 5, -5, 6.283185307179586]",
        );
    let path = write_case("edges", &text);
    let out = check(&path);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
