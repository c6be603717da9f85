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

#[test]
fn the_twin_mirrors_an_external_arm_that_builds_the_wall_with_the_worker() {
    let config = TwinConfig::default();
    let mut arm = IdealArm::new(config.skills.home);
    let mut stops = Stops::default();
    let report = run_episode_on(
        &wall(),
        &config,
        Human::Worker(WorkerConfig::default()),
        ArmChoice::External(&mut arm),
        &mut stops,
    )
    .expect("the episode runs");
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
    let config = TwinConfig::default();
    let mut arm = IdealArm::new(config.skills.home)
        .fail_at(12.0, Fault::CommunicationLost("cable pulled".into()));
    let mut stops = Stops::default();
    let report = run_episode_on(
        &wall(),
        &config,
        Human::Worker(WorkerConfig::default()),
        ArmChoice::External(&mut arm),
        &mut stops,
    )
    .expect("the episode runs");
    let why = report.stopped.clone().expect("the episode stopped");
    assert!(why.contains("communication lost: cable pulled"), "{why}");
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
