//! The robot: our Panda model ([`panda`]), the FR3's limits ([`fr3`]) and which of the two an
//! arm is ([`ArmModel`]), the kinematics ([`kinematics`]) and motions ([`motion`]), how much of
//! its limits a motion or the arm uses ([`limits`]), and the driver traits ([`driver`]) through
//! which the behavior tree moves it.
//! `tandem_twin::sim_arm::SimArm` implements them on the physics twin's multibody; with the cargo feature
//! `franka`, `franka::FrankaArm` implements them on the real arm.

pub mod driver;
pub mod fr3;
#[cfg(feature = "franka")]
pub mod franka;
pub mod ideal_arm;
pub mod kinematics;
pub mod limits;
pub mod motion;
pub mod panda;

use panda::{DOF, JointLimits};

/// Which Franka arm: the two share their kinematic structure and differ in their limits and in
/// the version of the Franka Control Interface (FCI) they speak. `FrankaArm` tells them apart
/// by that version when it connects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArmModel {
    /// The Franka Emika Panda (FER), FCI version 5.
    Panda,
    /// The Franka Research 3, FCI version 10.
    Fr3,
}

impl ArmModel {
    pub const ALL: [ArmModel; 2] = [ArmModel::Panda, ArmModel::Fr3];

    /// The arm's name, as messages give it.
    pub fn name(self) -> &'static str {
        match self {
            ArmModel::Panda => "Panda",
            ArmModel::Fr3 => "FR3",
        }
    }

    /// The version of the FCI protocol the arm's controller speaks.
    pub fn fci_version(self) -> u16 {
        match self {
            ArmModel::Panda => 5,
            ArmModel::Fr3 => 10,
        }
    }

    /// The arm that speaks FCI version `version`, if one of ours does.
    pub fn of_fci_version(version: u16) -> Option<ArmModel> {
        ArmModel::ALL
            .into_iter()
            .find(|m| m.fci_version() == version)
    }

    /// Franka's published joint limits of this arm.
    pub fn limits(self) -> &'static [JointLimits; DOF] {
        match self {
            ArmModel::Panda => &panda::LIMITS,
            ArmModel::Fr3 => &fr3::LIMITS,
        }
    }

    /// The limits a motion for this arm is planned within, with velocity, acceleration and
    /// jerk times `scale` ∈ (0, 1]: the tighter of this arm's and our Panda's on every joint,
    /// since the twin's cell models the Panda and so can only follow poses and rates both arms
    /// can take. For the Panda that is [`motion::MotionLimits::panda`].
    ///
    /// # Errors
    /// [`motion::MotionError::BadScale`] for a scale outside (0, 1].
    pub fn motion_limits(self, scale: f64) -> Result<motion::MotionLimits, motion::MotionError> {
        let mut limits = motion::MotionLimits::panda(scale)?;
        for (j, l) in self.limits().iter().enumerate() {
            limits.q_min[j] = limits.q_min[j].max(l.q_min);
            limits.q_max[j] = limits.q_max[j].min(l.q_max);
            limits.velocity[j] = limits.velocity[j].min(l.qd * scale);
            limits.acceleration[j] = limits.acceleration[j].min(l.qdd * scale);
            limits.jerk[j] = limits.jerk[j].min(l.qddd * scale);
        }
        Ok(limits)
    }

    /// The limits the skills plan with when they drive this arm over the wire:
    /// [`motion_limits`](Self::motion_limits), with each joint's acceleration at most a
    /// quarter of its jerk limit times the control cycle. When our cycle and the robot's slip
    /// by one (a late command, two in one of its cycles), the robot's differences read a jump
    /// of about the planned acceleration within one cycle: a jerk of about `a / 1 ms`. At the
    /// Panda's planning accelerations (up to 5 rad/s²) the simulated FR3 aborted the
    /// robot-only wall so in two runs of three, with 5142 and 5570 rad/s³ against its 5000;
    /// capped (1.25 rad/s² on the FR3), the runs on an idle machine passed. The quarter also
    /// covers a robot that stood in for a missed command at constant velocity, cruder than
    /// Control's constant acceleration: that reads as `3 a / 1 ms`.
    ///
    /// # Errors
    /// [`motion::MotionError::BadScale`] for a scale outside (0, 1].
    pub fn wire_limits(self, scale: f64) -> Result<motion::MotionLimits, motion::MotionError> {
        let mut limits = self.motion_limits(scale)?;
        for (j, l) in self.limits().iter().enumerate() {
            let survives_a_slip = SLIP_SHARE * l.qddd * CONTROL_CYCLE;
            limits.acceleration[j] = limits.acceleration[j].min(survives_a_slip);
        }
        Ok(limits)
    }
}

impl ArmModel {
    /// How much of the arm's position-dependent velocity envelope a trajectory uses: the
    /// largest |velocity| over its bound, over its samples and joints (0 for an arm without an
    /// envelope, the Panda). The envelope narrows towards each end of a joint's range, which a
    /// planner with flat velocity limits does not see.
    pub fn envelope_use(self, trajectory: &driver::JointTrajectory) -> f64 {
        let ArmModel::Fr3 = self else {
            return 0.0;
        };
        let dt = trajectory.dt;
        let mut worst: f64 = 0.0;
        for pair in trajectory.q.windows(2) {
            for (j, envelope) in fr3::VELOCITY_ENVELOPE.iter().enumerate() {
                let v = (pair[1][j] - pair[0][j]) / dt;
                // The envelope is monotonic in q, so the segment's ends bound it.
                let (lo_a, hi_a) = envelope.bounds(pair[0][j]);
                let (lo_b, hi_b) = envelope.bounds(pair[1][j]);
                let bound = if v >= 0.0 {
                    hi_a.min(hi_b)
                } else {
                    -lo_a.max(lo_b)
                };
                let used = if bound > 0.0 {
                    v.abs() / bound
                } else if v == 0.0 {
                    0.0
                } else {
                    f64::INFINITY
                };
                worst = worst.max(used);
            }
        }
        worst
    }
}

/// The arm's control period, in seconds (Franka's 1 kHz).
pub const CONTROL_CYCLE: f64 = 0.001;

/// The share of the jerk limit that a slip of one control cycle may use up (see
/// [`ArmModel::wire_limits`]); the rest is the planned motion's own jerk.
const SLIP_SHARE: f64 = 0.25;

impl std::fmt::Display for ArmModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn models_by_fci_version() {
        assert_eq!(ArmModel::of_fci_version(5), Some(ArmModel::Panda));
        assert_eq!(ArmModel::of_fci_version(10), Some(ArmModel::Fr3));
        assert_eq!(ArmModel::of_fci_version(7), None);
    }

    #[test]
    fn planning_limits_are_within_both_arms() {
        assert_eq!(
            ArmModel::Panda.motion_limits(0.5).ok(),
            motion::MotionLimits::panda(0.5).ok()
        );
        let fr3 = ArmModel::Fr3.motion_limits(1.0).expect("scale 1");
        // Joint 6: the FR3's lower end (0.5445) and the Panda's upper one (3.7525).
        assert_eq!((fr3.q_min[5], fr3.q_max[5]), (0.5445, 3.7525));
        // Joint 1 accelerates at the FR3's 10 rad/s² (the Panda's 15), joint 2 at the
        // Panda's 7.5 (the FR3's 10); velocities are the Panda's, the FR3 being faster.
        assert_eq!(fr3.acceleration[0], 10.0);
        assert_eq!(fr3.acceleration[1], 7.5);
        assert_eq!(
            Some(fr3.velocity),
            motion::MotionLimits::panda(1.0).ok().map(|l| l.velocity)
        );
        assert!(ArmModel::Fr3.motion_limits(0.0).is_err());
    }

    /// The largest |third difference| / dt³ of 1 kHz commands, per joint.
    fn worst_jerk(q: &[[f64; DOF]]) -> [f64; DOF] {
        let dt = CONTROL_CYCLE;
        std::array::from_fn(|j| {
            q.windows(4)
                .map(|w| (w[3][j] - 3.0 * w[2][j] + 3.0 * w[1][j] - w[0][j]).abs() / dt.powi(3))
                .fold(0.0, f64::max)
        })
    }

    #[test]
    fn a_missed_cycle_on_the_wire_stays_within_the_jerk_limit() {
        // The evasions' share of the limits, the fastest the skills move.
        const SCALE: f64 = 0.8;
        let from = panda::Q_READY;
        let mut to = from;
        // A long move on every joint, so that each reaches its acceleration limit.
        for (j, q) in to.iter_mut().enumerate() {
            *q += if j % 2 == 0 { 0.8 } else { -0.5 };
        }
        for arm in ArmModel::ALL {
            let limits = arm.wire_limits(SCALE).expect("a scale in (0, 1]");
            let t = motion::joint_motion(from, to, &limits, CONTROL_CYCLE).expect("plans");
            let robot = arm.limits();
            // A robot that stands in for each missed command with the last one moved on at its
            // velocity (cruder than Control's constant acceleration); the commands after it
            // are on the path again.
            let mut worst = [0.0f64; DOF];
            for k in 2..t.q.len() - 1 {
                let mut seen = t.q.clone();
                seen[k] = std::array::from_fn(|j| 2.0 * t.q[k - 1][j] - t.q[k - 2][j]);
                let jerk = worst_jerk(&seen[k.saturating_sub(4)..(k + 4).min(seen.len())]);
                for j in 0..DOF {
                    worst[j] = worst[j].max(jerk[j]);
                }
            }
            for j in 0..DOF {
                assert!(
                    worst[j] <= robot[j].qddd,
                    "{arm} joint {}: {:.0} rad/s³ over {}",
                    j + 1,
                    worst[j],
                    robot[j].qddd
                );
            }
            // Without the cap the same move breaks the FR3's limit on such a miss.
            if arm == ArmModel::Fr3 {
                let plain = arm.motion_limits(0.5).expect("scale 0.5");
                let t = motion::joint_motion(from, to, &plain, CONTROL_CYCLE).expect("plans");
                let k = t.q.len() / 5;
                let mut seen = t.q.clone();
                seen[k] = std::array::from_fn(|j| 2.0 * t.q[k - 1][j] - t.q[k - 2][j]);
                let jerk = worst_jerk(&seen[k - 4..k + 4]);
                assert!(
                    (0..DOF).any(|j| jerk[j] > robot[j].qddd),
                    "the uncapped move survives: {jerk:?}"
                );
            }
        }
    }

    #[test]
    fn the_envelope_use_of_a_motion_towards_joint_4_s_stop() {
        let mut from = panda::Q_READY;
        from[3] = -2.6;
        let mut to = from;
        to[3] = -2.95;
        let fast = motion::MotionLimits::panda(1.0).expect("scale 1");
        let t = motion::joint_motion(from, to, &fast, CONTROL_CYCLE).expect("plans");
        // Near the stop the FR3 may move towards it only as fast as it can still brake.
        let used = ArmModel::Fr3.envelope_use(&t);
        assert!(used > 1.0, "{used}");
        assert_eq!(ArmModel::Panda.envelope_use(&t), 0.0);
        let slow = fast.slowed(used / 0.7);
        let t = motion::joint_motion(from, to, &slow, CONTROL_CYCLE).expect("plans");
        let used = ArmModel::Fr3.envelope_use(&t);
        assert!(used <= 0.75, "{used}");
    }
}
