//! The live cell's code path without hardware: the episode drives an arm outside the twin (an
//! ideal stand-in for the real Panda) through the same tree and executive, and the twin
//! mirrors its measured joints as the monitor. A lost connection stops the arm, and the
//! episode says why.

use std::path::Path;

use tandem::human::synthetic::WorkerConfig;
use tandem::robot::driver::JointTrajectoryClient as _;
use tandem::robot::driver::{Fault, JointStateSensor as _};
use tandem::robot::ideal_arm::IdealArm;
use tandem::task::TaskSet;
use tandem::twin::telemetry::{ExecutiveView, Telemetry, TickView};
use tandem::twin::{ArmChoice, Human, TwinConfig, run_episode_on};
use tandem::world::Cell;

fn wall() -> TaskSet {
    tandem::task::load(Path::new("tasks/wall.toml")).expect("wall.toml loads")
}

/// Keeps what a console would be told of a stop.
#[derive(Default)]
struct Stops(Vec<(f64, String)>);

impl Telemetry for Stops {
    fn start(&mut self, _: &TaskSet, _: &Cell) {}
    fn tick(&mut self, _: &TickView<'_>) {}
    fn executive(&mut self, _: &ExecutiveView<'_>) {}
    fn stopped(&mut self, time: f64, why: &str) {
        self.0.push((time, why.to_string()));
    }
}

/// The wall with the simulated worker, on `arm`; what the episode reported and told of stops.
fn wall_on(arm: &mut IdealArm) -> (tandem::twin::TwinReport, Stops) {
    wall_on_with(arm, &TwinConfig::default())
}

fn wall_on_with(arm: &mut IdealArm, config: &TwinConfig) -> (tandem::twin::TwinReport, Stops) {
    let mut stops = Stops::default();
    let report = run_episode_on(
        &wall(),
        config,
        Human::Worker(WorkerConfig::default()),
        ArmChoice::External(arm),
        &mut stops,
    )
    .expect("the episode runs");
    (report, stops)
}

#[test]
fn the_twin_mirrors_an_external_arm_that_builds_the_wall_with_the_worker() {
    let mut arm = IdealArm::new(TwinConfig::default().skills.home);
    let (report, stops) = wall_on(&mut arm);
    assert_eq!(report.tasks_done, report.tasks_total, "{report:#?}");
    // The bricks are placed in the twin by the mirrored robot.
    assert_eq!(report.blocks_at_goal, report.tasks_total, "{report:#?}");
    assert!(report.worst_goal_distance_m < 0.005, "{report:#?}");
    assert!(
        report.faults.is_empty() && report.stopped.is_none(),
        "{report:#?}"
    );
    assert!(stops.0.is_empty());
    assert!(report.tasks_by_agent.get("robot").is_some_and(|&n| n > 0));
    // The twin stayed within a few milliradians of the arm it mirrors.
    let lag = report.monitor_lag_rad.expect("a mirror reports its lag");
    assert!(lag < 0.02, "lag {lag} rad");
}

#[test]
fn a_lost_connection_stops_the_arm_and_the_episode_says_why() {
    let mut arm = IdealArm::new(TwinConfig::default().skills.home)
        .fail_at(12.0, Fault::CommunicationLost("cable pulled".into()));
    let dir = std::env::temp_dir().join(format!("tandem-lost-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let journal = dir.join("episode.jsonl");
    let config = TwinConfig {
        journal: Some(journal.clone()),
        ..TwinConfig::default()
    };
    let (report, stops) = wall_on_with(&mut arm, &config);
    let why = report.stopped.clone().expect("the episode stopped");
    assert!(why.contains("communication lost: cable pulled"), "{why}");
    // The task under way was reported failed, and the executive's answer to it is journalled:
    // the last update takes the failure and re-plans.
    assert_eq!(report.failures, 1, "{report:#?}");
    let task = why
        .split("its task ")
        .nth(1)
        .and_then(|t| t.strip_suffix(" failed"))
        .unwrap_or_else(|| panic!("the message names the failed task: {why}"));
    let text = std::fs::read_to_string(&journal).unwrap();
    let last: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    let events = &last["update"]["events"];
    assert_eq!(events[0]["event"], "failed", "{last}");
    assert_eq!(events[0]["task"], task, "{last}");
    assert_eq!(events[0]["agent"], "robot", "{last}");
    std::fs::remove_dir_all(&dir).ok();
    assert!(report.tasks_done < report.tasks_total);
    assert_eq!(
        report.faults,
        vec!["communication lost: cable pulled".to_string()]
    );
    // Stopped in the control cycle the fault came, and told the telemetry once.
    assert!(
        (report.sim_time_s - 12.0).abs() < 0.01,
        "{}",
        report.sim_time_s
    );
    assert_eq!(stops.0.len(), 1);
    assert_eq!(stops.0[0].1, why);
    // The arm takes no more commands.
    let q = arm.joint_state().q;
    let refused = arm.follow(tandem::robot::driver::JointTrajectory::hold(q, 0.001));
    assert!(refused.is_err());
}

/// A tracked hand: at rest, then over brick b02's goal from 2.5 s to 5 s, then back.
struct ScriptedHand;

impl tandem::human::HandSource for ScriptedHand {
    fn sample(&mut self, t: f64) -> tandem::human::HandState {
        let rest = [0.95, -0.85, 0.25];
        let over = [0.50, -0.02, 0.08];
        let lerp = |a: [f64; 3], b: [f64; 3], s: f64| {
            let s = s.clamp(0.0, 1.0);
            [0, 1, 2].map(|i| a[i] + s * (b[i] - a[i]))
        };
        let p = if t < 5.0 {
            lerp(rest, over, t - 1.5)
        } else {
            lerp(over, rest, t - 5.0)
        };
        tandem::human::HandState::Known(tandem::world::convert::Pose::translation(p[0], p[1], p[2]))
    }
}

fn one_human_task() -> TaskSet {
    let mut set = wall();
    set.tasks.retain(|t| t.id == "t02");
    set
}

#[test]
fn a_real_worker_s_phases_come_from_the_tracked_hand_and_done_from_the_button() {
    use tandem::human::buttons::{Press, ScriptedButtons};
    let set = one_human_task();
    let mut hand = ScriptedHand;
    let mut buttons = ScriptedButtons::new(vec![(7.0, Press::Done { task: 0 })]);
    let report = tandem::twin::run_episode(
        &set,
        &TwinConfig::default(),
        Human::Live(&mut hand, &mut buttons),
    )
    .expect("the episode runs");
    let line = |what: &str| {
        report
            .log
            .iter()
            .find(|l| l.contains(what))
            .unwrap_or_else(|| panic!("no `{what}` in {:#?}", report.log))
            .clone()
    };
    let time = |l: String| -> f64 {
        l.split_whitespace()
            .next()
            .and_then(|t| t.parse().ok())
            .unwrap_or_else(|| panic!("no time in `{l}`"))
    };
    assert!(time(line("human starts preparation of t02")) < 0.1);
    // The palm crosses into the area (x 0.60) about 1.9 s into the reach.
    let execution = time(line("human starts execution of t02"));
    assert!((2.0..3.0).contains(&execution), "{execution}");
    let completion = time(line("human starts completion of t02"));
    assert!((5.0..6.0).contains(&completion), "{completion}");
    assert!((time(line("human completes t02")) - 7.0).abs() < 0.01);
    assert_eq!(report.tasks_done, 1);
    // The twin put the worker's brick on its goal.
    assert_eq!(report.blocks_at_goal, 1, "{report:#?}");
    assert_eq!(report.tasks_by_agent.get("human"), Some(&1));
}
