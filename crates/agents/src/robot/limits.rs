//! How the Panda's joint limits are used: [`LimitUse`], the share of each limit each joint
//! used, whether measured on a planned trajectory ([`super::motion::limit_use`]) or noted cycle
//! by cycle on the simulated arm (`tandem_twin::sim_arm::SimArm`); [`limit_margin`], how far a
//! pose keeps from the position limits; and how far a new trajectory may start from where an
//! arm is ([`FRANKA_START_TOLERANCE`], [`SIM_START_TOLERANCE`]).

use std::fmt;

use super::panda::{self, DOF};

// How far (rad, on any joint) the first sample of a trajectory may lie from the measured
// position before `follow` refuses it. The skills plan every motion from the measured joints,
// so either bound only catches a trajectory planned from somewhere else. The two arms take up
// the offset differently, hence two values.

/// The real arm (`franka::FrankaArm`): its control thread blends the difference between the
/// trajectory's start and the last command out with a quintic over `BLEND_MIN` (0.1 s) or
/// more, `√(6 · offset / BLEND_ACCELERATION)` for larger offsets (0.17 s at this bound). The
/// blend rides on top of the trajectory, which is all that `follow`'s limit checks see, so the
/// bound keeps the commanded path close to the checked one and the blend short.
pub const FRANKA_START_TOLERANCE: f64 = 0.01;
/// The simulated arm (`tandem_twin::sim_arm::SimArm`) does not blend: the first sample becomes
/// the servo target on the next cycle and the PD servo takes the step as tracking error,
/// within its torque limits. The bound keeps that error well inside the `TRACKING_LIMIT`
/// (0.05 rad) at which the arm faults. The episode's numbers depend on it: keep it.
pub const SIM_START_TOLERANCE: f64 = 0.02;

/// A quantity whose limit a joint uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    Position,
    Velocity,
    Acceleration,
    Jerk,
    Torque,
}

impl Quantity {
    /// In the order [`LimitUse`] reports them.
    pub const ALL: [Quantity; 5] = [
        Quantity::Position,
        Quantity::Velocity,
        Quantity::Acceleration,
        Quantity::Jerk,
        Quantity::Torque,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Quantity::Position => "position",
            Quantity::Velocity => "velocity",
            Quantity::Acceleration => "acceleration",
            Quantity::Jerk => "jerk",
            Quantity::Torque => "torque",
        }
    }
}

/// How much of each limit each joint used, as a fraction of the limit: position as
/// `|q − centre| / half-range` (1 at either end of the range, 0 in the middle), velocity,
/// acceleration, jerk and torque as `|value| / limit`. A value above 1 is a violation.
///
/// [`super::motion::limit_use`] fills position to jerk from the finite differences of a sampled
/// trajectory (NaN for non-finite samples); a trajectory has no torque, which stays 0. The
/// simulated arm [`note`](LimitUse::note)s position, velocity and torque every cycle, keeping
/// each joint's largest; it measures no acceleration or jerk, which stay 0.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LimitUse {
    pub position: [f64; DOF],
    pub velocity: [f64; DOF],
    pub acceleration: [f64; DOF],
    pub jerk: [f64; DOF],
    pub torque: [f64; DOF],
}

/// The larger of two values, NaN if either is (`f64::max` would hide a NaN).
pub(crate) fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

fn max_of(v: &[f64; DOF]) -> f64 {
    v.iter().copied().fold(0.0, nan_max)
}

impl LimitUse {
    /// Every joint's use of `what`.
    pub fn of(&self, what: Quantity) -> &[f64; DOF] {
        match what {
            Quantity::Position => &self.position,
            Quantity::Velocity => &self.velocity,
            Quantity::Acceleration => &self.acceleration,
            Quantity::Jerk => &self.jerk,
            Quantity::Torque => &self.torque,
        }
    }

    fn of_mut(&mut self, what: Quantity) -> &mut [f64; DOF] {
        match what {
            Quantity::Position => &mut self.position,
            Quantity::Velocity => &mut self.velocity,
            Quantity::Acceleration => &mut self.acceleration,
            Quantity::Jerk => &mut self.jerk,
            Quantity::Torque => &mut self.torque,
        }
    }

    /// Keeps `value` as `joint`'s use of `what` if it is the largest so far. A NaN is never
    /// kept (it is not larger than anything): the running maxima stay finite.
    pub fn note(&mut self, what: Quantity, joint: usize, value: f64) {
        let slot = &mut self.of_mut(what)[joint];
        if value > *slot {
            *slot = value;
        }
    }

    pub fn max_position(&self) -> f64 {
        max_of(&self.position)
    }
    pub fn max_velocity(&self) -> f64 {
        max_of(&self.velocity)
    }
    pub fn max_acceleration(&self) -> f64 {
        max_of(&self.acceleration)
    }
    pub fn max_jerk(&self) -> f64 {
        max_of(&self.jerk)
    }
    pub fn max_torque(&self) -> f64 {
        max_of(&self.torque)
    }

    /// The largest use of any kind by any joint.
    pub fn max(&self) -> f64 {
        self.worst().2
    }

    /// The quantity (its [`Quantity::name`]), the joint (from 0) and the value of the largest
    /// use; a NaN wins, and of equal uses the first in [`Quantity::ALL`] and joint order.
    pub fn worst(&self) -> (&'static str, usize, f64) {
        let mut worst: (&'static str, usize, f64) = ("position", 0, 0.0);
        for what in Quantity::ALL {
            for (j, &v) in self.of(what).iter().enumerate() {
                if worst.2.is_nan() {
                    return worst;
                }
                if v.is_nan() || v > worst.2 {
                    worst = (what.name(), j, v);
                }
            }
        }
        worst
    }
}

impl fmt::Display for LimitUse {
    /// One line per quantity: the largest use and its joint (from 1), then all seven.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for what in Quantity::ALL {
            let values = self.of(what);
            let (j, v) = values.iter().copied().enumerate().fold((0, 0.0), |a, b| {
                if b.1 > a.1 || b.1.is_nan() { b } else { a }
            });
            write!(f, "{:>12} {v:6.3} (joint {})  [", what.name(), j + 1)?;
            for (i, x) in values.iter().enumerate() {
                let sep = if i == 0 { "" } else { " " };
                write!(f, "{sep}{x:.3}")?;
            }
            writeln!(f, "]")?;
        }
        Ok(())
    }
}

/// The smallest distance of any joint to its position limits (rad).
pub fn limit_margin(q: &[f64; DOF]) -> f64 {
    (0..DOF)
        .map(|j| {
            let l = &panda::LIMITS[j];
            (q[j] - l.q_min).min(l.q_max - q[j])
        })
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn notes_keep_each_joints_largest_and_skip_nan() {
        let mut used = LimitUse::default();
        used.note(Quantity::Velocity, 2, 0.4);
        used.note(Quantity::Velocity, 2, 0.3);
        used.note(Quantity::Velocity, 5, 0.2);
        used.note(Quantity::Torque, 0, f64::NAN);
        used.note(Quantity::Torque, 1, 0.4);
        assert_eq!(used.velocity, [0.0, 0.0, 0.4, 0.0, 0.0, 0.2, 0.0]);
        assert_eq!(used.max_velocity(), 0.4);
        assert_eq!(used.max_torque(), 0.4);
        // Equal uses: the first quantity wins.
        assert_eq!(used.worst(), ("velocity", 2, 0.4));
        assert_eq!(used.max(), 0.4);
        used.jerk[3] = f64::NAN;
        assert!(used.max().is_nan());
    }

    #[test]
    fn margin_is_the_nearest_limit() {
        let mut q = panda::Q_READY;
        // Joint 4 ends at -0.0698 rad; every other joint of the ready pose is farther in.
        q[3] = -0.1;
        assert!((limit_margin(&q) - 0.0302).abs() < 1e-12);
    }
}
