//! Motion generation: joint moves between random in-limit poses and straight TCP lines from
//! the ready pose, held to the scaled Panda limits by finite differences of the samples.

use k::nalgebra as na;
use proptest::prelude::*;
use rand::SeedableRng as _;
use rand_chacha::ChaCha8Rng;
use tandem::robot::driver::JointTrajectory;
use tandem::robot::kinematics::{Arm, Pose};
use tandem::robot::motion::{
    DEFAULT_SCALE, MotionError, MotionLimits, cartesian_line, joint_motion, limit_use,
    min_jerk_duration,
};
use tandem::robot::panda::{self, DOF, Q_READY};

/// The arm's period.
const DT: f64 = 1e-3;

/// Slack on the velocity, acceleration and jerk use. Finite differences of a minimum-jerk
/// move are averages of its derivatives, so in exact arithmetic they never exceed the
/// analytic peaks, which are within the limits by construction. What remains is round-off:
/// a third difference of positions of a few radians carries about 8 · 3 rad · 2.2e-16 ≈ 5e-15
/// rad of error, which over dt³ = 1e-9 s³ is 5e-6 rad/s³, against jerk limits of at least
/// 1875 rad/s³ at the default scale: a relative 3e-9 (less still for acceleration and
/// velocity). 1e-6 covers that with room.
const SLACK: f64 = 1e-6;

fn assert_within(traj: &JointTrajectory, limits: &MotionLimits) {
    let used = limit_use(traj, limits);
    assert!(used.max_position() <= 1.0, "position limits left:\n{used}");
    assert!(used.max_velocity() <= 1.0 + SLACK, "{used}");
    assert!(used.max_acceleration() <= 1.0 + SLACK, "{used}");
    assert!(used.max_jerk() <= 1.0 + SLACK, "{used}");
}

fn assert_at_rest_at_both_ends(traj: &JointTrajectory) {
    let n = traj.q.len() - 1;
    assert_eq!(traj.dq[0], [0.0; DOF]);
    assert_eq!(traj.dq[n], [0.0; DOF]);
    // Zero acceleration at the ends: the first and last steps are O(dt³), far below a step
    // at full speed.
    for j in 0..DOF {
        for (a, b) in [(0, 1), (n - 1, n)] {
            let v = (traj.q[b][j] - traj.q[a][j]) / traj.dt;
            assert!(
                v.abs() < 1e-3,
                "joint {j} moves {v} rad/s in its end period"
            );
        }
    }
}

fn in_limit_q() -> impl Strategy<Value = [f64; DOF]> {
    let joint = |j: usize| panda::LIMITS[j].q_min..=panda::LIMITS[j].q_max;
    (
        joint(0),
        joint(1),
        joint(2),
        joint(3),
        joint(4),
        joint(5),
        joint(6),
    )
        .prop_map(|(a, b, c, d, e, f, g)| [a, b, c, d, e, f, g])
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn joint_moves_are_exact_synchronised_and_within_limits(
        from in in_limit_q(),
        to in in_limit_q(),
        scale in 0.05..=1.0f64,
    ) {
        let limits = MotionLimits::panda(scale).expect("scale drawn in (0, 1]");
        let traj = joint_motion(from, to, &limits, DT).expect("in-limit ends");
        traj.check().expect("well-formed trajectory");
        let n = traj.q.len() - 1;
        prop_assert_eq!(traj.q[0], from);
        prop_assert_eq!(traj.q[n], to);
        assert_within(&traj, &limits);
        assert_at_rest_at_both_ends(&traj);
        // The shortest whole number of periods.
        let t = (0..DOF)
            .map(|j| min_jerk_duration(to[j] - from[j], limits.velocity[j],
                limits.acceleration[j], limits.jerk[j]))
            .fold(0.0, f64::max);
        prop_assert!(traj.duration() >= t && traj.duration() < t + DT + 1e-12);
        // Synchronised: every joint has covered the same fraction at every sample.
        let lead = (0..DOF)
            .max_by(|&a, &b| (to[a] - from[a]).abs().total_cmp(&(to[b] - from[b]).abs()))
            .expect("seven joints");
        for (k, q) in traj.q.iter().enumerate().step_by(17) {
            let f = (q[lead] - from[lead]) / (to[lead] - from[lead]);
            for j in 0..DOF {
                let expected = from[j] + f * (to[j] - from[j]);
                prop_assert!((q[j] - expected).abs() < 1e-9, "sample {} joint {}", k, j);
            }
        }
        // dq is the velocity: it matches central differences to O(dt²).
        for k in (1..n).step_by(13) {
            for j in 0..DOF {
                let fd = (traj.q[k + 1][j] - traj.q[k - 1][j]) / (2.0 * DT);
                prop_assert!((traj.dq[k][j] - fd).abs() < 1e-3 * limits.velocity[j]);
            }
        }
    }
}

#[test]
fn typical_joint_moves_take_seconds_at_the_default_scale() {
    let limits = MotionLimits::default();
    assert_eq!(DEFAULT_SCALE, 0.5);
    let mut q = Q_READY;
    q[0] = 1.5;
    q[3] = -1.5;
    let traj = joint_motion(Q_READY, q, &limits, DT).expect("in-limit ends");
    // J1 moves 1.5 rad at 1.0875 rad/s: 1.875 * 1.5 / 1.0875 = 2.586 s.
    assert!(
        (traj.duration() - 2.587).abs() < 1e-9,
        "{}",
        traj.duration()
    );
    assert_within(&traj, &limits);
}

/// The TCP of every sample against the line from `start` to `target`: the largest distance
/// from the segment (m), computed here independently of the planner.
fn deviation_from_segment(
    arm: &mut Arm,
    traj: &JointTrajectory,
    start: &Pose,
    target: &Pose,
) -> f64 {
    let a = start.translation.vector;
    let b = target.translation.vector;
    let ab = b - a;
    traj.q
        .iter()
        .map(|q| {
            let p = arm.fk(q).expect("in-limit samples").tcp.translation.vector;
            let s = if ab.norm() > 0.0 {
                ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p - (a + ab * s)).norm()
        })
        .fold(0.0, f64::max)
}

fn line(
    arm: &mut Arm,
    q_start: [f64; DOF],
    target: &Pose,
    rng: &mut ChaCha8Rng,
) -> Result<JointTrajectory, MotionError> {
    cartesian_line(arm, q_start, target, &MotionLimits::default(), DT, rng)
}

#[test]
fn cartesian_line_down_ten_centimetres_and_back() {
    let mut arm = Arm::panda();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let limits = MotionLimits::default();
    let ready = arm.fk(&Q_READY).expect("ready is in limits").tcp;
    let below = na::Translation3::new(0.0, 0.0, -0.1) * ready;

    let clock = std::time::Instant::now();
    let down = line(&mut arm, Q_READY, &below, &mut rng).expect("a reachable line");
    eprintln!("planned 10 cm down in {:?}", clock.elapsed());
    traj_checks(&mut arm, &down, &ready, &below, &limits);
    assert_eq!(down.q[0], Q_READY);
    let end = *down.end().expect("samples");

    let up = line(&mut arm, end, &ready, &mut rng).expect("the way back");
    traj_checks(&mut arm, &up, &below, &ready, &limits);
    // Back at the ready TCP; the redundant joint may drift a little, not jump.
    let back = *up.end().expect("samples");
    let drift = (0..DOF)
        .map(|j| (back[j] - Q_READY[j]).abs())
        .fold(0.0, f64::max);
    assert!(drift < 0.05, "{back:?}");
    eprintln!(
        "down 10 cm: {:.3} s, back: {:.3} s (joint drift {drift:.2e} rad); limit use down:\n{}",
        down.duration(),
        up.duration(),
        limit_use(&down, &limits)
    );
}

fn traj_checks(
    arm: &mut Arm,
    traj: &JointTrajectory,
    from: &Pose,
    to: &Pose,
    limits: &MotionLimits,
) {
    traj.check().expect("well-formed trajectory");
    assert_within(traj, limits);
    assert_at_rest_at_both_ends(traj);
    let dev = deviation_from_segment(arm, traj, from, to);
    assert!(dev < 1e-3, "TCP leaves the line by {dev} m");
    eprintln!("  TCP within {dev:.1e} m of the line");
    let reached = arm.fk(traj.end().expect("samples")).expect("in limits").tcp;
    let (pe, re) = tandem::robot::kinematics::pose_error(&reached, to);
    assert!(
        pe < 1e-5 && re < 1e-4,
        "end misses the target by {pe} m, {re} rad"
    );
}

#[test]
fn approach_lines_of_five_to_fifteen_centimetres() {
    let mut arm = Arm::panda();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let limits = MotionLimits::default();
    // Ready, and a pose turned 0.8 rad about the base with the elbow a little higher.
    let mut aside = Q_READY;
    aside[0] = 0.8;
    aside[3] = -2.0;
    for q in [Q_READY, aside] {
        let start = arm.fk(&q).expect("in-limit pose").tcp;
        for depth in [0.05, 0.15] {
            let target = na::Translation3::new(0.0, 0.0, -depth) * start;
            let traj = line(&mut arm, q, &target, &mut rng).expect("a reachable line");
            traj_checks(&mut arm, &traj, &start, &target, &limits);
            eprintln!(
                "{:.0} cm down from {:?}: {:.3} s",
                depth * 100.0,
                q.map(|x| (x * 100.0).round() / 100.0),
                traj.duration()
            );
        }
    }
}

#[test]
fn cartesian_line_with_a_turn() {
    let mut arm = Arm::panda();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let limits = MotionLimits::default();
    let ready = arm.fk(&Q_READY).expect("ready is in limits").tcp;
    // 5 cm sideways and up while turning 30° about the vertical.
    let turn = na::UnitQuaternion::from_axis_angle(&na::Vector3::z_axis(), 30f64.to_radians());
    let target = Pose::from_parts(
        na::Translation3::from(ready.translation.vector + na::Vector3::new(0.0, 0.05, 0.03)),
        turn * ready.rotation,
    );
    let traj = line(&mut arm, Q_READY, &target, &mut rng).expect("a reachable line");
    traj_checks(&mut arm, &traj, &ready, &target, &limits);
    eprintln!("5.8 cm with a 30° turn: {:.3} s", traj.duration());
}

#[test]
fn zero_line_holds() {
    let mut arm = Arm::panda();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let ready = arm.fk(&Q_READY).expect("ready is in limits").tcp;
    let traj = line(&mut arm, Q_READY, &ready, &mut rng).expect("nothing to do");
    assert_eq!(traj, JointTrajectory::hold(Q_READY, DT));
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let limits = MotionLimits::default();
    let mut nan = Q_READY;
    nan[2] = f64::NAN;
    let mut outside = Q_READY;
    outside[5] = 3.8;
    for (from, to) in [
        (nan, Q_READY),
        (Q_READY, nan),
        (Q_READY, outside),
        (outside, Q_READY),
    ] {
        let err = joint_motion(from, to, &limits, DT).expect_err("bad end");
        let msg = err.to_string();
        assert!(
            msg.contains("joint 3 is NaN") || msg.contains("joint 6 at 3.8"),
            "{msg}"
        );
    }
    for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        let err = joint_motion(Q_READY, Q_READY, &limits, dt).expect_err("bad period");
        assert!(matches!(err, MotionError::BadPeriod(_)), "{err}");
    }
    let err = joint_motion(Q_READY, Q_READY, &limits, 1e-12).map(|t| t.q.len());
    assert!(err.is_ok(), "a hold needs no samples: {err:?}");
    let mut far = Q_READY;
    far[0] = 2.8;
    let err = joint_motion(Q_READY, far, &limits, 1e-9).expect_err("too many samples");
    assert!(matches!(err, MotionError::TooLong { .. }), "{err}");
    let mut broken = limits;
    broken.velocity[1] = f64::NAN;
    let err = joint_motion(Q_READY, far, &broken, DT).expect_err("bad limits");
    assert!(
        err.to_string().contains("joint 2 velocity limit NaN"),
        "{err}"
    );

    let mut arm = Arm::panda();
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let ready = arm.fk(&Q_READY).expect("ready is in limits").tcp;
    let err = line(&mut arm, nan, &ready, &mut rng).expect_err("NaN start");
    assert!(err.to_string().contains("start: joint 3 is NaN"), "{err}");
    let err = line(&mut arm, outside, &ready, &mut rng).expect_err("start out of limits");
    assert!(err.to_string().contains("joint 6 at 3.8"), "{err}");
    let mut bad_target = ready;
    bad_target.translation.vector.x = f64::NAN;
    let err = line(&mut arm, Q_READY, &bad_target, &mut rng).expect_err("NaN target");
    assert!(matches!(err, MotionError::NonFiniteTarget), "{err}");
    // 1.5 m up: out of reach part of the way.
    let unreachable = na::Translation3::new(0.0, 0.0, 1.5) * ready;
    let err = line(&mut arm, Q_READY, &unreachable, &mut rng).expect_err("out of reach");
    assert!(
        matches!(err, MotionError::Ik { .. } | MotionError::BranchFlip { .. }),
        "{err}"
    );
    eprintln!("out of reach: {err}");
}
