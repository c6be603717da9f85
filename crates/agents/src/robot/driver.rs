//! The one way the behavior tree drives an arm: small traits, each sized to a capability, in
//! the manner of openrr's `arci`. `tandem_twin::sim_arm::SimArm` implements them on the
//! Rapier multibody; `FrankaArm` (cargo feature `franka`) on the real Panda.
//!
//! Every call returns at once. Motions run in the background (the physics step or the real
//! arm's 1 kHz loop) and are polled with [`JointTrajectoryClient::motion`] and
//! [`Gripper::gripper`], because the behavior tree ticks and must never block.

use std::fmt;

use crate::robot::panda::{self, DOF};

/// Why a driver refused or aborted something.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DriverError {
    #[error("trajectory rejected: {0}")]
    BadTrajectory(String),
    #[error("gripper command rejected: {0}")]
    BadGripperCommand(String),
    #[error("the arm is stopped after a fault: {0}")]
    Faulted(Fault),
    #[error("no connection to the robot: {0}")]
    Connection(String),
}

/// A fault that stopped the arm. Cleared only by [`Stop::recover`].
#[derive(Clone, Debug, PartialEq)]
pub enum Fault {
    /// The measured position left the commanded path by more than the driver tolerates.
    TrackingError { joint: usize, error_rad: f64 },
    /// A joint limit (position, velocity or torque) would have been exceeded.
    LimitExceeded {
        joint: usize,
        what: &'static str,
        value: f64,
        limit: f64,
    },
    /// The link to the robot broke or timed out.
    CommunicationLost(String),
    /// The robot reported an error of its own.
    Robot(String),
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Fault::TrackingError { joint, error_rad } => {
                write!(f, "joint {} is {error_rad:.4} rad off its path", joint + 1)
            }
            Fault::LimitExceeded {
                joint,
                what,
                value,
                limit,
            } => {
                write!(
                    f,
                    "joint {} {what} {value:.4} exceeds its limit {limit:.4}",
                    joint + 1
                )
            }
            Fault::CommunicationLost(why) => write!(f, "communication lost: {why}"),
            Fault::Robot(why) => write!(f, "robot error: {why}"),
        }
    }
}

/// Measured joint state: position (rad), velocity (rad/s) and torque (Nm).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointSample {
    pub q: [f64; DOF],
    pub dq: [f64; DOF],
    pub tau: [f64; DOF],
}

/// A joint-space trajectory sampled at a fixed period, the form a 1 kHz position loop consumes.
/// Sample `k` is the target at `k * dt` seconds after the start.
#[derive(Clone, Debug, PartialEq)]
pub struct JointTrajectory {
    pub dt: f64,
    pub q: Vec<[f64; DOF]>,
    pub dq: Vec<[f64; DOF]>,
}

impl JointTrajectory {
    /// A trajectory that holds `q` for one sample.
    pub fn hold(q: [f64; DOF], dt: f64) -> Self {
        JointTrajectory {
            dt,
            q: vec![q],
            dq: vec![[0.0; DOF]],
        }
    }

    pub fn duration(&self) -> f64 {
        self.q.len().saturating_sub(1) as f64 * self.dt
    }

    pub fn start(&self) -> Option<&[f64; DOF]> {
        self.q.first()
    }

    pub fn end(&self) -> Option<&[f64; DOF]> {
        self.q.last()
    }

    /// The target at time `t`, linearly interpolated; before the start and after the end it
    /// holds the first and last samples with zero velocity outside.
    pub fn sample(&self, t: f64) -> Option<([f64; DOF], [f64; DOF])> {
        let last = self.q.len().checked_sub(1)?;
        // NaN counts as before the start.
        if t.is_nan() || t <= 0.0 {
            return Some((self.q[0], if t == 0.0 { self.dq[0] } else { [0.0; DOF] }));
        }
        let x = t / self.dt;
        let k = x.floor() as usize;
        if k >= last {
            return Some((self.q[last], [0.0; DOF]));
        }
        let w = x - k as f64;
        let mut q = [0.0; DOF];
        let mut dq = [0.0; DOF];
        for j in 0..DOF {
            q[j] = self.q[k][j] + w * (self.q[k + 1][j] - self.q[k][j]);
            dq[j] = self.dq[k][j] + w * (self.dq[k + 1][j] - self.dq[k][j]);
        }
        Some((q, dq))
    }

    /// Checks the shape and the numbers: a positive period, matching lengths, finite values.
    pub fn check(&self) -> Result<(), DriverError> {
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(DriverError::BadTrajectory(format!("period {} s", self.dt)));
        }
        if self.q.is_empty() || self.q.len() != self.dq.len() {
            return Err(DriverError::BadTrajectory(format!(
                "{} positions and {} velocities",
                self.q.len(),
                self.dq.len()
            )));
        }
        for (k, (q, dq)) in self.q.iter().zip(&self.dq).enumerate() {
            if q.iter().chain(dq).any(|v| !v.is_finite()) {
                return Err(DriverError::BadTrajectory(format!(
                    "sample {k} is not finite"
                )));
            }
        }
        Ok(())
    }
}

/// Where the current or last motion stands.
#[derive(Clone, Debug, PartialEq)]
pub enum MotionStatus {
    /// Nothing commanded since the last motion ended.
    Idle,
    /// Following; `elapsed` of `duration` seconds done.
    Moving { elapsed: f64, duration: f64 },
    /// The last trajectory ended and the arm settled at its end.
    Done,
    /// The last motion was stopped by [`Stop::stop`].
    Stopped,
    /// The last motion failed.
    Failed(Fault),
}

/// What the gripper is doing.
#[derive(Clone, Debug, PartialEq)]
pub enum GripperStatus {
    Idle,
    Moving,
    /// The fingers reached the commanded width.
    Reached,
    /// The fingers stopped on an object and hold it with the commanded force.
    Holding,
    /// A grasp closed without meeting an object of the expected width.
    Missed,
}

#[derive(Clone, Debug, PartialEq)]
pub struct GripperState {
    /// Distance between the fingers, metres.
    pub width: f64,
    pub status: GripperStatus,
}

/// The arm's overall condition.
#[derive(Clone, Debug, PartialEq)]
pub enum ArmStatus {
    Ready,
    Moving,
    Stopped,
    Faulted(Fault),
}

impl ArmStatus {
    /// The status of an arm with this fault, if any, and this motion.
    pub fn of(fault: Option<&Fault>, motion: &MotionStatus) -> ArmStatus {
        match (fault, motion) {
            (Some(f), _) => ArmStatus::Faulted(f.clone()),
            (None, MotionStatus::Moving { .. }) => ArmStatus::Moving,
            (None, MotionStatus::Stopped) => ArmStatus::Stopped,
            _ => ArmStatus::Ready,
        }
    }
}

/// The joints by name, and their measured state.
pub trait JointStateSensor {
    fn joint_names(&self) -> &[String];
    fn joint_state(&self) -> JointSample;
}

/// Follows joint trajectories.
pub trait JointTrajectoryClient {
    /// Starts following `trajectory`, replacing any motion under way. Its first sample must be
    /// near the current position (the driver says how near), and it must stay within limits.
    fn follow(&mut self, trajectory: JointTrajectory) -> Result<(), DriverError>;
    fn motion(&self) -> MotionStatus;
}

/// A parallel gripper.
pub trait Gripper {
    /// Moves the fingers to `width` metres apart at `speed` m/s.
    fn move_gripper(&mut self, width: f64, speed: f64) -> Result<(), DriverError>;
    /// Closes on an object about `width` wide (within `tolerance`) and holds it with `force` N.
    fn grasp(
        &mut self,
        width: f64,
        tolerance: f64,
        speed: f64,
        force: f64,
    ) -> Result<(), DriverError>;
    fn gripper(&self) -> GripperState;
}

/// One command to the hand, as both arms take it. The ranges are the Franka Hand's
/// (`panda::FINGER_*`), so a command the real hand would refuse fails in the simulation too.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GripperCommand {
    /// Move the fingers to `width` metres apart at `speed` m/s.
    Move { width: f64, speed: f64 },
    /// Close on an object about `width` wide (within `tolerance`) and hold it with `force` N.
    Grasp {
        width: f64,
        tolerance: f64,
        speed: f64,
        force: f64,
    },
}

impl GripperCommand {
    /// The command itself if every argument is in the hand's range.
    ///
    /// # Errors
    /// [`DriverError::BadGripperCommand`] naming the first argument out of range: a width
    /// outside [0, 8 cm], a speed outside (0, 0.2 m/s], a negative or non-finite tolerance,
    /// or a force outside (0, 70 N].
    pub fn validate(self) -> Result<Self, DriverError> {
        let bad = |what: String| Err(DriverError::BadGripperCommand(what));
        let (width, speed) = match self {
            GripperCommand::Move { width, speed } | GripperCommand::Grasp { width, speed, .. } => {
                (width, speed)
            }
        };
        let max_width = 2.0 * panda::FINGER_TRAVEL;
        if !(0.0..=max_width).contains(&width) {
            return bad(format!("width {width} m is outside [0, {max_width}] m"));
        }
        if !(speed > 0.0 && speed <= panda::FINGER_SPEED) {
            return bad(format!(
                "speed {speed} m/s is outside (0, {}] m/s",
                panda::FINGER_SPEED
            ));
        }
        if let GripperCommand::Grasp {
            tolerance, force, ..
        } = self
        {
            if !(tolerance.is_finite() && tolerance >= 0.0) {
                return bad(format!(
                    "tolerance {tolerance} m must be finite and not negative"
                ));
            }
            if !(force > 0.0 && force <= panda::FINGER_FORCE) {
                return bad(format!(
                    "force {force} N is outside (0, {}] N",
                    panda::FINGER_FORCE
                ));
            }
        }
        Ok(self)
    }

    /// The width the command moves to or expects.
    pub fn width(&self) -> f64 {
        match *self {
            GripperCommand::Move { width, .. } | GripperCommand::Grasp { width, .. } => width,
        }
    }
}

/// Stopping and recovering.
pub trait Stop {
    /// Brings the arm to rest where it is, now.
    fn stop(&mut self);
    /// Clears a fault so that commands are taken again.
    fn recover(&mut self) -> Result<(), DriverError>;
}

/// Status and faults.
pub trait ArmMonitor {
    fn status(&self) -> ArmStatus;
}

/// Speed and separation monitoring's handle on an arm: the rate at which it plays its motions.
///
/// A scale `s` in [0, 1] plays the current and later trajectories at `s` times their planned
/// speed: positions stay on the planned path, velocities are `s` times the planned ones, and
/// `s = 0` holds the arm where it is on its path (a protective stop that resumes by itself when
/// the scale rises again). The caller bounds how fast `s` changes, so that the joints' extra
/// acceleration (`ds/dt` times the planned velocity) stays within the arm's limits.
pub trait SpeedScaling {
    fn set_speed_scale(&mut self, scale: f64);
    fn speed_scale(&self) -> f64;
    /// What the arm will do at scale 1, so that the monitor can bound the speed it will
    /// reach. `None` (the default) when the arm does not say: the monitor then assumes the
    /// fastest speed of any motion.
    fn motion_ahead(&self) -> Option<MotionAhead<'_>> {
        None
    }
}

/// What an arm will do from now on, as [`SpeedScaling::motion_ahead`] tells it.
#[derive(Clone, Copy, Debug)]
pub enum MotionAhead<'a> {
    /// Holding a fixed position: nothing is planned to move (a residual velocity is braked).
    Holding,
    /// Playing `trajectory`, at or after its sample `index`.
    Trajectory {
        trajectory: &'a JointTrajectory,
        index: usize,
        /// Changes with every trajectory the arm is given, so that a bound computed for one
        /// trajectory is never used for another.
        generation: u64,
    },
}

/// Everything the behavior tree and the safety monitor need of an arm.
pub trait Arm:
    JointStateSensor + JointTrajectoryClient + Gripper + Stop + ArmMonitor + SpeedScaling
{
}

impl<T: JointStateSensor + JointTrajectoryClient + Gripper + Stop + ArmMonitor + SpeedScaling> Arm
    for T
{
}

/// An arm outside the twin (the real Panda, or a stand-in for it), which the twin's cell
/// mirrors as a monitor.
pub trait ExternalArm: Arm {
    /// Called once per control cycle at `now` (seconds since the episode started), before the
    /// state is read. A driver whose state arrives on its own thread does nothing here.
    fn poll(&mut self, _now: f64) {}

    /// The Franka arm at the other end of the wire, if this is one: motions are then planned
    /// within what it takes over the wire ([`crate::robot::ArmModel::wire_limits`]). `None`
    /// for a stand-in that follows every trajectory as planned.
    fn wire_model(&self) -> Option<crate::robot::ArmModel> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gripper_commands_out_of_range_are_refused_by_name() {
        let ok = GripperCommand::Grasp {
            width: 0.03,
            tolerance: 0.01,
            speed: 0.05,
            force: 10.0,
        };
        assert_eq!(ok.validate().ok(), Some(ok));
        let refused = |c: GripperCommand, word: &str| match c.validate() {
            Err(DriverError::BadGripperCommand(m)) => assert!(m.contains(word), "{m}"),
            other => panic!("{c:?} gave {other:?}"),
        };
        refused(
            GripperCommand::Move {
                width: 0.09,
                speed: 0.1,
            },
            "width",
        );
        refused(
            GripperCommand::Move {
                width: f64::NAN,
                speed: 0.1,
            },
            "width",
        );
        refused(
            GripperCommand::Move {
                width: 0.02,
                speed: 0.0,
            },
            "speed",
        );
        refused(
            GripperCommand::Grasp {
                width: 0.02,
                tolerance: -1.0,
                speed: 0.1,
                force: 5.0,
            },
            "tolerance",
        );
        refused(
            GripperCommand::Grasp {
                width: 0.02,
                tolerance: 0.0,
                speed: 0.1,
                force: 80.0,
            },
            "force",
        );
    }

    #[test]
    fn sampling_interpolates_and_holds_the_ends() {
        let traj = JointTrajectory {
            dt: 0.5,
            q: vec![[0.0; DOF], [1.0; DOF]],
            dq: vec![[2.0; DOF], [2.0; DOF]],
        };
        assert_eq!(traj.duration(), 0.5);
        let (q, dq) = traj.sample(0.25).unwrap();
        assert!((q[3] - 0.5).abs() < 1e-12 && (dq[3] - 2.0).abs() < 1e-12);
        let (q, dq) = traj.sample(9.0).unwrap();
        assert_eq!((q[0], dq[0]), (1.0, 0.0));
        let (q, _) = traj.sample(-1.0).unwrap();
        assert_eq!(q[0], 0.0);
    }

    #[test]
    fn check_names_the_bad_sample() {
        let mut traj = JointTrajectory::hold([0.0; DOF], 0.001);
        traj.q.push([f64::NAN; DOF]);
        traj.dq.push([0.0; DOF]);
        let err = traj.check().unwrap_err().to_string();
        assert!(err.contains("sample 1"), "{err}");
    }
}
