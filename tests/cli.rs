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
