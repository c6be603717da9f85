//! The rerun recording of an episode: it is a valid `.rrd` (`rerun rrd verify`), and reading
//! it back with the rerun SDK finds the cell, the schedule, the graph, the plots and the log.
//!
//! The read-back needs the `rerun` CLI and Python SDK (`pip install rerun-sdk==0.36.3
//! pyarrow`; `.ci/run` installs them and sets `TANDEM_REQUIRE_RERUN=1`). Without them the test
//! still checks what the recorder logged, and says on stderr that it skipped the read-back.

use std::path::{Path, PathBuf};
use std::process::Command;

use k::nalgebra as na;
use tandem::human::recorded::{RecordedSource, Recording};
use tandem::human::wire::TrackerSample;
use tandem::human::{HandSource, TrackingConfig};
use tandem::twin::{Human, TwinConfig, run_episode_with};
use tandem::viz::{Recorder, Sink};

/// The entities a recording must hold, by path.
const EXPECTED: &[&str] = &[
    "cell/robot/panda_link0",
    "cell/robot/panda_link4",
    "cell/robot/panda_leftfinger",
    "cell/blocks/b00",
    "cell/hand",
    "cell/table",
    "cell/zones/assembly_area",
    "cell/zones/shared_storage",
    "cell/tcp_path",
    "schedule/gantt/plan",
    "schedule/gantt/actual",
    "schedule/gantt/now",
    "schedule/graph",
    "plots/predicted_makespan_s",
    "plots/solve_ms",
    "plots/separation_m",
    "plots/joint_limit_use",
    "events",
];

/// A palm that passes the robot's side of the cell at a distance, for 30 s at 90 Hz.
fn passing_hand() -> Recording {
    let samples = (0..=30 * 90)
        .map(|i| {
            let t = i as f64 / 90.0;
            let y = -0.6 + 0.2 * (t / 5.0).sin();
            TrackerSample {
                t,
                pose: Ok(tandem::world::convert::Pose::from_parts(
                    na::Translation3::new(0.9, y, 0.3),
                    na::UnitQuaternion::identity(),
                )),
            }
        })
        .collect();
    Recording { samples }
}

fn record_one_brick(path: &Path, journal: &Path) -> (Vec<String>, f64) {
    let mut set = tandem::task::load(Path::new("tasks/wall-robot.toml")).expect("loads");
    set.tasks.retain(|t| t.id == "t00");
    let mut source = RecordedSource::new(passing_hand(), TrackingConfig::default());
    let mut recorder = Recorder::new(&Sink::File(path.to_path_buf()), "one brick").expect("opens");
    let config = TwinConfig {
        journal: Some(journal.to_path_buf()),
        ..TwinConfig::default()
    };
    let report = run_episode_with(
        &set,
        &config,
        Human::Hand(&mut source as &mut dyn HandSource),
        &mut recorder,
    )
    .expect("episode runs");
    assert_eq!(report.tasks_done, 1, "{report:#?}");
    let entities: Vec<String> = recorder.entities().map(str::to_string).collect();
    recorder.close().expect("the recording is flushed");
    (entities, report.sim_time_s)
}

fn rerun_available() -> bool {
    Command::new("rerun")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// `tandem replay JOURNAL --rrd PATH`: the replay is identical, and its recording holds the
/// schedule views. Returns the recording's entities (if the rerun CLI is there to read them).
fn replay_into_recording(journal: &Path, rrd: &Path) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("replay")
        .arg(journal)
        .arg("--rrd")
        .arg(rrd)
        .arg("--json")
        .output()
        .expect("tandem runs");
    assert!(
        out.status.success(),
        "replay failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(summary["identical"], true, "{summary}");
    assert!(summary["commands"].as_u64().unwrap_or(0) >= 1, "{summary}");
    summary
}

fn read_back(path: &Path) -> serde_json::Value {
    let read = Command::new("python3")
        .arg("tests/support/rrd_entities.py")
        .arg(path)
        .output()
        .expect("python3 runs");
    assert!(
        read.status.success(),
        "reading the recording back failed: {}",
        String::from_utf8_lossy(&read.stderr)
    );
    serde_json::from_slice(&read.stdout).expect("JSON")
}

#[test]
fn an_episode_recording_holds_the_cell_schedule_plots_and_log_and_its_journal_replays() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join("one_brick.rrd");
    let journal = dir.join("one_brick.jsonl");
    let replayed = dir.join("one_brick_replayed.rrd");
    let _ = std::fs::remove_file(&path);
    let (logged, sim_time) = record_one_brick(&path, &journal);
    replay_into_recording(&journal, &replayed);
    assert!(
        std::fs::metadata(&replayed)
            .expect("the replay's recording")
            .len()
            > 1_000
    );
    for e in EXPECTED {
        assert!(
            logged.iter().any(|l| l == e),
            "{e} was not logged: {logged:?}"
        );
    }
    let size = std::fs::metadata(&path).expect("the file exists").len();
    assert!(size > 10_000, "{size} bytes");

    let required = std::env::var("TANDEM_REQUIRE_RERUN").is_ok_and(|v| v == "1");
    if !rerun_available() {
        assert!(
            !required,
            "TANDEM_REQUIRE_RERUN=1 but the rerun CLI is not on PATH (pip install rerun-sdk==0.36.3)"
        );
        eprintln!("skipped the read-back: no `rerun` CLI (pip install rerun-sdk==0.36.3 pyarrow)");
        return;
    }
    let verify = Command::new("rerun")
        .args(["rrd", "verify"])
        .arg(&path)
        .output()
        .expect("rerun runs");
    assert!(
        verify.status.success(),
        "rerun rrd verify failed: {}{}",
        String::from_utf8_lossy(&verify.stdout),
        String::from_utf8_lossy(&verify.stderr)
    );
    let found = read_back(&path);
    let entities = found["entities"].as_object().expect("an entity map");
    for e in EXPECTED {
        let entry = entities
            .get(*e)
            .unwrap_or_else(|| panic!("{e} is not in the recording: {:?}", entities.keys()));
        assert!(entry["rows"].as_u64().unwrap_or(0) > 0, "{e}: {entry}");
    }
    // Poses move on both timelines; the robot's link geometry is there once, statically.
    let link = &entities["cell/robot/panda_link4"];
    let timelines: Vec<&str> = link["timelines"]
        .as_array()
        .expect("timelines")
        .iter()
        .filter_map(|t| t.as_str())
        .collect();
    assert!(
        timelines.contains(&"sim_time") && timelines.contains(&"step"),
        "{link}"
    );
    assert!(
        entities
            .iter()
            .any(|(k, v)| k.starts_with("cell/robot/panda_link4/shape") && v["static"] == true),
        "no static shape under panda_link4"
    );
    // Thinned to about 30 Hz: far fewer pose rows than 1 kHz steps.
    let rows = link["rows"].as_u64().unwrap_or(0) as f64;
    let frames = sim_time * tandem::viz::FRAME_RATE;
    assert!(
        rows >= 0.9 * frames && rows <= 1.1 * frames + 2.0,
        "{rows} pose rows for {sim_time} s"
    );
    // The replay's recording: the schedule views, no cell.
    let found = read_back(&replayed);
    let entities = found["entities"].as_object().expect("an entity map");
    for e in [
        "schedule/gantt/plan",
        "schedule/gantt/actual",
        "schedule/gantt/now",
        "schedule/graph",
        "events",
    ] {
        assert!(
            entities
                .get(e)
                .is_some_and(|v| v["rows"].as_u64().unwrap_or(0) > 0),
            "{e} is not in the replay's recording: {:?}",
            entities.keys()
        );
    }
    assert!(!entities.contains_key("cell/robot/panda_link4"));
}
