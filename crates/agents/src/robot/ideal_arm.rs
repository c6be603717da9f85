//! A stand-in for a real arm: it follows every trajectory exactly and its hand reaches every
//! commanded width, with no dynamics. It runs the live cell's code path (the twin mirroring an
//! [`ExternalArm`]) without hardware, and a fault or a lost connection can be scheduled on it
//! to check what the cell does then.

use crate::robot::driver::{
    ArmMonitor, ArmStatus, DriverError, ExternalArm, Fault, Gripper, GripperCommand, GripperState,
    GripperStatus, JointSample, JointStateSensor, JointTrajectory, JointTrajectoryClient,
    MotionStatus, SpeedScaling, Stop,
};
use crate::robot::panda::{self, DOF};

pub struct IdealArm {
    names: Vec<String>,
    state: JointSample,
    /// The trajectory under way and how far along it the arm is (s of planned time).
    trajectory: Option<(JointTrajectory, f64)>,
    /// The speed and separation monitor's scale on the trajectory's speed.
    scale: f64,
    motion: MotionStatus,
    gripper: GripperState,
    command: Option<GripperCommand>,
    now: f64,
    fault: Option<Fault>,
    /// A fault to raise at this time.
    scheduled: Option<(f64, Fault)>,
}

impl IdealArm {
    pub fn new(q0: [f64; DOF]) -> IdealArm {
        IdealArm {
            names: panda::joint_names().to_vec(),
            state: JointSample {
                q: q0,
                ..JointSample::default()
            },
            trajectory: None,
            scale: 1.0,
            motion: MotionStatus::Idle,
            gripper: GripperState {
                width: 2.0 * panda::FINGER_TRAVEL,
                status: GripperStatus::Idle,
            },
            command: None,
            now: 0.0,
            fault: None,
            scheduled: None,
        }
    }

    /// Raises `fault` at `time` (seconds), as the real arm would on a reflex or a lost link.
    pub fn fail_at(mut self, time: f64, fault: Fault) -> IdealArm {
        self.scheduled = Some((time, fault));
        self
    }
}

impl JointStateSensor for IdealArm {
    fn joint_names(&self) -> &[String] {
        &self.names
    }

    fn joint_state(&self) -> JointSample {
        self.state
    }
}

impl JointTrajectoryClient for IdealArm {
    fn follow(&mut self, trajectory: JointTrajectory) -> Result<(), DriverError> {
        if let Some(f) = &self.fault {
            return Err(DriverError::Faulted(f.clone()));
        }
        trajectory.check()?;
        self.motion = MotionStatus::Moving {
            elapsed: 0.0,
            duration: trajectory.duration(),
        };
        self.trajectory = Some((trajectory, 0.0));
        Ok(())
    }

    fn motion(&self) -> MotionStatus {
        self.motion.clone()
    }
}

impl Gripper for IdealArm {
    fn move_gripper(&mut self, width: f64, speed: f64) -> Result<(), DriverError> {
        self.command = Some(GripperCommand::Move { width, speed }.validate()?);
        self.gripper.status = GripperStatus::Moving;
        Ok(())
    }

    fn grasp(
        &mut self,
        width: f64,
        tolerance: f64,
        speed: f64,
        force: f64,
    ) -> Result<(), DriverError> {
        self.command = Some(
            GripperCommand::Grasp {
                width,
                tolerance,
                speed,
                force,
            }
            .validate()?,
        );
        self.gripper.status = GripperStatus::Moving;
        Ok(())
    }

    fn gripper(&self) -> GripperState {
        self.gripper.clone()
    }
}

impl Stop for IdealArm {
    fn stop(&mut self) {
        self.state.dq = [0.0; DOF];
        if self.trajectory.take().is_some() {
            self.motion = MotionStatus::Stopped;
        }
    }

    fn recover(&mut self) -> Result<(), DriverError> {
        self.fault = None;
        Ok(())
    }
}

impl SpeedScaling for IdealArm {
    fn set_speed_scale(&mut self, scale: f64) {
        self.scale = scale.clamp(0.0, 1.0);
    }

    fn speed_scale(&self) -> f64 {
        self.scale
    }
}

impl ArmMonitor for IdealArm {
    fn status(&self) -> ArmStatus {
        ArmStatus::of(self.fault.as_ref(), &self.motion)
    }
}

impl ExternalArm for IdealArm {
    fn poll(&mut self, now: f64) {
        let dt = (now - self.now).max(0.0);
        self.now = now;
        if let Some((at, _)) = &self.scheduled
            && now >= *at
            && let Some((_, fault)) = self.scheduled.take()
        {
            self.trajectory = None;
            self.state.dq = [0.0; DOF];
            self.motion = MotionStatus::Failed(fault.clone());
            self.fault = Some(fault);
        }
        if self.fault.is_none()
            && let Some((trajectory, along)) = &mut self.trajectory
        {
            *along += dt * self.scale;
            let t = *along;
            if let Some((q, dq)) = trajectory.sample(t) {
                self.state.q = q;
                self.state.dq = dq.map(|v| v * self.scale);
            }
            if t >= trajectory.duration() {
                self.trajectory = None;
                self.state.dq = [0.0; DOF];
                self.motion = MotionStatus::Done;
            } else {
                self.motion = MotionStatus::Moving {
                    elapsed: t,
                    duration: trajectory.duration(),
                };
            }
        }
        // The hand: at most its commanded speed towards the commanded (or the object's) width.
        if let Some(command) = self.command {
            let (target, speed) = match command {
                GripperCommand::Move { width, speed } => (width, speed),
                GripperCommand::Grasp { width, speed, .. } => (width, speed),
            };
            let step = speed * dt;
            let w = self.gripper.width;
            self.gripper.width = if (target - w).abs() <= step {
                target
            } else {
                w + step * (target - w).signum()
            };
            if self.gripper.width == target {
                self.gripper.status = match command {
                    GripperCommand::Move { .. } => GripperStatus::Reached,
                    GripperCommand::Grasp { .. } => GripperStatus::Holding,
                };
            }
        }
    }
}
