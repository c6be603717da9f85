//! The Franka Research 3 (FR3) as data: its joint limits and the position-dependent velocity
//! limits its controller enforces near the ends of each joint's range.
//!
//! The FR3 shares the Panda's kinematic structure (seven joints, the same modified DH table in
//! Franka's documentation) but not its limits: every joint may accelerate at 10 rad/s² and
//! jerk at 5000 rad/s³ (the Panda: 7.5 to 20 and 3750 to 10000, per joint), it is faster
//! (2.62 and up to 5.26 rad/s against 2.175 and 2.61), and its position ranges differ, joint 6
//! most (0.5445 to 4.5169 rad against -0.0175 to 3.7525). Only these limits are modelled; the
//! twin's cell keeps our Panda's geometry and inertials ([`super::panda`]) for either arm.

use super::panda::{DOF, JointLimits};

const fn lim(q_min: f64, q_max: f64, qd: f64, qdd: f64, qddd: f64, tau: f64) -> JointLimits {
    JointLimits {
        q_min,
        q_max,
        qd,
        qdd,
        qddd,
        tau,
    }
}

/// Franka's published FR3 joint limits: "Robot and interface specifications", section "Limits
/// for Franka Research 3" of the FCI documentation (the table
/// `source/control-parameters-joint-fr3.csv` of `frankaemika/docs`):
///
/// | | J1 | J2 | J3 | J4 | J5 | J6 | J7 |
/// |---|---|---|---|---|---|---|---|
/// | q_max (rad) | 2.7437 | 1.7837 | 2.9007 | -0.1518 | 2.8065 | 4.5169 | 3.0159 |
/// | q_min (rad) | -2.7437 | -1.7837 | -2.9007 | -3.0421 | -2.8065 | 0.5445 | -3.0159 |
/// | q̇_max (rad/s) | 2.62 | 2.62 | 2.62 | 2.62 | 5.26 | 4.18 | 5.26 |
/// | q̈_max (rad/s²) | 10 | 10 | 10 | 10 | 10 | 10 | 10 |
/// | q⃛_max (rad/s³) | 5000 | 5000 | 5000 | 5000 | 5000 | 5000 | 5000 |
/// | τ_max (N m) | 87 | 87 | 87 | 87 | 12 | 12 | 12 |
///
/// The torque rate limit is 1000 N m/s on every joint, as the Panda's
/// ([`super::panda::TAU_RATE_MAX`]). Near the ends of its range a joint's velocity is bounded
/// further: see [`VELOCITY_ENVELOPE`].
#[rustfmt::skip]
pub const LIMITS: [JointLimits; DOF] = [
    lim(-2.7437, 2.7437, 2.62, 10.0, 5000.0, 87.0),
    lim(-1.7837, 1.7837, 2.62, 10.0, 5000.0, 87.0),
    lim(-2.9007, 2.9007, 2.62, 10.0, 5000.0, 87.0),
    lim(-3.0421, -0.1518, 2.62, 10.0, 5000.0, 87.0),
    lim(-2.8065, 2.8065, 5.26, 10.0, 5000.0, 12.0),
    lim(0.5445, 4.5169, 4.18, 10.0, 5000.0, 12.0),
    lim(-3.0159, 3.0159, 5.26, 10.0, 5000.0, 12.0),
];

/// One joint's position-dependent velocity limit, as the FR3 describes it in the URDF it
/// serves (`<limit>` and `<position_based_velocity_limits>`, the same numbers as
/// franka_description's FR3 and libfranka's `computeUpperLimitsJointVelocity`):
///
/// ```text
/// upper(q) = min(max_velocity, max(0, sqrt(2 · deceleration · (upper − q)) − offset))
/// lower(q) = max(−max_velocity, min(0, offset − sqrt(2 · deceleration · (q − lower))))
/// ```
///
/// so a joint near an end of its range may only move towards it as fast as it can still brake.
/// The `lower`/`upper` here are the robot's hard stops, a little outside [`LIMITS`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityEnvelope {
    pub max_velocity: f64,
    pub offset: f64,
    pub deceleration: f64,
    pub lower: f64,
    pub upper: f64,
}

const fn env(
    max_velocity: f64,
    offset: f64,
    deceleration: f64,
    lower: f64,
    upper: f64,
) -> VelocityEnvelope {
    VelocityEnvelope {
        max_velocity,
        offset,
        deceleration,
        lower,
        upper,
    }
}

/// The FR3's velocity envelope per joint (see [`VelocityEnvelope`]). A connected FR3 serves
/// its own; `FrankaArm` uses that one, and this one where the robot serves none.
#[rustfmt::skip]
pub const VELOCITY_ENVELOPE: [VelocityEnvelope; DOF] = [
    env(2.62, 0.30, 6.0, -2.7501, 2.7501),
    env(2.62, 0.20, 2.585, -1.7918, 1.7918),
    env(2.62, 0.20, 3.5, -2.9065, 2.9065),
    env(2.62, 0.30, 4.0, -3.0481, -0.1458),
    env(5.26, 0.35, 17.0, -2.8101, 2.8101),
    env(4.18, 0.35, 5.5, 0.54092, 4.5205),
    env(5.26, 0.35, 17.0, -3.0196, 3.0196),
];

impl VelocityEnvelope {
    /// The (lower, upper) velocity bound at position `q` (rad/s).
    pub fn bounds(&self, q: f64) -> (f64, f64) {
        let upper = ((2.0 * self.deceleration * (self.upper - q)).max(0.0).sqrt() - self.offset)
            .clamp(0.0, self.max_velocity);
        let lower = ((2.0 * self.deceleration * (q - self.lower)).max(0.0).sqrt() - self.offset)
            .clamp(0.0, self.max_velocity);
        (-lower, upper)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::panda::{self, Q_READY};

    #[test]
    fn the_ready_pose_is_inside_both_arms_ranges() {
        for j in 0..DOF {
            for l in [&LIMITS[j], &panda::LIMITS[j]] {
                assert!((l.q_min..=l.q_max).contains(&Q_READY[j]), "joint {}", j + 1);
            }
        }
    }

    #[test]
    fn published_ranges_lie_inside_the_hard_stops() {
        for (l, e) in LIMITS.iter().zip(VELOCITY_ENVELOPE) {
            assert!(e.lower < l.q_min && l.q_max < e.upper, "{l:?} {e:?}");
            assert_eq!(e.max_velocity, l.qd);
        }
    }

    #[test]
    fn the_envelope_closes_towards_each_stop() {
        let e = VELOCITY_ENVELOPE[0];
        // Mid-range: the flat limit both ways.
        assert_eq!(e.bounds(0.0), (-2.62, 2.62));
        // 0.1 rad from the upper stop: sqrt(2 * 6 * 0.1) - 0.3 = 0.795 rad/s towards it, the
        // full speed away from it.
        let (lower, upper) = e.bounds(e.upper - 0.1);
        assert!((upper - ((1.2f64).sqrt() - 0.3)).abs() < 1e-12, "{upper}");
        assert_eq!(lower, -2.62);
        // At the stop: nothing further.
        assert_eq!(e.bounds(e.upper).1, 0.0);
        assert_eq!(e.bounds(e.lower).0, 0.0);
    }
}
