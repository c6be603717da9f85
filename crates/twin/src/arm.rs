//! The arm the episode drives, and how the cell's robot follows it each step. In the twin the
//! cell's robot *is* the arm ([`SimArm`]). In the live cell the real arm moves and the cell's
//! robot mirrors its measured joints ([`Mirrored`]), so the twin keeps running in step as the
//! monitor: the hand's distance to the robot, the blocks and the recording come from it.

use crate::sim_arm::SimArm;
use crate::world::Cell;
use tandem_agents::robot::driver::{
    ArmMonitor, ArmStatus, DriverError, ExternalArm, Gripper, GripperState, GripperStatus,
    JointSample, JointStateSensor, JointTrajectory, JointTrajectoryClient, MotionAhead,
    MotionStatus, SpeedScaling, Stop,
};
use tandem_agents::robot::limits::LimitUse;

/// An arm as the episode runs it: the driver traits the behavior tree uses, and the cell's
/// side of each control cycle.
pub trait CellArm: tandem_agents::robot::driver::Arm {
    /// Before the physics step at `now`.
    fn drive(&mut self, cell: &mut Cell, now: f64);
    /// After the physics step.
    fn sense_cell(&mut self, cell: &Cell);
    /// How near its limits the cell's robot came.
    fn limit_use(&self) -> LimitUse;
    /// Cycles in which the cell's servo hit a torque limit.
    fn saturated_cycles(&self) -> u64;
    /// Why the cell's robot no longer stands for the arm, if it does not.
    fn monitor_fault(&self) -> Option<String> {
        None
    }
    /// The largest gap between the cell's joints and the arm's (rad), for a mirror.
    fn monitor_lag(&self) -> Option<f64> {
        None
    }
}

impl CellArm for SimArm {
    fn drive(&mut self, cell: &mut Cell, _now: f64) {
        self.servo(cell);
    }

    fn sense_cell(&mut self, cell: &Cell) {
        self.sense(cell);
    }

    fn limit_use(&self) -> LimitUse {
        SimArm::limit_use(self)
    }

    fn saturated_cycles(&self) -> u64 {
        self.saturated_cycles
    }
}

/// A real arm (or a stand-in) with the twin's arm mirroring it. Commands go to the real arm;
/// so does every question the behavior tree asks. The twin's arm servos to the measured joint
/// positions and velocities each cycle and repeats the hand's commands, so the twin's fingers
/// take the twin's brick as the real ones take the real brick.
pub struct Mirrored<'a> {
    real: &'a mut dyn ExternalArm,
    twin: SimArm,
    /// The largest joint gap between the twin and the measured arm so far (rad).
    pub max_lag_rad: f64,
}

impl<'a> Mirrored<'a> {
    pub fn new(real: &'a mut dyn ExternalArm, twin: SimArm) -> Mirrored<'a> {
        Mirrored {
            real,
            twin,
            max_lag_rad: 0.0,
        }
    }
}

impl JointStateSensor for Mirrored<'_> {
    fn joint_names(&self) -> &[String] {
        self.real.joint_names()
    }

    fn joint_state(&self) -> JointSample {
        self.real.joint_state()
    }
}

impl JointTrajectoryClient for Mirrored<'_> {
    fn follow(&mut self, trajectory: JointTrajectory) -> Result<(), DriverError> {
        self.real.follow(trajectory)
    }

    fn motion(&self) -> MotionStatus {
        self.real.motion()
    }
}

impl Gripper for Mirrored<'_> {
    fn move_gripper(&mut self, width: f64, speed: f64) -> Result<(), DriverError> {
        self.real.move_gripper(width, speed)?;
        // Invariant: the twin's hand takes every command the real one does (same ranges).
        self.twin.move_gripper(width, speed)
    }

    fn grasp(
        &mut self,
        width: f64,
        tolerance: f64,
        speed: f64,
        force: f64,
    ) -> Result<(), DriverError> {
        self.real.grasp(width, tolerance, speed, force)?;
        self.twin.grasp(width, tolerance, speed, force)
    }

    /// The real hand's state, held at `Moving` until the twin's fingers have done the same, and
    /// `Missed` when they closed on nothing while the real ones hold. A real hand may report a
    /// grasp done long before the twin's fingers close (a simulator's hand at once); lifting
    /// then would leave the twin's brick behind, and the twin would no longer mirror the cell.
    fn gripper(&self) -> GripperState {
        let (real, twin) = (self.real.gripper(), self.twin.gripper());
        let status = match (real.status, twin.status) {
            (GripperStatus::Moving, _) | (_, GripperStatus::Moving) => GripperStatus::Moving,
            (GripperStatus::Missed, _) | (_, GripperStatus::Missed) => GripperStatus::Missed,
            (real, _) => real,
        };
        GripperState {
            width: real.width,
            status,
        }
    }
}

impl Stop for Mirrored<'_> {
    fn stop(&mut self) {
        self.real.stop();
        self.twin.stop();
    }

    fn recover(&mut self) -> Result<(), DriverError> {
        self.real.recover()
    }
}

impl SpeedScaling for Mirrored<'_> {
    /// The real arm plays its motion at the scale; the twin follows its measured joints.
    fn set_speed_scale(&mut self, scale: f64) {
        self.real.set_speed_scale(scale);
    }

    fn speed_scale(&self) -> f64 {
        self.real.speed_scale()
    }

    /// What the real arm says of its motion: the speed that matters is the real arm's.
    fn motion_ahead(&self) -> Option<MotionAhead<'_>> {
        self.real.motion_ahead()
    }
}

impl ArmMonitor for Mirrored<'_> {
    fn status(&self) -> ArmStatus {
        self.real.status()
    }
}

impl CellArm for Mirrored<'_> {
    fn drive(&mut self, cell: &mut Cell, now: f64) {
        self.real.poll(now);
        let measured = self.real.joint_state();
        let twin = self.twin.joint_state();
        let lag = measured
            .q
            .iter()
            .zip(twin.q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        self.max_lag_rad = self.max_lag_rad.max(lag);
        self.twin.track(measured.q, measured.dq);
        self.twin.servo(cell);
    }

    fn sense_cell(&mut self, cell: &Cell) {
        self.twin.sense(cell);
    }

    fn limit_use(&self) -> LimitUse {
        self.twin.limit_use()
    }

    fn saturated_cycles(&self) -> u64 {
        self.twin.saturated_cycles
    }

    fn monitor_lag(&self) -> Option<f64> {
        Some(self.max_lag_rad)
    }

    fn monitor_fault(&self) -> Option<String> {
        match self.twin.status() {
            ArmStatus::Faulted(f) => Some(format!("the twin cannot follow the arm: {f}")),
            _ => None,
        }
    }
}
