//! The `tandem` binary: schedule output, generation and argument errors.

use std::path::Path;
use std::process::Command;

use tandem::scheduler::{PlanParams, Problem, Schedule, TaskTimes, validate};
use tandem::task;

fn tandem(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run tandem")
}

/// Reads the spec's JSON schedule back into a [`Schedule`] for the validator.
fn schedule_from_json(problem: &Problem, json: &serde_json::Value) -> Schedule {
    let tasks = json["tasks"].as_array().expect("tasks array");
    let mut times = vec![None; problem.tasks.len()];
    for t in tasks {
        let i = problem
            .tasks
            .iter()
            .position(|pt| pt.id == t["id"].as_str().expect("id"))
            .expect("known id");
        let agent = problem
            .agents
            .iter()
            .position(|a| a == t["agent"].as_str().expect("agent"))
            .expect("known agent");
        let at = |phase: &str, k: usize| t[phase][k].as_i64().expect("tick");
        assert_eq!(at("preparation", 1), at("execution", 0));
        assert_eq!(at("execution", 1), at("completion", 0));
        times[i] = Some(TaskTimes {
            agent,
            start: at("preparation", 0),
            execution_start: at("execution", 0),
            completion_start: at("completion", 0),
            end: at("completion", 1),
        });
    }
    Schedule {
        tasks: times
            .into_iter()
            .map(|t| t.expect("every task scheduled"))
            .collect(),
    }
}

#[test]
fn schedule_json_is_the_spec_output_and_valid() {
    for (file, lambda) in [
        ("tasks/case6.toml", "1"),
        ("tasks/case8.toml", "0"),
        ("tasks/wall.toml", "1"),
    ] {
        let out = tandem(&["schedule", file, "--json", "--lambda", lambda]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
        let keys: Vec<&str> = json
            .as_object()
            .expect("object")
            .keys()
            .map(|k| k.as_str())
            .collect();
        assert_eq!(
            keys,
            [
                "status",
                "objective",
                "makespan",
                "lower_bound",
                "solve_ms",
                "tick",
                "tasks"
            ]
        );
        assert_eq!(json["status"], "optimal");
        assert_eq!(json["objective"], json["lower_bound"]);
        let set = task::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).expect("loads");
        let params = PlanParams {
            lambda: lambda.parse().expect("lambda"),
            ..PlanParams::default()
        };
        let problem = Problem::new(&set, &params).expect("problem");
        let schedule = schedule_from_json(&problem, &json);
        let eval = validate(&problem, &schedule).expect("valid schedule");
        assert_eq!(Some(eval.makespan), json["makespan"].as_i64());
        let objective = json["objective"].as_f64().expect("objective");
        assert!((objective - Problem::units_to_ticks(eval.objective)).abs() < 1e-6);
    }
}

#[test]
fn schedule_prints_a_gantt_row_per_agent_and_a_summary() {
    let out = tandem(&["schedule", "tasks/case6.toml"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.lines().any(|l| l.starts_with("robot │")), "{text}");
    assert!(text.lines().any(|l| l.starts_with("human │")), "{text}");
    assert!(text.contains("status optimal"), "{text}");
    assert!(text.contains("tasks per agent: robot"), "{text}");
}

#[test]
fn generate_is_deterministic_and_matches_the_shipped_cases() {
    for case in 1..=8u8 {
        let out = tandem(&["generate", "--case", &case.to_string(), "--seed", "0"]);
        assert!(out.status.success());
        let shipped = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tasks/case{case}.toml")),
        )
        .expect("shipped case");
        assert_eq!(String::from_utf8_lossy(&out.stdout), shipped, "case {case}");
    }
    let a = tandem(&["generate", "--case", "4", "--seed", "7"]);
    let b = tandem(&["generate", "--case", "4", "--seed", "8"]);
    assert_ne!(a.stdout, b.stdout, "different seeds draw different jobs");
}

#[test]
fn generated_cases_follow_the_study() {
    for seed in 0..20 {
        for case in 1..=8u8 {
            let set = task::generate::case(case, seed).expect("case");
            let n = if case == 8 { 7 } else { 16 };
            assert_eq!(set.tasks.len(), n);
            let allocatable = set.allocatable_count();
            if case <= 3 {
                assert_eq!(allocatable, 0);
                let robot = set.tasks.iter().filter(|t| t.options[0].agent == 0).count();
                assert_eq!(robot, 8, "cases 1-3 have eight tasks per agent");
            }
            for t in &set.tasks {
                for o in &t.options {
                    for d in &o.duration {
                        let [short, long] = [d.modes[0], d.modes[1]];
                        assert!(short.mean <= long.mean && short.weight >= long.weight);
                        assert!(
                            (1.0..15.0).contains(&short.mean) && (1.0..15.0).contains(&long.mean)
                        );
                        assert_eq!(short.std, (0.2 * short.mean).round());
                        assert_eq!(long.std, (0.6 * long.mean).round());
                    }
                    assert!(o.reject == 0.0 || (t.is_allocatable() && o.agent == 1));
                }
            }
            let edges = set.edge_count();
            let expected = match case {
                1 | 4 => Some(0),
                2 | 5 => Some(12),
                3 | 6 => Some(30),
                8 => Some(5),
                _ => None,
            };
            if let Some(e) = expected {
                assert_eq!(edges, e, "case {case}");
            }
            // The file round-trips.
            assert_eq!(
                task::parse(&task::to_toml(&set), "gen").expect("parses"),
                set
            );
        }
    }
}

#[test]
fn bad_arguments_exit_2_with_a_reason() {
    for (args, phrase) in [
        (
            vec!["schedule", "tasks/case6.toml", "--lambda", "-1"],
            "--lambda",
        ),
        (
            vec!["schedule", "tasks/case6.toml", "--tick", "0"],
            "--tick",
        ),
        (
            vec!["schedule", "tasks/case6.toml", "--time-limit", "-2"],
            "--time-limit",
        ),
        (
            vec!["schedule", "tasks/case6.toml", "--solver", "magic"],
            "unknown solver",
        ),
        (
            vec!["schedule", "tasks/case6.toml", "--robustness", "0"],
            "--robustness 0",
        ),
        (
            vec!["schedule", "tasks/case6.toml", "--robustness", "5000000"],
            "--robustness",
        ),
        (vec!["schedule", "tasks/nope.toml"], "nope.toml"),
        (vec!["generate", "--case", "9"], "9"),
        (
            vec!["run", "--no-rrd", "--arm", "robotic"],
            "--arm `robotic`",
        ),
        (
            vec!["run", "--no-rrd", "--arm", "ideal:fail-at=soon"],
            "ideal:fail-at=SECONDS",
        ),
        (
            vec!["run", "--no-rrd", "--human", "console"],
            "needs --console",
        ),
        (
            vec![
                "run",
                "--no-rrd",
                "--console",
                "127.0.0.1:0",
                "--speed",
                "0",
            ],
            "--speed 0",
        ),
        (
            vec!["run", "--no-rrd", "--console", "localhost"],
            "--console localhost",
        ),
        (
            vec!["calibrate", "tasks/wall.toml", "--seeds", "0"],
            "--seeds",
        ),
        (
            vec!["calibrate", "tasks/wall.toml", "--max-time", "-1"],
            "--max-time",
        ),
        (vec!["calibrate", "tasks/nope.toml"], "nope.toml"),
    ] {
        let out = tandem(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(phrase), "{args:?}: {err}");
    }
}

#[test]
fn an_empty_job_schedules_to_nothing() {
    let dir = std::env::temp_dir().join(format!("tandem-empty-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("empty.toml");
    std::fs::write(
        &file,
        "version = 1\nname = \"empty\"\nagents = [\"robot\"]\n",
    )
    .expect("write");
    let out = tandem(&["schedule", file.to_str().expect("utf-8 path"), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(json["status"], "optimal");
    assert_eq!(json["makespan"], 0);
    assert_eq!(json["tasks"].as_array().map(Vec::len), Some(0));
}

#[test]
fn simulate_prints_the_log_and_plan_against_actual() {
    let out = tandem(&[
        "simulate",
        "tasks/case5.toml",
        "--method",
        "cobos-paper",
        "--seed",
        "2",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    for needle in [
        "-> offer",
        "<- human",
        "robot plan",
        "robot actual",
        "human actual",
        "makespan",
    ] {
        assert!(text.contains(needle), "{needle} missing in:\n{text}");
    }
    // Bit for bit reproducible, but for the measured solve time on the last line.
    let again = tandem(&[
        "simulate",
        "tasks/case5.toml",
        "--method",
        "cobos-paper",
        "--seed",
        "2",
    ]);
    let untimed = |o: &[u8]| {
        let text = String::from_utf8_lossy(o).to_string();
        text.rsplit_once("slowest solve")
            .map_or(text.clone(), |(head, _)| head.to_string())
    };
    assert_eq!(untimed(&out.stdout), untimed(&again.stdout));
}

#[test]
fn simulate_json_reproduces_a_study_episode() {
    let out = tandem(&[
        "simulate",
        "case:4",
        "--dist-seed",
        "1",
        "--seed",
        "0",
        "--schedule-seed",
        "3",
        "--method",
        "da",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(v["method"], "da");
    assert_eq!(v["seeds"]["schedule"], 3);
    let tasks = v["tasks"].as_array().expect("tasks");
    assert_eq!(tasks.len(), 16);
    let end = tasks
        .iter()
        .map(|t| t["actual"]["completion"][1].as_i64().expect("end"))
        .max()
        .expect("tasks");
    assert_eq!(v["makespan"].as_f64(), Some(end as f64));
    assert!(v["log"].as_array().expect("log").len() > 16 * 4);
    // The same episode as the study's row for it.
    let bound = tandem::study::lower_bound(4, 1, 0, &tandem::sim::WorldConfig::default())
        .expect("bound")
        .0;
    let key = tandem::study::EpisodeKey {
        case: 4,
        method: "da".into(),
        dist_seed: 1,
        schedule_seed: 3,
        sim_seed: 0,
        det_job: false,
    };
    let (row, _) = tandem::study::run_episode(
        &key,
        bound,
        &tandem::sim::WorldConfig::default(),
        tandem::sim::methods::Budget::default(),
    )
    .expect("episode");
    assert_eq!(row.final_makespan, end as f64);
}

#[test]
fn simulate_refuses_bad_arguments() {
    let out = tandem(&["simulate", "tasks/case1.toml", "--method", "best"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown method \"best\""));
    let out = tandem(&["simulate", "case:9"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown case"));
    let out = tandem(&["simulate", "no/such/file.toml"]);
    assert_eq!(out.status.code(), Some(2));
    let out = tandem(&[
        "simulate",
        "tasks/case1.toml",
        "--method",
        "cobos:lambda=-1",
    ]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn replay_names_a_broken_journal_line_and_an_empty_file() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli-replay");
    std::fs::create_dir_all(&dir).expect("dir");
    let empty = dir.join("empty.jsonl");
    std::fs::write(&empty, "").expect("writes");
    let out = tandem(&["replay", empty.to_str().expect("utf-8")]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("empty.jsonl:1") && err.contains("no header"),
        "{err}"
    );

    let broken = dir.join("broken.jsonl");
    std::fs::write(&broken, "{\"header\": 3}\n").expect("writes");
    let out = tandem(&["replay", broken.to_str().expect("utf-8")]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("broken.jsonl:1"), "{err}");

    let out = tandem(&["replay", "no/such/journal.jsonl"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such/journal.jsonl"));
}

/// Without the `franka` feature the real arm is refused with how to get it; with it, a robot
/// that is not there is an error naming the address.
#[test]
fn the_real_arm_is_named_when_it_cannot_be_had() {
    let out = tandem(&[
        "run",
        "--no-rrd",
        "--no-journal",
        "--arm",
        "franka:192.0.2.1",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    if cfg!(feature = "franka") {
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(err.contains("192.0.2.1"), "{err}");
    } else {
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains("--features franka"), "{err}");
    }
}

// ---- ranges: every number is checked where it enters (crates/core/src/limits.rs) --------

/// Runs `tandem ARGS` in `dir`; a run that has not ended after a minute is killed and fails the
/// test (the probes below used to hang). This guards against a hang; it measures nothing.
fn tandem_in(dir: &Path, args: &[&str]) -> std::process::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(args)
        .current_dir(dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run tandem");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while child.try_wait().expect("wait").is_none() {
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            panic!("tandem {args:?} did not finish");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("cli-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// Asserts exit code 2 and every phrase in standard error.
fn refused(out: &std::process::Output, phrases: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    for p in phrases {
        assert!(err.contains(p), "expected {p:?} in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// A one-task file whose execution mean is `mean` seconds.
fn one_task(mean: &str) -> String {
    format!(
        "version = 1\nname = \"one\"\nagents = [\"robot\"]\n\n[[task]]\nid = \"t\"\n\
         agents = [\"robot\"]\n[task.duration.robot]\npreparation = 1\n\
         execution = [{{ mean = {mean}, std = 0, weight = 1 }}]\ncompletion = 1\n"
    )
}

#[test]
fn a_duration_mean_of_1e13_seconds_is_refused_by_check_and_schedule() {
    let dir = scratch("mean-1e13");
    std::fs::write(dir.join("big.toml"), one_task("1e13")).expect("write");
    for command in ["check", "schedule"] {
        let out = tandem_in(&dir, &[command, "big.toml"]);
        refused(
            &out,
            &[
                "big.toml:10:",
                "task \"t\": agent \"robot\" execution mode 1: mean 1e13 is out of range [0, 86400] s",
            ],
        );
    }
}

#[test]
fn a_tick_of_1e300_is_refused() {
    let out = tandem_in(
        Path::new(ROOT),
        &["schedule", "tasks/case1.toml", "--tick", "1e-300"],
    );
    refused(&out, &["--tick 1e-300 is out of range [0.001, 60] s"]);
    let out = tandem_in(
        Path::new(ROOT),
        &["schedule", "tasks/case1.toml", "--tick", "61"],
    );
    refused(&out, &["--tick 61 is out of range [0.001, 60] s"]);
}

#[test]
fn a_lambda_of_1e15_is_refused() {
    let out = tandem_in(
        Path::new(ROOT),
        &["schedule", "tasks/case1.toml", "--lambda", "1e15"],
    );
    refused(&out, &["--lambda 1e15 is out of range [0, 1000000]"]);
}

#[test]
fn a_study_budget_of_1e300_ms_is_refused() {
    let dir = scratch("budget-1e300");
    let out = tandem_in(&dir, &["study", "--budget-ms", "1e300", "--quiet"]);
    refused(
        &out,
        &["--budget-ms 1e300 is out of range [0.1, 3600000] ms"],
    );
    let out = tandem_in(&dir, &["study", "--node-limit", "1000000000", "--quiet"]);
    refused(
        &out,
        &["--node-limit 1000000000 is out of range [0, 1e8] nodes"],
    );
    let out = tandem_in(&dir, &["study", "--dist-seeds", "0", "--quiet"]);
    refused(&out, &["--dist-seeds 0 is out of range [1, 10000] seeds"]);
    assert!(!dir.join("study").exists(), "nothing was run");
}

#[test]
fn method_settings_out_of_range_are_refused() {
    for (method, phrase) in [
        (
            "cobos:rollout=1000000000000",
            "rollout 1000000000000 is out of range [0, 4096] samples",
        ),
        (
            "cobos:margin=nan",
            "margin NaN is out of range [0, 86400] ticks",
        ),
        (
            "cobos:lambda=2e6",
            "lambda 2000000 is out of range [0, 1000000]",
        ),
        (
            "cobos:estimate=q100",
            "estimate q 100 is out of range [0.1, 99.9] %",
        ),
        ("cobos:rollout=-1", "rollout=-1 is not a whole number"),
        (
            "cobos:hold=maybe",
            "hold=maybe is not true, false, area or rollout",
        ),
    ] {
        let out = tandem_in(Path::new(ROOT), &["simulate", "case:1", "--method", method]);
        refused(&out, &[&format!("method \"{method}\""), phrase]);
    }
}

/// The header of a journal, with `policy` as its policy object.
fn journal_with_policy(policy: &str) -> String {
    let set = serde_json::to_string(&one_task("3")).expect("a JSON string");
    format!(
        "{{\"header\":{{\"format\":\"tandem-journal/1\",\"world\":\"twin\",\"seed\":0,\
         \"policy\":{policy},\"task_set\":{set}}}}}\n\
         {{\"update\":{{\"now\":0.0,\"events\":[],\"commands\":[{{\"command\":\"assign\",\
         \"task\":\"t\",\"agent\":\"robot\"}}],\"wake_at\":null}}}}\n"
    )
}

#[test]
fn a_journal_header_with_absurd_policy_numbers_is_refused_at_its_line() {
    let dir = scratch("journal-policy");
    let policy = |budget: &str, nodes: &str, samples: &str| {
        format!(
            "{{\"name\":\"cobos\",\"lambda\":1.0,\"tick\":1.0,\"budget_ms\":{budget},\
             \"node_limit\":{nodes},\"replan_on_overrun\":true,\"dispatch\":{{\"rule\":\"rollout\",\
             \"samples\":{samples},\"candidates\":6,\"margin\":1.0}},\"rollout_seed\":0}}"
        )
    };
    let good = journal_with_policy(&policy("100.0", "10000", "8"));
    std::fs::write(dir.join("good.jsonl"), &good).expect("write");
    let out = tandem_in(&dir, &["replay", "good.jsonl"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for (name, text, phrase) in [
        (
            "samples",
            policy("100.0", "10000", "1000000000000"),
            "samples 1000000000000 is out of range [0, 4096] samples",
        ),
        (
            "budget",
            policy("1e300", "10000", "8"),
            "budget_ms 1e300 is out of range [0.1, 3600000] ms",
        ),
        (
            "nodes",
            policy("100.0", "1000000000000000000", "8"),
            "node_limit 1000000000000000000 is out of range [0, 1e8] nodes",
        ),
    ] {
        let file = format!("{name}.jsonl");
        std::fs::write(dir.join(&file), journal_with_policy(&text)).expect("write");
        let out = tandem_in(&dir, &["replay", &file]);
        refused(&out, &[&format!("{file}:1: the header's policy: "), phrase]);
    }
    // An update's time is checked too.
    let late = good.replace("\"now\":0.0", "\"now\":1e300");
    std::fs::write(dir.join("late.jsonl"), late).expect("write");
    let out = tandem_in(&dir, &["replay", "late.jsonl"]);
    refused(
        &out,
        &["late.jsonl:2: now 1e300 is out of range [0, 1e7] s"],
    );
}

#[test]
fn a_cell_config_with_infinite_guard_limits_is_refused_at_its_line() {
    let dir = scratch("cell-inf");
    let cell = std::fs::read_to_string(Path::new(ROOT).join("assets/cell.toml"))
        .expect("the shipped cell config")
        .replace(
            "workspace_max = [2.5, 2.0, 2.2]",
            "workspace_max = [inf, 2.0, 2.2]",
        );
    std::fs::write(dir.join("cell.toml"), cell).expect("write");
    // A --cell given is checked even when the episode would not need it.
    let out = tandem_in(
        &dir,
        &["run", "--cell", "cell.toml", "--no-rrd", "--no-journal"],
    );
    refused(
        &out,
        &["cell.toml:20: [tracking.guard] workspace_max x inf is out of range [-100, 100] m"],
    );
}

#[test]
fn flags_of_tandem_run_out_of_range_are_refused() {
    let dir = scratch("run-flags");
    for (args, phrase) in [
        (
            vec!["--max-time", "1e9"],
            "--max-time 1e9 is out of range [0.001, 86400] s",
        ),
        (
            vec!["--reaches-per-minute", "inf"],
            "--reaches-per-minute inf is out of range [0, 60] per minute",
        ),
        (
            vec!["--arm", "ideal:fail-at=1e300"],
            "--arm ideal:fail-at 1e300 is out of range [0, 86400] s",
        ),
    ] {
        let mut all = vec!["run", "--no-rrd", "--no-journal"];
        all.extend(args);
        refused(&tandem_in(&dir, &all), &[phrase]);
    }
}

/// A brick the robot may have to lay but cannot reach is refused before any physics runs,
/// with the file's position; a brick only the human lays may lie anywhere. Calibration, where
/// the robot lays the human's bricks too, puts such a brick on its goal beforehand, and refuses
/// one that would stand on bricks not yet laid with a task after it.
#[test]
fn a_brick_out_of_the_robots_reach_is_refused_before_the_episode() {
    let dir = scratch("out-of-reach");
    let wall = std::fs::read_to_string(Path::new(ROOT).join("tasks/wall.toml")).expect("wall");
    // b00 is the robot's (t00), b02 the human's (t02); 0.95 m is past the Panda's reach.
    let robot_far = wall.replacen("start = [0.360, 0.300,", "start = [0.950, 0.300,", 1);
    let human_far = wall.replacen("start = [0.360, -0.300,", "start = [0.950, -0.300,", 1);
    assert!(
        robot_far != wall && human_far != wall,
        "the wall's storages moved"
    );
    std::fs::write(dir.join("robot-far.toml"), robot_far).expect("write");
    std::fs::write(dir.join("human-far.toml"), human_far).expect("write");
    let quiet = ["--no-rrd", "--no-journal", "--max-time", "5"];
    let mut run = vec!["run", "robot-far.toml"];
    run.extend(quiet);
    refused(
        &tandem_in(&dir, &run),
        &["block b00: its start (0.950, 0.300, 0.000) is out of the robot's reach"],
    );
    let mut run = vec!["run", "human-far.toml"];
    run.extend(quiet);
    let out = tandem_in(&dir, &run);
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("reach"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_ne!(
        out.status.code(),
        Some(2),
        "the human's brick is not the robot's business"
    );
    let out = tandem_in(&dir, &["calibrate", "human-far.toml", "--seeds", "1"]);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let row = |task: &str| {
        table
            .lines()
            .find(|l| l.starts_with(task))
            .unwrap_or_else(|| panic!("no row {task} in\n{table}"))
            .to_string()
    };
    assert!(
        row("t02").contains("out of the robot's reach: not laid"),
        "{table}"
    );
    // Every robot task is measured, the ones on b02 among them.
    for task in ["t00", "t01", "t03", "t04", "t06", "t07"] {
        assert!(row(task).trim_end().ends_with(" 1"), "{task}: {table}");
    }
    // b05 stands on b00 and b01; with t08 after it, it can be neither laid nor put in place.
    let stacked_far = wall
        .replacen("start = [0.440, -0.300,", "start = [0.950, -0.300,", 1)
        .replacen(
            "after = [\"t03\", \"t04\"]",
            "after = [\"t03\", \"t04\", \"t05\"]",
            1,
        );
    std::fs::write(dir.join("stacked-far.toml"), stacked_far).expect("write");
    refused(
        &tandem_in(&dir, &["calibrate", "stacked-far.toml", "--seeds", "1"]),
        &[
            "stacked-far.toml: block b05 of task t05 is out of the robot's reach and stands on other bricks, and task t08 comes after it",
        ],
    );
}

// ---- inside the ranges the answers are right --------------------------------------------

/// `tandem schedule FILE --json ARGS` in `dir`, which must succeed.
fn schedule_json(dir: &Path, file: &str, args: &[&str]) -> serde_json::Value {
    let mut all = vec!["schedule", file, "--json"];
    all.extend(args);
    let out = tandem_in(dir, &all);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON")
}

#[test]
fn phases_of_a_day_schedule_and_the_makespan_is_three_days() {
    let dir = scratch("a-day");
    let day = "version = 1\nname = \"days\"\nagents = [\"robot\", \"human\"]\n\
        resources = [\"area\"]\n[defaults]\nresources = { execution = [\"area\"] }\n\
        [[task]]\nid = \"a\"\nagents = [\"robot\"]\n[task.duration.robot]\n\
        preparation = 86400\nexecution = 86400\ncompletion = 86400\n\
        [[task]]\nid = \"b\"\nagents = [\"human\"]\n[task.duration.human]\n\
        preparation = [{ mean = 86400, std = 86400, weight = 1 }]\nexecution = 1\ncompletion = 1\n";
    std::fs::write(dir.join("days.toml"), day).expect("write");
    let json = schedule_json(&dir, "days.toml", &[]);
    assert_eq!(json["status"], "optimal", "{json}");
    // The human's long preparation overlaps the robot's; their executions share the area.
    assert_eq!(json["makespan"], 3 * 86_400, "{json}");
    // At the finest tick the same job is a million times more ticks, and still exact.
    let json = schedule_json(&dir, "days.toml", &["--tick", "0.001", "--lambda", "0"]);
    assert_eq!(json["status"], "optimal", "{json}");
    assert_eq!(json["makespan"], 3 * 86_400_000_i64, "{json}");
}

#[test]
fn a_lambda_of_1e6_gives_the_exact_objective() {
    let dir = scratch("lambda-1e6");
    // One human task, rejected half the time, of 1 + 2 + 3 s: the objective is the makespan
    // (6) plus 1e6 * 0.5 * 6 = 3e6, in integers and not wrapped.
    let text = "version = 1\nname = \"l\"\nagents = [\"human\"]\n[[task]]\nid = \"h\"\n\
        agents = [\"human\"]\nreject = { human = 0.5 }\n[task.duration.human]\n\
        preparation = 1\nexecution = 2\ncompletion = 3\n";
    std::fs::write(dir.join("l.toml"), text).expect("write");
    let json = schedule_json(&dir, "l.toml", &["--lambda", "1000000"]);
    assert_eq!(json["status"], "optimal", "{json}");
    assert_eq!(json["objective"], 3_000_006.0, "{json}");
    // On the paper's case 6 (allocatable tasks) the largest lambda keeps every allocatable
    // task with the robot where the worker would reject it, and the objective is the
    // validator's.
    let json = schedule_json(
        Path::new(ROOT),
        "tasks/case6.toml",
        &["--lambda", "1000000"],
    );
    let set = task::load(&Path::new(ROOT).join("tasks/case6.toml")).expect("case 6");
    let params = PlanParams {
        lambda: 1e6,
        ..PlanParams::default()
    };
    let problem = Problem::new(&set, &params).expect("problem");
    let schedule = schedule_from_json(&problem, &json);
    let eval = validate(&problem, &schedule).expect("valid");
    let objective = json["objective"].as_f64().expect("objective");
    assert_eq!(objective, Problem::units_to_ticks(eval.objective), "{json}");
    assert!(objective >= eval.makespan as f64, "{json}");
}

#[test]
fn in_range_numbers_whose_objective_would_overflow_are_refused_not_wrapped() {
    let dir = scratch("too-large");
    // Phases of a day at a millisecond tick, rejected every time, at the largest lambda:
    // 1e6 * 1e6 units per tick over 2.6e8 ticks cannot be counted in 64 bits.
    let text = "version = 1\nname = \"big\"\nagents = [\"human\"]\n[[task]]\nid = \"h\"\n\
        agents = [\"human\"]\nreject = { human = 1 }\n[task.duration.human]\n\
        preparation = 86400\nexecution = 86400\ncompletion = 86400\n";
    std::fs::write(dir.join("big.toml"), text).expect("write");
    let out = tandem_in(
        &dir,
        &[
            "schedule", "big.toml", "--tick", "0.001", "--lambda", "1000000",
        ],
    );
    refused(
        &out,
        &["big.toml: the objective could reach", "use a coarser tick"],
    );
    // A coarser tick counts it exactly.
    let json = schedule_json(&dir, "big.toml", &["--tick", "1", "--lambda", "1000000"]);
    assert_eq!(json["objective"], 259_200.0 + 1e6 * 259_200.0, "{json}");
}

#[test]
fn the_edges_of_the_flag_ranges_are_accepted() {
    let root = Path::new(ROOT);
    for tick in ["0.001", "60"] {
        let json = schedule_json(root, "tasks/case1.toml", &["--tick", tick]);
        assert!(
            ["optimal", "feasible"].contains(&json["status"].as_str().expect("status")),
            "{json}"
        );
    }
    let dir = scratch("edges");
    let out = tandem_in(
        &dir,
        &[
            "study",
            "--cases",
            "1",
            "--methods",
            "cobos",
            "--dist-seeds",
            "1",
            "--schedule-seeds",
            "1",
            "--budget-ms",
            "3600000",
            "--node-limit",
            "100000000",
            "--quiet",
            "--out",
            "s",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = tandem_in(
        root,
        &[
            "simulate",
            "case:1",
            "--method",
            "cobos:rollout=4096:margin=86400",
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn robustness_reports_the_plans_makespan_spread_as_json() {
    let out = tandem(&[
        "schedule",
        "tasks/case1.toml",
        "--json",
        "--robustness",
        "300",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let r = &v["robustness"];
    assert_eq!(r["episodes"], 300);
    let plan = r["plan_makespan_s"].as_f64().expect("plan");
    let ticks = v["makespan"].as_f64().expect("makespan");
    assert_eq!(plan, ticks * v["tick"].as_f64().expect("tick"));
    let [p10, p50, p90] =
        ["makespan_p10_s", "makespan_p50_s", "makespan_p90_s"].map(|k| r[k].as_f64().expect(k));
    assert!(p10 <= p50 && p50 < p90, "{r}");
    // Case 1 has long-tailed durations: the plan on their means is beaten by few executions.
    assert!(p90 > plan, "{r}");
}
