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
use tandem::viz::meshes::PandaMeshes;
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
    "cell/zones/shared_storage/label",
    "cell/robot/panda_link4/visual/panda_link4",
    "cell/robot/panda_link4/visual/panda_link4/shape0",
    "cell/tcp_path",
    "schedule/gantt/plan",
    "schedule/gantt/plan_outline",
    "schedule/gantt/plan_labels",
    "schedule/gantt/actual",
    "schedule/gantt/actual_labels",
    "schedule/gantt/now",
    "schedule/gantt/now_label",
    "schedule/gantt/lanes",
    "schedule/gantt/axis",
    "schedule/gantt/axis_labels",
    "schedule/gantt/legend",
    "schedule/graph",
    "plots/predicted_makespan_s",
    "plots/solve_ms",
    "plots/separation_m",
    "plots/clearance_m",
    "plots/joint_limit_use",
    "plots/speed_scale",
    "plots/protective_distance_m",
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
    record_one_brick_with(path, journal, None)
}

fn record_one_brick_with(
    path: &Path,
    journal: &Path,
    meshes: Option<PandaMeshes>,
) -> (Vec<String>, f64) {
    let mut set = tandem::task::load(Path::new("tasks/wall-robot.toml")).expect("loads");
    set.tasks.retain(|t| t.id == "t00");
    let mut source = RecordedSource::new(passing_hand(), TrackingConfig::default());
    let mut recorder = Recorder::new(&Sink::File(path.to_path_buf()), "one brick")
        .expect("opens")
        .with_panda_meshes(meshes);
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
    // The SDK's wall-clock timeline is off: it says when the file was written, nothing more.
    for (k, v) in entities {
        let timelines = v["timelines"].as_array().expect("timelines");
        assert!(
            !timelines.iter().any(|t| t == "log_time"),
            "{k} is on log_time: {v}"
        );
    }
    // The Panda is drawn from its link primitives, statically, not from its collision capsules.
    assert!(
        entities.iter().any(|(k, v)| {
            k.starts_with("cell/robot/panda_link4/visual/panda_link4/shape") && v["static"] == true
        }),
        "no static visual shape under panda_link4"
    );
    assert!(
        !entities
            .keys()
            .any(|k| k.starts_with("cell/robot/panda_link4/shape")),
        "collision shapes are drawn"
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

/// `$TANDEM_PANDA_MESHES` pointing at a folder without the meshes is a clear error that names
/// the files it looked for, never a panic or a silent fallback.
#[test]
fn a_mesh_folder_without_the_panda_meshes_is_refused_with_what_it_needs() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("no_meshes");
    std::fs::create_dir_all(dir.join("meshes/visual")).expect("mkdir");
    std::fs::write(dir.join("meshes/visual/link0.dae"), "not collada").expect("write");
    let e = PandaMeshes::find(&dir).expect_err("no meshes there");
    let shown = e.to_string();
    assert!(
        // The first file it could not use, by name.
        shown.contains("link0.dae"),
        "{shown}"
    );
    assert!(shown.contains("TANDEM_PANDA_MESHES"), "{shown}");
    let e = PandaMeshes::find(&dir.join("missing")).expect_err("not a folder");
    assert!(e.to_string().contains("not a folder"), "{e}");
    // A complete set of names with a broken file: the broken file is named.
    for stem in [
        "link0", "link1", "link2", "link3", "link4", "link5", "link6", "link7", "hand", "finger",
    ] {
        std::fs::write(dir.join(format!("meshes/visual/{stem}.dae")), "<COLLADA").expect("write");
    }
    let e = PandaMeshes::find(&dir).expect_err("broken files");
    assert!(e.to_string().contains(".dae"), "{e}");
}

/// With example-robot-data on disk (`scripts/fetch-example-robot-data.sh`, as CI runs it), the
/// recording draws the Panda from its visual meshes, every link with its materials' colours.
#[test]
fn the_panda_is_drawn_from_its_visual_meshes_when_they_are_on_disk() {
    let erd = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/erd");
    if !erd.is_dir() {
        println!(
            "skipped: example-robot-data not fetched (run scripts/fetch-example-robot-data.sh)"
        );
        return;
    }
    let meshes = PandaMeshes::find(&erd).expect("the fetched meshes load");
    assert!(
        meshes.folder.ends_with("panda_description/meshes/visual"),
        "{:?}",
        meshes.folder
    );
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join("one_brick_meshes.rrd");
    let (logged, _) =
        record_one_brick_with(&path, &dir.join("one_brick_meshes.jsonl"), Some(meshes));
    for link in [
        "panda_link0",
        "panda_link4",
        "panda_hand",
        "panda_leftfinger",
        "panda_rightfinger",
    ] {
        assert!(
            logged
                .iter()
                .any(|l| l.contains(&format!("/visual/{link}/mesh"))),
            "no mesh for {link}: {logged:?}"
        );
        assert!(
            !logged
                .iter()
                .any(|l| l.contains(&format!("/visual/{link}/shape"))),
            "{link} drawn from primitives as well"
        );
    }
}

/// An arm that faults mid-episode: the recording shows the stop, as a marker on the safety
/// plot and an error line that says why.
#[test]
fn a_faulted_arm_is_marked_in_the_recording() {
    use tandem::robot::driver::Fault;
    use tandem::robot::ideal_arm::IdealArm;
    use tandem::twin::{ArmChoice, run_episode_on};

    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("viz-fault");
    std::fs::create_dir_all(&dir).expect("a scratch folder");
    let path = dir.join("fault.rrd");
    let set = tandem::task::load(Path::new("tasks/wall-robot.toml")).expect("loads");
    let mut arm = IdealArm::new(TwinConfig::default().skills.home)
        .fail_at(3.0, Fault::CommunicationLost("cable pulled".into()));
    let mut recorder = Recorder::new(&Sink::File(path.clone()), "fault").expect("opens");
    let report = run_episode_on(
        &set,
        &TwinConfig::default(),
        Human::Absent,
        ArmChoice::External(&mut arm),
        &mut recorder,
    )
    .expect("the episode runs");
    assert!(report.stopped.is_some(), "{report:#?}");
    let entities: Vec<String> = recorder.entities().map(str::to_string).collect();
    recorder.close().expect("the recording is flushed");
    assert!(
        entities.iter().any(|e| e == "plots/markers/stop"),
        "{entities:?}"
    );
    if rerun_available() {
        let found = read_back(&path);
        // The marker's style is static; the stop itself is the one row on the timeline.
        let stop = &found["entities"]["plots/markers/stop"];
        assert_eq!(stop["rows"].as_u64(), Some(2), "{stop}");
        let timelines = stop["timelines"].as_array().expect("timelines");
        assert!(timelines.iter().any(|t| t == "sim_time"), "{stop}");
    }
}
