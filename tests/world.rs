//! The physics cell and the simulated arm: the multibody matches the kinematics, the servo
//! holds and tracks, blocks rest on the table.
#![allow(clippy::needless_range_loop)]

use tandem::robot::driver::{
    JointStateSensor, JointTrajectory, JointTrajectoryClient, MotionStatus,
};
use tandem::robot::kinematics::{Arm, RobotModel};
use tandem::robot::panda::{self, DOF};
use tandem::twin::sim_arm::SimArm;
use tandem::world::{Cell, CellLayout, convert};

fn wall() -> tandem::task::TaskSet {
    tandem::task::load(std::path::Path::new("tasks/wall.toml")).expect("wall.toml loads")
}

#[test]
fn multibody_link_poses_match_forward_kinematics() {
    let model = RobotModel::panda();
    let mut cell = Cell::new(&model, &wall(), CellLayout::default(), 0.001).unwrap();
    let q = [0.3, -0.5, 0.2, -2.0, 0.1, 1.8, 0.6];
    let arm = SimArm::new(&mut cell, q).unwrap();
    let measured = arm.joint_state().q;
    for j in 0..DOF {
        assert!(
            (measured[j] - q[j]).abs() < 1e-5,
            "joint {j}: {} vs {}",
            measured[j],
            q[j]
        );
    }
    let mut kin = Arm::panda();
    let fk = kin.fk(&q).unwrap();
    let hand = cell
        .robot
        .link_pose(panda::HAND_LINK, &cell.physics)
        .unwrap();
    let hand = convert::pose_from_physics(&hand);
    let tcp = hand * k::nalgebra::Translation3::new(0.0, 0.0, panda::TCP_OFFSET);
    let err = (tcp.translation.vector - fk.tcp.translation.vector).norm();
    assert!(err < 1e-4, "TCP of the multibody is {err} m from FK");
}

#[test]
fn servo_holds_ready_and_blocks_rest() {
    let model = RobotModel::panda();
    let set = wall();
    let mut cell = Cell::new(&model, &set, CellLayout::default(), 0.001).unwrap();
    let mut arm = SimArm::new(&mut cell, panda::Q_READY).unwrap();
    let t0 = std::time::Instant::now();
    for _ in 0..1000 {
        arm.servo(&mut cell);
        cell.step();
        arm.sense(&cell);
    }
    eprintln!("1000 steps in {:?}", t0.elapsed());
    let q = arm.joint_state().q;
    for j in 0..DOF {
        assert!(
            (q[j] - panda::Q_READY[j]).abs() < 2e-3,
            "joint {j} drifted to {}",
            q[j]
        );
    }
    for b in 0..cell.blocks.len() {
        let (pose, _) = cell.block_pose(b).unwrap();
        let start = set.blocks[b].start;
        let d = ((pose.translation.x - start[0]).powi(2) + (pose.translation.y - start[1]).powi(2))
            .sqrt();
        assert!(
            d < 1e-3 && pose.translation.z.abs() < 1e-3,
            "block {b} moved to {:?}",
            pose.translation
        );
    }
    // A small move on joint 1 is tracked.
    let start = arm.joint_state().q;
    let n = 1001;
    let mut traj = JointTrajectory {
        dt: 0.001,
        q: Vec::new(),
        dq: Vec::new(),
    };
    for k in 0..n {
        let s = k as f64 / (n - 1) as f64;
        // A 1 s move: the profile's rate is per second already.
        let [blend, rate, _, _] = tandem::robot::motion::min_jerk(s);
        let mut q = start;
        let mut dq = [0.0; DOF];
        q[0] += 0.5 * blend;
        dq[0] = 0.5 * rate;
        traj.q.push(q);
        traj.dq.push(dq);
    }
    arm.follow(traj).unwrap();
    let mut worst: f64 = 0.0;
    for _ in 0..1500 {
        arm.servo(&mut cell);
        cell.step();
        arm.sense(&cell);
        worst = worst.max((arm.joint_state().q[0] - arm.target().0[0]).abs());
    }
    assert_eq!(arm.motion(), MotionStatus::Done);
    assert!(worst < 5e-3, "tracking error {worst}");
    eprintln!(
        "worst tracking error {worst:.2e}, limit use {:?}",
        arm.limit_use()
    );
}

#[test]
#[ignore]
fn step_cost_breakdown() {
    let model = RobotModel::panda();
    let mut set = wall();
    for (label, blocks) in [("9 blocks", set.blocks.clone()), ("no blocks", Vec::new())] {
        set.blocks = blocks;
        let mut cell = Cell::new(&model, &set, CellLayout::default(), 0.001).unwrap();
        let mut arm = SimArm::new(&mut cell, panda::Q_READY).unwrap();
        for phase in 0..3 {
            let t0 = std::time::Instant::now();
            let mut physics = std::time::Duration::ZERO;
            for _ in 0..1000 {
                arm.servo(&mut cell);
                let p = std::time::Instant::now();
                cell.step();
                physics += p.elapsed();
                arm.sense(&cell);
            }
            eprintln!(
                "{label} second {phase}: total {:?}, physics {:?}",
                t0.elapsed(),
                physics
            );
        }
    }
}

/// The hand behind the robot's base, fingers pointing at it, at the height of the cable foot's
/// top: the closest pair is a fingertip and the foot's box, 0.534 m apart by hand calculation.
#[test]
fn hand_separation_is_the_exact_shape_distance() {
    let model = RobotModel::panda();
    let mut cell = Cell::new(&model, &wall(), CellLayout::default(), 0.001).unwrap();
    let _arm = SimArm::new(&mut cell, panda::Q_READY).unwrap();
    assert_eq!(cell.hand_separation(), None, "no hand yet");
    let behind = |x: f64| convert::Pose::translation(x, 0.0, 0.07);
    cell.place_hand(&behind(-0.8));
    cell.step();
    let sep = cell.hand_separation().expect("a hand");
    // Fingertip sphere centre at x = -0.8 + 0.045 + 0.062, y = +-0.01, z = 0.07, radius
    // 0.009; the foot box spans x in [-0.15, -0.05], |y| <= 0.055, z in [0, 0.06].
    let expected = ((-0.15f64 - (-0.693)).powi(2) + 0.01f64.powi(2)).sqrt() - 0.009;
    assert!(
        (sep.distance - expected).abs() < 1e-3,
        "{} m to {}, expected {expected}",
        sep.distance,
        sep.link
    );
    assert_eq!(sep.link, panda::BASE_LINK);
    // Pushed in until the fingers overlap the foot: touching is distance 0.
    cell.place_hand(&convert::Pose::translation(-0.2, 0.0, 0.05));
    cell.step();
    let touching = cell.hand_separation().expect("a hand");
    assert!(touching.distance < 1e-6, "{touching:?}");
}
