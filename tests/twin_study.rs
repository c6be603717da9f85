//! The physics study (`tandem study --twin`) and what the twin measures for it: fluency, the
//! robot's time evading, stopped and slowed, walk-ins, and a recorded worker who leaves.

use std::path::{Path, PathBuf};
use std::process::Command;

use tandem::human::recorded::RecordedSource;
use tandem::human::{HandSource, HandState, TrackingConfig};
use tandem::twin::{Human, TwinConfig, run_episode};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn the_twin_study_writes_a_row_per_seed_with_every_column_and_a_summary() {
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("twin-study");
    let _ = std::fs::remove_dir_all(&out);
    let run = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .current_dir(root())
        .args([
            "study",
            "--twin",
            "tasks/wall.toml",
            "--seeds",
            "2",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("tandem runs");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let table = String::from_utf8_lossy(&run.stdout);
    assert!(table.contains("| makespan_s | 2 |"), "{table}");
    let csv = std::fs::read_to_string(out.join("episodes.csv")).expect("episodes.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    for column in [
        "seed",
        "reaches_per_minute",
        "makespan_s",
        "planned_makespan_s",
        "robot_evading_s",
        "robot_stopped_s",
        "robot_slowed_s",
        "robot_idle_s",
        "human_idle_s",
        "concurrent_s",
        "functional_delay_s",
        "min_separation_m",
        "tasks_done",
        "tasks_total",
        "max_brick_error_m",
        "faults",
    ] {
        assert!(header.contains(&column), "no column {column} in {header:?}");
    }
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2);
    let col = |name: &str| header.iter().position(|h| *h == name).expect("a column");
    for (seed, row) in rows.iter().enumerate() {
        assert_eq!(row[col("seed")], seed.to_string());
        // Seed S's worker reaches into the shared storage 2 (S mod 5) times a minute.
        assert_eq!(row[col("reaches_per_minute")], (2 * seed).to_string());
        assert_eq!(row[col("tasks_done")], "9");
        assert_eq!(row[col("faults")], "0");
        let makespan: f64 = row[col("makespan_s")].parse().expect("a makespan");
        let idle: f64 = row[col("robot_idle_s")].parse().expect("robot idle");
        let concurrent: f64 = row[col("concurrent_s")].parse().expect("concurrency");
        assert!(idle >= 0.0 && idle < makespan, "idle {idle} of {makespan}");
        assert!(
            concurrent > 0.0 && concurrent < makespan,
            "concurrent {concurrent}"
        );
    }
    let summary = std::fs::read_to_string(out.join("summary.csv")).expect("summary.csv");
    assert!(summary.starts_with("column,n,min,p10,p50,p90,max,mean"));
    assert!(summary.lines().any(|l| l.starts_with("makespan_s,2,")));
}

#[test]
fn a_study_with_no_seeds_is_refused_with_its_range() {
    let run = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .current_dir(root())
        .args(["study", "--twin", "--seeds", "0", "--quiet"])
        .output()
        .expect("tandem runs");
    assert_eq!(run.status.code(), Some(2));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains("--seeds 0") && err.contains("[1, 100000]"),
        "{err}"
    );
}

fn recording() -> RecordedSource {
    let config = TrackingConfig::load(&root().join("assets/cell.toml")).expect("the cell");
    RecordedSource::load(
        &root().join("assets/recordings/worker-wall-seed0.csv"),
        config,
    )
    .expect("the recording")
}

#[test]
fn a_recording_that_ends_means_the_worker_has_left() {
    let mut source = recording();
    assert!(matches!(source.sample(10.0), HandState::Known(_)));
    // Long after the last pose: gone, not unknown (an unknown hand stops the robot).
    assert_eq!(source.sample(10_000.0), HandState::Gone);
}

#[test]
#[ignore = "a 140 s robot-only wall in release (about 8 s); .ci/run runs it"]
fn the_robot_only_wall_with_the_recorded_worker_finishes_after_the_worker_leaves() {
    let set = tandem::task::load(&root().join("tasks/wall-robot.toml")).expect("the wall");
    let mut hand = recording();
    let config = TwinConfig {
        max_time: 300.0,
        ..TwinConfig::default()
    };
    let r = run_episode(&set, &config, Human::Hand(&mut hand as &mut dyn HandSource))
        .expect("the episode runs");
    assert_eq!(r.tasks_done, 9, "{:?}", r.stopped);
    assert!(!r.timed_out);
    let left = r.worker_left_at.expect("the worker left");
    assert!(left > 70.0 && left < 90.0, "left at {left}");
    assert!(
        r.makespan_s.expect("done") > left,
        "the robot finished after the worker left"
    );
    assert!(r.worst_goal_distance_m <= 0.005);
    let f = r.fluency.expect("fluency of a finished job");
    assert!(f.robot_idle >= 0.0 && f.robot_idle < f.makespan);
}
