//! Paired runs against the CoBOS authors' code: their instances, their realised durations and
//! answers, their planners' duration sample (tests/data/cobos, written by
//! scripts/import-cobos.py; the README there names the commit of their code). Tandem's DA and
//! MD must give their final makespans exactly, episode by episode.

use std::path::{Path, PathBuf};
use std::process::Command;

use tandem::sim::{self, Response, Scenario, Seeds, WorldConfig, methods};
use tandem::task::{self, TaskSet};

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/cobos")
}

/// One row of authors.csv.
struct Row {
    case: u32,
    dist: u64,
    schedule: u64,
    sim: u64,
    det_job: bool,
    method: String,
    makespan: f64,
}

fn authors() -> Vec<Row> {
    let text = std::fs::read_to_string(data().join("authors.csv")).expect("authors.csv");
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some(
            "case,dist_seed,schedule_seed,sim_seed,det_job,method,final_makespan,initial_makespan,not_optimal"
        )
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            Row {
                case: f[0].parse().unwrap(),
                dist: f[1].parse().unwrap(),
                schedule: f[2].parse().unwrap(),
                sim: f[3].parse().unwrap(),
                det_job: f[4] == "true",
                method: f[5].to_string(),
                makespan: f[6].parse().unwrap(),
            }
        })
        .collect()
}

fn instance(row: &Row) -> (TaskSet, PathBuf) {
    let set = task::load(&data().join(format!("case{}-d{}.toml", row.case, row.dist))).unwrap();
    let truth = data().join(format!(
        "case{}-d{}-sim{}-sched{}.json",
        row.case, row.dist, row.sim, row.schedule
    ));
    (set, truth)
}

fn run(set: &TaskSet, truth: &Path, method: &str, det_job: bool) -> f64 {
    let text = std::fs::read_to_string(truth).unwrap();
    let truth = sim::truth::parse(&text, &truth.display().to_string(), set).unwrap();
    let scenario = Scenario::with_truth(
        set,
        0,
        Seeds::paper(0, 0, 0),
        det_job,
        Response::Paper,
        &truth,
    );
    let world = WorldConfig {
        priority: methods::human_first(set),
        ..WorldConfig::default()
    };
    let policy = methods::build(method, &scenario, methods::Budget::default()).unwrap();
    sim::run(&scenario, policy, &world).unwrap().makespan
}

#[test]
fn da_and_md_give_the_authors_makespans_exactly() {
    let rows: Vec<Row> = authors()
        .into_iter()
        .filter(|r| r.method == "md" || r.method == "da")
        .collect();
    // Every case, two truths each, both det_job values, both methods.
    assert_eq!(rows.len(), 8 * 2 * 2 * 2);
    let mut differ = Vec::new();
    for row in &rows {
        let (set, truth) = instance(row);
        let ours = run(&set, &truth, &row.method, row.det_job);
        if ours != row.makespan {
            differ.push(format!(
                "case {} d{} sim {} sched {} det_job {} {}: ours {ours}, theirs {}",
                row.case, row.dist, row.sim, row.schedule, row.det_job, row.method, row.makespan
            ));
        }
    }
    assert!(differ.is_empty(), "{}", differ.join("\n"));
}

#[test]
fn the_planner_sample_of_a_truth_file_is_what_md_ranks_by() {
    // The same world with the planner's sample dropped: MD ranks by a sample drawn with the
    // schedule seed instead, and some episode must then end differently from the authors'.
    let rows: Vec<Row> = authors().into_iter().filter(|r| r.method == "md").collect();
    let mut changed = 0;
    for row in &rows {
        let (set, truth) = instance(row);
        let text = std::fs::read_to_string(&truth).unwrap();
        let mut t = sim::truth::parse(&text, "t", &set).unwrap();
        assert!(t.planner.is_some());
        t.planner = None;
        let scenario = Scenario::with_truth(
            &set,
            0,
            Seeds::paper(0, 0, 0),
            row.det_job,
            Response::Paper,
            &t,
        );
        let world = WorldConfig {
            priority: methods::human_first(&set),
            ..WorldConfig::default()
        };
        let policy = methods::build("md", &scenario, methods::Budget::default()).unwrap();
        if sim::run(&scenario, policy, &world).unwrap().makespan != row.makespan {
            changed += 1;
        }
    }
    assert!(changed > 0);
}

fn tandem(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

#[test]
fn simulate_truth_prints_the_authors_makespan() {
    let row = authors()
        .into_iter()
        .find(|r| r.method == "da" && r.case == 5 && !r.det_job)
        .unwrap();
    let (_, truth) = instance(&row);
    let file = data().join(format!("case{}-d{}.toml", row.case, row.dist));
    let out = tandem(&[
        "simulate",
        file.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
        "--method",
        "da",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["makespan"].as_f64(), Some(row.makespan));
}

/// A truth file for tasks/case4.toml with `edit` applied, and what `tandem simulate` says.
fn bad_truth(edit: impl FnOnce(&mut serde_json::Value)) -> (i32, String) {
    let set = task::load(Path::new("tasks/case4.toml")).unwrap();
    let mut tasks = serde_json::Map::new();
    for t in &set.tasks {
        let mut e = serde_json::Map::new();
        for o in &t.options {
            e.insert(set.agents[o.agent].clone(), serde_json::json!([3, 4, 2]));
        }
        e.insert("human_rejects".into(), serde_json::json!(false));
        tasks.insert(t.id.clone(), e.into());
    }
    let mut v = serde_json::json!({"version": 1, "tasks": tasks, "comment": "ignored"});
    edit(&mut v);
    let dir = std::env::temp_dir().join(format!("tandem-paired-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("t{}.json", rand_name(&v)));
    std::fs::write(&path, serde_json::to_string(&v).unwrap()).unwrap();
    let out = tandem(&[
        "simulate",
        "tasks/case4.toml",
        "--truth",
        path.to_str().unwrap(),
        "--method",
        "md",
        "--json",
    ]);
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn rand_name(v: &serde_json::Value) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    v.to_string().hash(&mut h);
    h.finish()
}

#[test]
fn a_good_truth_file_runs_and_unknown_keys_are_ignored() {
    let (code, err) = bad_truth(|v| {
        v["tasks"]["t00"]["note"] = serde_json::json!("free text");
        v["planner"] = serde_json::json!({"tasks": v["tasks"].clone(), "extra": 1});
    });
    assert_eq!(code, 0, "{err}");
}

#[test]
fn bad_truth_files_name_the_field_and_exit_2() {
    type Edit = Box<dyn FnOnce(&mut serde_json::Value)>;
    let cases: Vec<(Edit, &str)> = vec![
        (
            Box::new(|v| v["version"] = 2.into()),
            "version: is 2, must be 1",
        ),
        (
            Box::new(|v| v["tasks"]["t00"]["robot"] = serde_json::json!([3, -1, 2])),
            "tasks.t00.robot[1]: is -1, allowed: a finite number of seconds in [0, 86400]",
        ),
        (
            Box::new(|v| v["tasks"]["t00"]["robot"] = serde_json::json!([3, 90000, 2])),
            "tasks.t00.robot[1]: is 90000, allowed",
        ),
        (
            Box::new(|v| v["tasks"]["t00"]["robot"] = serde_json::json!([3, 4])),
            "tasks.t00.robot: has 2 values, expected 3",
        ),
        (
            Box::new(|v| v["tasks"]["t00"]["robot"] = serde_json::json!([3, "4", 2])),
            "tasks.t00.robot[1]: is \"4\", expected a number of seconds",
        ),
        (
            Box::new(|v| {
                v["tasks"].as_object_mut().unwrap().remove("t03");
            }),
            "tasks.t03: missing",
        ),
        (
            Box::new(|v| v["tasks"]["t99"] = serde_json::json!({})),
            "tasks.t99: no task \"t99\" in the task file",
        ),
        (
            // t01 is robot-only in case 4.
            Box::new(|v| v["tasks"]["t01"]["human"] = serde_json::json!([1, 1, 1])),
            "tasks.t01.human: the task does not allow this agent",
        ),
        (
            Box::new(|v| {
                v["tasks"]["t00"].as_object_mut().unwrap().remove("human");
            }),
            "tasks.t00.human: missing: the task allows this agent",
        ),
        (
            Box::new(|v| v["tasks"]["t01"]["human_rejects"] = true.into()),
            "tasks.t01.human_rejects: is true, but the task does not allow an agent named human",
        ),
        (
            Box::new(|v| v["tasks"]["t00"]["human_rejects"] = 1.into()),
            "tasks.t00.human_rejects: is 1, expected true or false",
        ),
        (
            Box::new(|v| v["planner"] = serde_json::json!({"tasks": {}})),
            "planner.tasks.t00: missing",
        ),
    ];
    for (edit, want) in cases {
        let (code, err) = bad_truth(edit);
        assert_eq!(code, 2, "{want}: {err}");
        assert!(err.contains(want), "want {want:?} in {err:?}");
    }
}

#[test]
fn a_truth_file_that_is_not_json_gives_its_line() {
    let dir = std::env::temp_dir().join(format!("tandem-paired-syntax-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("broken.json");
    std::fs::write(&path, "{\"version\": 1,\n \"tasks\": {,}\n}").unwrap();
    let out = tandem(&[
        "simulate",
        "tasks/case4.toml",
        "--truth",
        path.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("broken.json:2:"), "{err}");
}

/// R (robot, 6 + 1 + 1) first, then A (robot, 5 + 1 + 1) after R, then B (human, a long
/// 10 s preparation) after A.
const RULE_CASE: &str = r#"
version = 1
name = "rule"
agents = ["robot", "human"]
resources = ["assembly_area"]
[defaults]
resources = { execution = ["assembly_area"] }
[[task]]
id = "R"
agents = ["robot"]
[task.duration.robot]
preparation = 6
execution = 1
completion = 1
[[task]]
id = "A"
agents = ["robot"]
after = ["R"]
[task.duration.robot]
preparation = 5
execution = 1
completion = 1
[[task]]
id = "B"
agents = ["human"]
after = ["A"]
[task.duration.human]
preparation = 10
execution = 1
completion = 1
"#;

#[test]
fn the_authors_rule_starts_a_dependent_no_earlier_than_its_predecessor() {
    use tandem::scheduler::{self, PlanParams, Problem, SolveSettings, Solver, exact, repair};
    let set = task::parse(RULE_CASE, "rule.toml").unwrap();
    let params = PlanParams {
        lambda: 0.0,
        ..PlanParams::default()
    };
    let spec = Problem::new(&set, &params).unwrap();
    let mut authors = spec.clone();
    authors.start_after_predecessors = true;
    let solve = |p: &Problem| {
        exact::ExactSearch::default()
            .solve(p, &SolveSettings::default())
            .schedule
            .unwrap()
    };
    // The spec lets B prepare from 4 while A is still waiting for the robot: A executes in
    // [13, 14), B in [14, 15); the job ends at 16.
    let free = solve(&spec);
    assert_eq!(free.makespan(), 16);
    assert_eq!(free.tasks[2].start, 4);
    // The authors' rule holds B back until A starts at 8, so B executes at 18 and ends at 20.
    let held = solve(&authors);
    assert_eq!(held.makespan(), 20);
    assert_eq!(held.tasks[2].start, 8);
    // The validator knows the rule, and the warm start's greedy repair keeps it.
    let broken = scheduler::validate(&authors, &free).unwrap_err();
    assert!(
        broken[0]
            .0
            .contains("B starts at 4 before its predecessor A starts at 8")
    );
    assert!(scheduler::validate(&spec, &free).is_ok());
    let greedy = repair::serial(&authors, None).unwrap();
    assert!(scheduler::validate(&authors, &greedy).is_ok());
    assert_eq!(greedy.tasks[2].start, 8);
}

#[test]
fn cobos_paper_stays_within_3_percent_of_the_authors_cobos() {
    // The authors' CoBOS against ours on the same 32 episodes. Their solver picks among equal
    // plans in its own way, so single episodes differ; the total must not drift.
    let rows: Vec<Row> = authors()
        .into_iter()
        .filter(|r| r.method == "cobos")
        .collect();
    assert_eq!(rows.len(), 32);
    let (mut ours, mut theirs) = (0.0, 0.0);
    for row in &rows {
        let (set, truth) = instance(row);
        ours += run(&set, &truth, "cobos-paper", row.det_job);
        theirs += row.makespan;
    }
    let ratio = ours / theirs;
    assert!(
        (0.97..=1.03).contains(&ratio),
        "cobos-paper / their CoBOS = {ratio}"
    );
}

#[test]
fn in_the_authors_model_a_task_under_way_holds_only_its_agent() {
    use tandem::executive::cobos::{AuthorsModel, Cobos, CobosConfig};
    use tandem::executive::{Command, Event, JobState, Timed};
    use tandem::task::Phase;
    let set = task::parse(RULE_CASE, "rule.toml").unwrap();
    let mut job = JobState::new(set);
    job.commit(&Command::Assign { task: 0, agent: 0 }).unwrap();
    let started = Event::PhaseStarted {
        task: 0,
        agent: 0,
        phase: Phase::Preparation,
    };
    job.apply(&Timed {
        time: 0.0,
        event: started,
    })
    .unwrap();
    job.advance(3.0).unwrap();
    let plan = |authors| {
        Cobos::new(CobosConfig {
            authors,
            ..CobosConfig::default()
        })
        .problem(&job)
        .unwrap()
    };
    // Ours: R is preparing; its execution is still to come and holds the area.
    let spec = plan(None);
    let r = spec.tasks[0].observed.unwrap();
    assert_eq!((r.execution_start, r.completion_start), (None, None));
    assert!(!spec.start_after_predecessors);
    // Theirs: R only keeps the robot until 0 + 8; its phases are zero-length facts at 0.
    let theirs = plan(Some(AuthorsModel::FULL));
    let r = theirs.tasks[0].observed.unwrap();
    assert_eq!((r.execution_start, r.completion_start), (Some(0), Some(0)));
    assert_eq!(theirs.tasks[0].agents[0].dur, [0, 0, 8]);
    assert!(theirs.start_after_predecessors);
}
