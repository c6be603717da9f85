//! The simulated Panda: the driver traits on the Rapier multibody of [`crate::world::Cell`].
//!
//! Each 1 kHz cycle, [`SimArm::servo`] samples the active trajectory and sets every joint
//! motor to a force-based PD towards it, saturating at the joint's torque limit less the
//! gravity torque (the robot's bodies are gravity-compensated, as the real arm's controller
//! compensates gravity, and the model's gravity torque is added back in the reported `tau`).
//! [`SimArm::sense`] then reads the joints back, checks the limits and raises faults.

use crate::world::Cell;
use crate::world::robot::JointSlot;
use rapier3d::prelude::{RigidBodyHandle, Vector as Vec3};
use tandem_agents::robot::driver::{
    ArmMonitor, ArmStatus, DriverError, Fault, Gripper, GripperCommand, GripperState,
    GripperStatus, JointSample, JointStateSensor, JointTrajectory, JointTrajectoryClient,
    MotionAhead, MotionStatus, SpeedScaling, Stop,
};
use tandem_agents::robot::limits::{LimitUse, Quantity, SIM_START_TOLERANCE};
use tandem_agents::robot::panda::{self, DOF, LIMITS};

/// Per-joint servo gains: stiffness (Nm/rad) and damping (Nm s/rad). Chosen so that the
/// tracking error of a half-speed move stays well under a milliradian, while the servo's
/// demand stays far below the torque limits (measured in `tandem bench twin`).
pub const KP: [f64; DOF] = [3000.0, 3000.0, 3000.0, 3000.0, 600.0, 600.0, 300.0];
pub const KD: [f64; DOF] = [80.0, 80.0, 60.0, 60.0, 12.0, 10.0, 5.0];
/// Finger servo: N/m and N s/m.
const FINGER_KP: f64 = 3000.0;
const FINGER_KD: f64 = 30.0;
/// Tracking error that faults the arm (the real arm's reflex is of this order).
pub const TRACKING_LIMIT: f64 = 0.05;
/// A motion is done when the trajectory ended and every joint is this close and this slow.
const SETTLE_POSITION: f64 = 2e-3;
const SETTLE_VELOCITY: f64 = 2e-2;
/// The finger is stalled on an object when it moves slower than this (m/s).
const FINGER_STALL: f64 = 2e-3;

/// The simulated arm and hand.
pub struct SimArm {
    names: Vec<String>,
    joints: [JointSlot; DOF],
    fingers: [JointSlot; 2],
    state: JointSample,
    /// Servo target of the last cycle.
    target: ([f64; DOF], [f64; DOF]),
    trajectory: Option<(JointTrajectory, f64)>,
    motion: MotionStatus,
    fault: Option<Fault>,
    gripper_mode: GripperCommand,
    /// The fingers' own commanded half-width, ramped at the commanded speed.
    finger_target: f64,
    gripper: GripperState,
    /// The largest use of each joint's position, velocity and torque limits so far.
    limit_use: LimitUse,
    /// The body of each arm link 1..=7 (joint j turns about link j+1's z).
    joint_bodies: [RigidBodyHandle; DOF],
    /// Every robot body with the number of arm joints that move it.
    weights: Vec<(RigidBodyHandle, usize)>,
    /// Gravity torques at the last sensed state.
    gravity: [f64; DOF],
    /// Cycles in which a joint's servo demand hit its torque limit.
    pub saturated_cycles: u64,
    /// The speed and separation monitor's scale on the trajectory's speed.
    scale: f64,
    /// Counts the trajectories followed (see [`MotionAhead::Trajectory`]).
    generation: u64,
    /// Servoing to measured states ([`SimArm::track`]): what comes next is not known here.
    tracking: bool,
}

impl SimArm {
    /// Takes the arm of `cell`, puts it at `q0` at rest with the hand open.
    pub fn new(cell: &mut Cell, q0: [f64; DOF]) -> Result<SimArm, DriverError> {
        let names = panda::joint_names().to_vec();
        let slot = |name: &str| {
            cell.robot
                .joint(name)
                .map_err(|e| DriverError::Connection(e.to_string()))
        };
        let mut joints = Vec::with_capacity(DOF);
        for n in &names {
            joints.push(slot(n)?);
        }
        let joints: [JointSlot; DOF] = joints
            .try_into()
            .map_err(|_| DriverError::Connection("the arm does not have 7 joints".into()))?;
        let fingers = [slot("panda_finger_joint1")?, slot("panda_finger_joint2")?];
        let open = panda::FINGER_TRAVEL;
        let mut start: Vec<(JointSlot, f64)> = joints.iter().copied().zip(q0).collect();
        start.extend(fingers.iter().map(|f| (*f, open)));
        cell.robot.set_positions(&mut cell.physics, &start);
        let mut joint_bodies = Vec::with_capacity(DOF);
        for i in 1..=DOF {
            joint_bodies.push(
                cell.robot
                    .link(&format!("panda_link{i}"))
                    .map_err(|e| DriverError::Connection(e.to_string()))?,
            );
        }
        let joint_bodies: [RigidBodyHandle; DOF] = joint_bodies
            .try_into()
            .map_err(|_| DriverError::Connection("the arm does not have 7 links".into()))?;
        let weights = cell
            .robot
            .links()
            .filter_map(|(name, h)| Some((h, link_order(name)?)))
            .collect();
        let mut arm = SimArm {
            names,
            joints,
            fingers,
            state: JointSample::default(),
            target: (q0, [0.0; DOF]),
            trajectory: None,
            motion: MotionStatus::Idle,
            fault: None,
            gripper_mode: GripperCommand::Move {
                width: 2.0 * open,
                speed: panda::FINGER_SPEED,
            },
            finger_target: open,
            gripper: GripperState {
                width: 2.0 * open,
                status: GripperStatus::Idle,
            },
            limit_use: LimitUse::default(),
            joint_bodies,
            weights,
            gravity: [0.0; DOF],
            saturated_cycles: 0,
            scale: 1.0,
            generation: 0,
            tracking: false,
        };
        arm.sense(cell);
        Ok(arm)
    }

    pub fn limit_use(&self) -> LimitUse {
        self.limit_use
    }

    /// Servos to `(q, dq)` from the next cycle on, dropping any trajectory: the twin's arm
    /// mirroring a measured one. A fault stays (the twin could not follow).
    pub fn track(&mut self, q: [f64; DOF], dq: [f64; DOF]) {
        if self.fault.is_none() {
            self.trajectory = None;
            self.tracking = true;
            self.target = (q, dq);
        }
    }

    /// The servo target of the current cycle (position and velocity).
    pub fn target(&self) -> &([f64; DOF], [f64; DOF]) {
        &self.target
    }

    /// One control cycle before the physics step: advance the trajectory by `dt` and drive the
    /// motors towards its sample.
    pub fn servo(&mut self, cell: &mut Cell) {
        let dt = cell.dt;
        if self.fault.is_none()
            && let Some((traj, t)) = &mut self.trajectory
        {
            *t += dt * self.scale;
            if let Some((q, dq)) = traj.sample(*t) {
                self.target = (q, dq.map(|v| v * self.scale));
            }
            if *t < traj.duration() {
                self.motion = MotionStatus::Moving {
                    elapsed: *t,
                    duration: traj.duration(),
                };
            }
        }
        // The state has not changed since `sense`, nor has its gravity torque.
        let gravity = self.gravity;
        let (q_t, dq_t) = self.target;
        for j in 0..DOF {
            let headroom = (LIMITS[j].tau - gravity[j].abs()).max(0.0);
            cell.robot.drive(
                self.joints[j],
                &mut cell.physics,
                (q_t[j], dq_t[j]),
                (KP[j], KD[j]),
                headroom,
            );
        }
        self.servo_gripper(cell, dt);
        self.weld_grasp(cell);
    }

    /// Keeps the cell's grasp weld in step with the gripper: engaged while a grasp holds and
    /// both pads touch the block, released as soon as the hand opens or the grasp is lost.
    fn weld_grasp(&mut self, cell: &mut Cell) {
        let grasping = matches!(self.gripper_mode, GripperCommand::Grasp { .. })
            && self.gripper.status == GripperStatus::Holding;
        if !grasping {
            cell.release_from_hand();
        } else if cell.attached().is_none()
            && let Some(block) = cell.block_between_fingers()
        {
            cell.attach_to_hand(block);
        }
    }

    fn servo_gripper(&mut self, cell: &mut Cell, dt: f64) {
        let (goal, speed, force) = match self.gripper_mode {
            GripperCommand::Move { width, speed } => (width / 2.0, speed, panda::FINGER_FORCE),
            // Aim inside the object so the servo presses with the commanded force.
            GripperCommand::Grasp {
                width,
                tolerance,
                speed,
                force,
            } => (((width - tolerance) / 2.0 - 0.002).max(0.0), speed, force),
        };
        let step = speed / 2.0 * dt;
        self.finger_target += (goal - self.finger_target).clamp(-step, step);
        for f in self.fingers {
            cell.robot.drive(
                f,
                &mut cell.physics,
                (self.finger_target, 0.0),
                (FINGER_KP, FINGER_KD),
                force,
            );
        }
    }

    /// The torque each joint needs to hold the arm against gravity, from the bodies' masses
    /// and centres of mass in the physics (the same Gaz et al. inertials as the URDF).
    fn gravity_torques(&self, cell: &Cell) -> [f64; DOF] {
        let g = cell.physics.gravity;
        let mut tau = [0.0; DOF];
        let bodies = &cell.physics.bodies;
        // Joint j turns link j+1 and everything after it; the axis is link j+1's z.
        let axes: [Option<(Vec3, Vec3)>; DOF] = std::array::from_fn(|j| {
            let p = bodies.get(self.joint_bodies[j])?.position();
            Some((p.translation, p.rotation * Vec3::Z))
        });
        for &(handle, moved_by) in &self.weights {
            let Some(rb) = bodies.get(handle) else {
                continue;
            };
            let weight = g * rb.mass();
            let com = rb.center_of_mass();
            for (j, axis) in axes.iter().enumerate().take(moved_by) {
                if let Some((origin, z)) = axis {
                    tau[j] -= z.dot((com - *origin).cross(weight)) as f64;
                }
            }
        }
        tau
    }

    /// After the physics step: read the joints, check limits, settle or fault the motion.
    pub fn sense(&mut self, cell: &Cell) {
        let gravity = self.gravity_torques(cell);
        self.gravity = gravity;
        for j in 0..DOF {
            let (q, dq) = cell.robot.read(self.joints[j], &cell.physics);
            let demand = KP[j] * (self.target.0[j] - q) + KD[j] * (self.target.1[j] - dq);
            let headroom = (LIMITS[j].tau - gravity[j].abs()).max(0.0);
            if demand.abs() >= headroom {
                self.saturated_cycles += 1;
            }
            self.state.q[j] = q;
            self.state.dq[j] = dq;
            self.state.tau[j] = demand.clamp(-headroom, headroom) + gravity[j];
            let l = &LIMITS[j];
            let half = (l.q_max - l.q_min) / 2.0;
            let mid = (l.q_max + l.q_min) / 2.0;
            let used = &mut self.limit_use;
            used.note(Quantity::Position, j, (q - mid).abs() / half);
            used.note(Quantity::Velocity, j, dq.abs() / l.qd);
            used.note(Quantity::Torque, j, self.state.tau[j].abs() / l.tau);
            let error = (self.target.0[j] - q).abs();
            if self.fault.is_none() && error > TRACKING_LIMIT {
                self.raise(Fault::TrackingError {
                    joint: j,
                    error_rad: error,
                });
            }
            if self.fault.is_none() && dq.abs() > l.qd {
                self.raise(Fault::LimitExceeded {
                    joint: j,
                    what: "velocity",
                    value: dq,
                    limit: l.qd,
                });
            }
        }
        self.sense_gripper(cell);
        if let Some((traj, t)) = &self.trajectory
            && *t >= traj.duration()
        {
            let settled = (0..DOF).all(|j| {
                (self.state.q[j] - self.target.0[j]).abs() < SETTLE_POSITION
                    && self.state.dq[j].abs() < SETTLE_VELOCITY
            });
            if settled {
                self.trajectory = None;
                self.motion = MotionStatus::Done;
            }
        }
    }

    fn sense_gripper(&mut self, cell: &Cell) {
        let read: Vec<(f64, f64)> = self
            .fingers
            .iter()
            .map(|f| cell.robot.read(*f, &cell.physics))
            .collect();
        let width = read.iter().map(|r| r.0).sum::<f64>();
        let speed = read.iter().map(|r| r.1.abs()).fold(0.0, f64::max);
        self.gripper.width = width;
        let ramp_done = match self.gripper_mode {
            GripperCommand::Move { width: w, .. } => (self.finger_target - w / 2.0).abs() < 1e-9,
            GripperCommand::Grasp { .. } => true,
        };
        self.gripper.status = match (&self.gripper.status, &self.gripper_mode) {
            (GripperStatus::Moving, GripperCommand::Move { width: w, .. }) => {
                if ramp_done && (width - w).abs() < 1e-3 && speed < FINGER_STALL {
                    GripperStatus::Reached
                } else {
                    GripperStatus::Moving
                }
            }
            (
                status @ (GripperStatus::Moving | GripperStatus::Holding),
                GripperCommand::Grasp {
                    width: w,
                    tolerance,
                    ..
                },
            ) => {
                if width < w - tolerance {
                    // Closed past the object: nothing (or no longer anything) between the
                    // fingers.
                    GripperStatus::Missed
                } else if width <= w + tolerance
                    && (speed < FINGER_STALL || *status == GripperStatus::Holding)
                {
                    // Once the fingers stalled on the object they hold it while the width
                    // stays within the tolerance, even as the pads creep into it.
                    GripperStatus::Holding
                } else {
                    GripperStatus::Moving
                }
            }
            (s, _) => s.clone(),
        };
    }

    fn raise(&mut self, fault: Fault) {
        // Hold where the arm is now.
        self.target = (self.state.q, [0.0; DOF]);
        self.trajectory = None;
        self.motion = MotionStatus::Failed(fault.clone());
        self.fault = Some(fault);
    }
}

/// Which arm joints move a link: `panda_link{i}` is moved by joints 1..=i; the hand and the
/// fingers by all seven.
fn link_order(name: &str) -> Option<usize> {
    if let Some(i) = name.strip_prefix("panda_link") {
        return i.parse::<usize>().ok().map(|i| i.min(DOF));
    }
    (name.starts_with("panda_hand") || name.contains("finger")).then_some(DOF)
}

impl SpeedScaling for SimArm {
    fn set_speed_scale(&mut self, scale: f64) {
        self.scale = scale.clamp(0.0, 1.0);
    }

    fn speed_scale(&self) -> f64 {
        self.scale
    }

    fn motion_ahead(&self) -> Option<MotionAhead<'_>> {
        if self.tracking {
            return None;
        }
        let Some((trajectory, t)) = self.trajectory.as_ref() else {
            return Some(MotionAhead::Holding);
        };
        let last = trajectory.q.len().saturating_sub(1);
        let index = ((t / trajectory.dt).floor().max(0.0) as usize).min(last);
        Some(MotionAhead::Trajectory {
            trajectory,
            index,
            generation: self.generation,
        })
    }
}

impl JointStateSensor for SimArm {
    fn joint_names(&self) -> &[String] {
        &self.names
    }

    fn joint_state(&self) -> JointSample {
        self.state
    }
}

impl JointTrajectoryClient for SimArm {
    fn follow(&mut self, trajectory: JointTrajectory) -> Result<(), DriverError> {
        if let Some(f) = &self.fault {
            return Err(DriverError::Faulted(f.clone()));
        }
        trajectory.check()?;
        let first = trajectory.q[0];
        for j in 0..DOF {
            let l = &LIMITS[j];
            if let Some(bad) = trajectory
                .q
                .iter()
                .map(|q| q[j])
                .find(|q| *q < l.q_min || *q > l.q_max)
            {
                return Err(DriverError::BadTrajectory(format!(
                    "joint {} goes to {bad:.4} rad, outside [{}, {}]",
                    j + 1,
                    l.q_min,
                    l.q_max
                )));
            }
            let off = (first[j] - self.state.q[j]).abs();
            if off > SIM_START_TOLERANCE {
                return Err(DriverError::BadTrajectory(format!(
                    "it starts {off:.4} rad from joint {}'s position",
                    j + 1
                )));
            }
        }
        let duration = trajectory.duration();
        self.trajectory = Some((trajectory, 0.0));
        self.generation += 1;
        self.tracking = false;
        self.motion = MotionStatus::Moving {
            elapsed: 0.0,
            duration,
        };
        Ok(())
    }

    fn motion(&self) -> MotionStatus {
        self.motion.clone()
    }
}

impl Gripper for SimArm {
    fn move_gripper(&mut self, width: f64, speed: f64) -> Result<(), DriverError> {
        self.gripper_mode = GripperCommand::Move { width, speed }.validate()?;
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
        self.gripper_mode = GripperCommand::Grasp {
            width,
            tolerance,
            speed,
            force,
        }
        .validate()?;
        self.gripper.status = GripperStatus::Moving;
        Ok(())
    }

    fn gripper(&self) -> GripperState {
        self.gripper.clone()
    }
}

impl Stop for SimArm {
    fn stop(&mut self) {
        // Hold the current measured position; the servo brakes the residual velocity.
        self.target = (self.state.q, [0.0; DOF]);
        if self.trajectory.take().is_some() {
            self.motion = MotionStatus::Stopped;
        }
    }

    fn recover(&mut self) -> Result<(), DriverError> {
        self.fault = None;
        self.target = (self.state.q, [0.0; DOF]);
        if matches!(self.motion, MotionStatus::Failed(_)) {
            self.motion = MotionStatus::Idle;
        }
        Ok(())
    }
}

impl ArmMonitor for SimArm {
    fn status(&self) -> ArmStatus {
        ArmStatus::of(self.fault.as_ref(), &self.motion)
    }
}
