//! Robot-only episodes in the physics twin: the executive, the behavior tree and the simulated
//! Panda pick and place in the Rapier cell, and the physics says where the blocks ended.

use std::path::Path;

use tandem::task::TaskSet;
use tandem::twin::{TwinConfig, TwinReport, run_robot_only};

fn wall_robot() -> TaskSet {
    tandem::task::load(Path::new("tasks/wall-robot.toml")).expect("wall-robot.toml loads")
}

fn episode(set: &TaskSet, seed: u64) -> TwinReport {
    run_robot_only(
        set,
        &TwinConfig {
            seed,
            ..TwinConfig::default()
        },
    )
    .expect("episode runs")
}

/// What every robot-only episode must show (the bar).
fn assert_built(r: &TwinReport, seed: u64) {
    assert!(!r.timed_out, "seed {seed}: timed out: {r:#?}");
    assert_eq!(r.tasks_done, r.tasks_total, "seed {seed}: {r:#?}");
    assert_eq!(r.blocks_off_table, 0, "seed {seed}");
    assert!(r.faults.is_empty(), "seed {seed}: {:?}", r.faults);
    // Joint position, velocity and torque stay within the Panda's limits.
    assert!(
        r.joint_position_use < 1.0 && r.joint_velocity_use < 1.0 && r.joint_torque_use <= 1.0,
        "seed {seed}: {r:#?}"
    );
    assert!(r.makespan_s.is_some_and(|m| m > 0.0));
}

/// One task of the wall: the robot takes brick b00 from its storage and lays it on its goal;
/// the observer sees the phases from the TCP's zone and the block at rest on its goal.
#[test]
fn the_robot_lays_one_brick_on_its_goal() {
    let mut set = wall_robot();
    set.tasks.retain(|t| t.id == "t00");
    let r = episode(&set, 0);
    assert_built(&r, 0);
    let at_goal = r.blocks_at_goal;
    assert!(at_goal >= 1, "{r:#?}");
    let phases: Vec<&String> = r.log.iter().filter(|l| l.contains("starts")).collect();
    assert_eq!(
        phases.len(),
        3,
        "preparation, execution, completion: {:?}",
        r.log
    );
    assert!(
        r.log.iter().any(|l| l.contains("robot completes t00")),
        "{:?}",
        r.log
    );
}

#[test]
fn a_collaborative_file_is_refused_for_a_robot_only_run() {
    let set = tandem::task::load(Path::new("tasks/wall.toml")).unwrap();
    let err = run_robot_only(&set, &TwinConfig::default()).expect_err("refused");
    assert!(err.to_string().contains("t02"), "{err}");
}

/// The bar: the whole robot-only wall in 20 seeds (start poses jittered by up to 4 mm
/// and 4°), every block at rest within 5 mm and 5° of its goal, none off the table, and no
/// joint past its position, velocity or torque limit. About 2 minutes in release, so it is
/// ignored by `cargo test`; `.ci/run` runs it with
/// `cargo test --release --test twin -- --include-ignored`.
#[test]
#[ignore]
fn twenty_seeds_of_the_robot_only_wall() {
    let set = wall_robot();
    for seed in 0..20 {
        let r = episode(&set, seed);
        eprintln!(
            "seed {seed}: makespan {:?} s, grasp retries {}, place retries {}, limit use q {:.3} \
             dq {:.3} tau {:.3}, worst {:.1} mm {:.2} deg, {:.1}x real time",
            r.makespan_s,
            r.grasp_retries,
            r.place_retries,
            r.joint_position_use,
            r.joint_velocity_use,
            r.joint_torque_use,
            r.worst_goal_distance_m * 1e3,
            r.worst_goal_angle_deg,
            r.real_time_factor
        );
        assert_built(&r, seed);
        assert_eq!(r.blocks_at_goal, r.tasks_total, "seed {seed}: {r:#?}");
        assert!(r.worst_goal_distance_m <= 0.005 && r.worst_goal_angle_deg <= 5.0);
    }
}
