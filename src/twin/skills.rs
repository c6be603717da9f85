//! The robot's skills: what the behavior tree's leaves do, on any [`Arm`].
//!
//! The tree ([`crate::bt`]) is memoryless: it walks from the top on every tick, so each skill
//! answers `Success` at once when its effect already holds. The skills keep one piece of
//! memory, how far the current task got ([`Stage`]), and check it against what they see: a
//! block that slips out of the hand sends the task back to picking.
//!
//! Skills see the cell only through a [`Scene`], the twin's stand-in for the real cell's
//! fiducial markers, and move the robot only through the driver traits.

use std::collections::VecDeque;

use k::nalgebra as na;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::bt::{Action, Blackboard, Condition, LeafStatus, Skills};
use crate::robot::driver::{Arm, GripperStatus, MotionStatus};
use crate::robot::kinematics::{self, IkOptions, Pose};
use crate::robot::motion::{self, MotionLimits};
use crate::robot::panda::{self, DOF};
use crate::task::{Block, BlockShape, TaskIdx};
use crate::world::goal_error;

use super::observer::Work;

/// What the skills can see of the cell at one tick.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// Bottom-centre pose of each block (table frame) and whether it is at rest.
    pub blocks: Vec<(Pose, bool)>,
    /// Whether the robot may enter the assembly area now.
    pub area_free: bool,
}

/// Tunables of the skills.
#[derive(Clone, Debug)]
pub struct SkillConfig {
    /// Fraction of the Panda's velocity, acceleration and jerk limits that motions use.
    pub speed_scale: f64,
    /// Height of the TCP above a grasp pose for the approach and retreat.
    pub approach: f64,
    /// TCP height above the table from which the robot descends into the assembly area to
    /// place, and to which it retreats: above the area, so that the phases are seen.
    pub above_area: f64,
    /// Grasp force, N.
    pub grasp_force: f64,
    /// Width tolerance of a grasp, m.
    pub grasp_tolerance: f64,
    pub home: [f64; DOF],
    /// Where the robot waits while the human is near: raised and turned to its own side (+y),
    /// TCP at about (0.25, 0.39, 0.48) m, some 0.7 m from the shared storage and the wall. The
    /// worker comes from -y, so this is away from the hand.
    pub safe: [f64; DOF],
    /// A block within these of its goal is placed (the 5 mm and 5°).
    pub goal_distance: f64,
    pub goal_angle: f64,
    /// How long a placed block may take to come to rest before it is judged.
    pub settle_time: f64,
}

impl Default for SkillConfig {
    fn default() -> Self {
        SkillConfig {
            speed_scale: 0.5,
            approach: 0.08,
            above_area: 0.16,
            grasp_force: 10.0,
            grasp_tolerance: 0.012,
            home: panda::Q_READY,
            safe: [1.0, -0.3, 0.0, -2.0, 0.0, 1.7, std::f64::consts::FRAC_PI_4],
            goal_distance: 0.005,
            goal_angle: 5f64.to_radians(),
            settle_time: 1.0,
        }
    }
}

/// How far the current task got.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Stage {
    Holding,
    Above,
    Placed,
    Retreated,
}

/// One motion or gripper step of a skill.
#[derive(Clone, Debug)]
enum Step {
    Joint([f64; DOF]),
    Line(Pose),
    Open(f64),
    Grasp(f64),
    Wait(f64),
}

/// Counters the episode reports.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SkillStats {
    pub grasp_retries: u32,
    pub place_retries: u32,
    pub planning_failures: u32,
}

/// Why a skill could not plan a step.
#[derive(Debug, thiserror::Error)]
pub enum SkillError {
    #[error("no inverse kinematics for {0}")]
    Ik(String),
    #[error(transparent)]
    Motion(#[from] motion::MotionError),
    #[error("block `{0}` is not in the cell")]
    UnknownBlock(String),
}

/// The skills of the robot on arm `A`.
pub struct RobotSkills<A: Arm> {
    pub arm: A,
    kin: kinematics::Arm,
    blocks: Vec<Block>,
    pub scene: Scene,
    config: SkillConfig,
    limits: MotionLimits,
    /// The limits of the first motions after an evasion (see [`RESUME_SPEED`]).
    slow_limits: MotionLimits,
    /// An evasion ran and the script it cut into has not finished since.
    resume_slow: bool,
    /// The limits of evasions (see [`EVADE_SPEED`]).
    evade_limits: MotionLimits,
    dt: f64,
    rng: ChaCha8Rng,
    ik: IkOptions,
    /// The skill running its steps, and the steps left.
    script: Option<(Action, VecDeque<Step>)>,
    /// Whether the current step was sent to the arm.
    issued: bool,
    waited: f64,
    progress: Option<(TaskIdx, Stage)>,
    /// The task the robot has taken up and not finished: what the observer attributes the
    /// TCP's zone changes to.
    pub working: Option<TaskIdx>,
    pub stats: SkillStats,
    settle: f64,
    /// The skills' clock (s), advanced by [`RobotSkills::advance_clock`] every control cycle.
    clock: f64,
    /// No new plan before this time, after a planning failure.
    replan_at: f64,
}

impl<A: Arm> RobotSkills<A> {
    pub fn new(arm: A, blocks: Vec<Block>, config: SkillConfig, dt: f64, seed: u64) -> Self {
        // Invariant: 0.5 is a valid scale; other scales come from the config and are checked.
        let limits = MotionLimits::panda(config.speed_scale.clamp(0.05, 1.0))
            .expect("a scale within (0, 1]");
        let slow_limits = MotionLimits::panda((config.speed_scale * RESUME_SPEED).clamp(0.05, 1.0))
            .expect("a scale within (0, 1]");
        RobotSkills {
            arm,
            kin: kinematics::Arm::panda(),
            blocks,
            scene: Scene::default(),
            config,
            limits,
            slow_limits,
            resume_slow: false,
            evade_limits: MotionLimits::panda(EVADE_SPEED).expect("a scale within (0, 1]"),
            dt,
            rng: ChaCha8Rng::seed_from_u64(seed),
            ik: IkOptions {
                attempts: 20,
                ..IkOptions::default()
            },
            script: None,
            issued: false,
            waited: 0.0,
            progress: None,
            working: None,
            stats: SkillStats::default(),
            settle: 0.0,
            clock: 0.0,
            replan_at: 0.0,
        }
    }

    /// One control cycle has passed.
    pub fn advance_clock(&mut self, dt: f64) {
        self.clock += dt;
    }

    pub fn progress(&self) -> Option<(TaskIdx, Stage)> {
        self.progress
    }

    /// What the robot is doing, for the observer.
    pub fn work(&self) -> Option<Work> {
        let task = self.working?;
        let stage = self.progress.filter(|(t, _)| *t == task).map(|(_, s)| s);
        Some(Work {
            task,
            loaded: matches!(stage, Some(Stage::Holding | Stage::Above)),
            released: matches!(stage, Some(Stage::Placed | Stage::Retreated)),
        })
    }

    /// The TCP pose of the measured joint positions.
    pub fn tcp(&mut self) -> Pose {
        let q = self.arm.joint_state().q;
        self.kin
            .fk_unchecked(&q)
            .map(|p| p.tcp)
            .unwrap_or_else(|_| Pose::identity())
    }

    fn block_index(&self, id: &str) -> Result<usize, SkillError> {
        self.blocks
            .iter()
            .position(|b| b.id == id)
            .ok_or_else(|| SkillError::UnknownBlock(id.to_string()))
    }

    fn holding(&self) -> bool {
        self.arm.gripper().status == GripperStatus::Holding
    }

    /// Whether `block` is between the fingers, as the camera sees it: within 3 cm of the TCP.
    fn in_hand(&mut self, block: usize) -> bool {
        let tcp = self.tcp().translation.vector;
        self.scene
            .blocks
            .get(block)
            .is_some_and(|(pose, _)| (pose.translation.vector - tcp).norm() < 0.03)
    }

    /// The stage of `task`, dropped back when what it claims no longer holds.
    fn stage_of(&mut self, task: TaskIdx) -> Option<Stage> {
        match self.progress {
            Some((t, stage)) if t == task => {
                let releasing = self
                    .script
                    .as_ref()
                    .is_some_and(|(a, _)| *a == Action::Place);
                if stage <= Stage::Above && !self.holding() && !releasing {
                    // The block slipped: pick it again from wherever it is.
                    self.progress = None;
                    return None;
                }
                Some(stage)
            }
            _ => None,
        }
    }

    /// The TCP pose that grasps a block lying at `pose` (bottom centre), fingers across its
    /// narrow side, for the hand yaw `yaw_offset` (0 or pi) relative to the block.
    fn grasp_pose(spec: &Block, pose: &Pose, yaw_offset: f64) -> Pose {
        let (_, _, yaw) = pose.rotation.euler_angles();
        let height = grasp_height(spec);
        let lift = pose.rotation * na::Vector3::new(0.0, 0.0, height);
        Pose::from_parts(
            na::Translation3::from(pose.translation.vector + lift),
            na::UnitQuaternion::from_euler_angles(0.0, 0.0, yaw + yaw_offset)
                * na::UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
        )
    }

    /// The pose straight above `pose` at the height from which the robot enters the area.
    fn above_area(&self, pose: &Pose) -> Pose {
        let z = pose.translation.z;
        Self::raised(pose, (self.config.above_area - z).max(self.config.approach))
    }

    fn raised(pose: &Pose, by: f64) -> Pose {
        Pose::from_parts(
            na::Translation3::from(pose.translation.vector + na::Vector3::new(0.0, 0.0, by)),
            pose.rotation,
        )
    }

    /// IK for the candidate TCP poses (the hand yaws a symmetric block allows). Each is
    /// solved from the current joints and from home, then from random starts; of the
    /// solutions that keep clear of the joint limits, the one nearest the current joints wins.
    /// A solution at a limit leaves the servo no room and gives wild joint-space paths.
    fn solve(&mut self, candidates: &[Pose]) -> Result<(Pose, [f64; DOF]), SkillError> {
        let q_now = self.arm.joint_state().q;
        let home = self.config.home;
        let seeded = IkOptions {
            attempts: 1,
            ..self.ik.clone()
        };
        let mut best: Option<(f64, Pose, [f64; DOF])> = None;
        let consider = |q: &[f64], target: &Pose, best: &mut Option<(f64, Pose, [f64; DOF])>| {
            let q: [f64; DOF] = std::array::from_fn(|j| q[j]);
            if !plausible(&q, target) {
                return;
            }
            let cost: f64 = (0..DOF).map(|j| (q[j] - q_now[j]).abs()).sum();
            if best.as_ref().is_none_or(|b| cost < b.0) {
                *best = Some((cost, *target, q));
            }
        };
        for target in candidates {
            for seed in [q_now, home, facing(&home, target)] {
                if let Ok(sol) = self.kin.ik(target, Some(&seed), &mut self.rng, &seeded) {
                    consider(&sol.q, target, &mut best);
                }
            }
        }
        if best.is_none() {
            for target in candidates {
                if let Ok(sol) = self.kin.ik(target, None, &mut self.rng, &self.ik) {
                    consider(&sol.q, target, &mut best);
                }
            }
        }
        best.map(|(_, p, q)| (p, q)).ok_or_else(|| {
            SkillError::Ik(format!(
                "TCP at {:.3?}",
                candidates[0].translation.vector.as_slice()
            ))
        })
    }

    /// For candidate low poses (a grasp, or a placement), the pose `rise` above one of them
    /// and its joints, such that the straight line from there down to it can be followed
    /// within the joint limits. The low pose is solved first, and the pose above from its
    /// joints, so both lie on one IK branch; the candidate nearest the current joints wins.
    fn solve_descent(
        &mut self,
        lows: &[Pose],
        rise: f64,
    ) -> Result<(Pose, [f64; DOF], Pose), SkillError> {
        let q_now = self.arm.joint_state().q;
        let seeded = IkOptions {
            attempts: 1,
            ..self.ik.clone()
        };
        let mut best: Option<(f64, Pose, [f64; DOF], Pose)> = None;
        for low in lows {
            // The best-placed branch first; if its descent fails, other branches from
            // random starts.
            let mut branches: Vec<[f64; DOF]> = Vec::new();
            if let Ok((_, q)) = self.solve(std::slice::from_ref(low)) {
                branches.push(q);
            }
            for attempt in 0..=DESCENT_BRANCHES {
                if attempt > 0 {
                    match self.kin.ik(low, None, &mut self.rng, &self.ik) {
                        Ok(sol) => branches.push(std::array::from_fn(|j| sol.q[j])),
                        Err(_) => continue,
                    }
                }
                let Some(&q_low) = branches.last() else {
                    continue;
                };
                if !plausible(&q_low, low) {
                    continue;
                }
                let above = Self::raised(low, rise);
                let Ok(sol) = self.kin.ik(&above, Some(&q_low), &mut self.rng, &seeded) else {
                    continue;
                };
                let q_above: [f64; DOF] = std::array::from_fn(|j| sol.q[j]);
                if !plausible(&q_above, &above) {
                    continue;
                }
                let line = motion::cartesian_line(
                    &mut self.kin,
                    q_above,
                    low,
                    &self.limits,
                    self.dt,
                    &mut self.rng,
                );
                if line.is_err() {
                    continue;
                }
                let cost: f64 = (0..DOF).map(|j| (q_above[j] - q_now[j]).abs()).sum();
                if best.as_ref().is_none_or(|b| cost < b.0) {
                    best = Some((cost, above, q_above, *low));
                }
                break;
            }
        }
        best.map(|(_, a, q, l)| (a, q, l)).ok_or_else(|| {
            SkillError::Ik(format!(
                "no descent to {:.3?}",
                lows.first()
                    .map(|p| p.translation.vector.as_slice().to_vec())
            ))
        })
    }

    /// Joint moves from `from` to `to`. A straight joint-space path can sweep the hand low
    /// across the table between two poses high above it; such a path goes via home instead.
    fn transit(&mut self, from: [f64; DOF], to: [f64; DOF]) -> Vec<Step> {
        let dips = |kin: &mut kinematics::Arm, a: [f64; DOF], b: [f64; DOF]| {
            let z = |kin: &mut kinematics::Arm, q: &[f64; DOF]| {
                kin.fk_unchecked(q)
                    .map(|p| p.tcp.translation.z)
                    .unwrap_or(f64::NEG_INFINITY)
            };
            let floor = z(kin, &a).min(z(kin, &b)) - TRANSIT_DIP;
            (1..TRANSIT_SAMPLES).any(|i| {
                let s = i as f64 / TRANSIT_SAMPLES as f64;
                let q: [f64; DOF] = std::array::from_fn(|j| a[j] + s * (b[j] - a[j]));
                z(kin, &q) < floor
            })
        };
        let home = self.config.home;
        if dips(&mut self.kin, from, to) {
            vec![Step::Joint(home), Step::Joint(to)]
        } else {
            vec![Step::Joint(to)]
        }
    }

    fn yaws(spec: &Block) -> Vec<f64> {
        use std::f64::consts::{FRAC_PI_2, PI};
        match spec.shape {
            BlockShape::Brick => vec![0.0, PI],
            BlockShape::Cube | BlockShape::Cylinder => vec![0.0, FRAC_PI_2, PI, -FRAC_PI_2],
        }
    }

    fn pick_script(&mut self, block: usize) -> Result<VecDeque<Step>, SkillError> {
        let spec = self.blocks[block].clone();
        let (pose, _) = self.scene.blocks[block];
        let grasps: Vec<Pose> = Self::yaws(&spec)
            .into_iter()
            .map(|y| Self::grasp_pose(&spec, &pose, y))
            .collect();
        let (above, q_above, grasp) = self.solve_descent(&grasps, self.config.approach)?;
        let width = grip_width(&spec);
        let q_now = self.arm.joint_state().q;
        let mut steps =
            VecDeque::from([Step::Open((width + 0.03).min(2.0 * panda::FINGER_TRAVEL))]);
        steps.extend(self.transit(q_now, q_above));
        steps.extend([
            Step::Line(grasp),
            Step::Grasp(width),
            Step::Wait(0.1),
            Step::Line(above),
        ]);
        Ok(steps)
    }

    /// TCP poses that put `block` on its goal, one per hand yaw the block's symmetry allows.
    ///
    /// While the block is held, the targets correct for where it sits in the hand, as the
    /// camera sees it: a grasp is seldom centred, and the placement must be exact to 5 mm
    /// and 5°. Only the offset in the table plane, the height and the yaw are corrected; the
    /// TCP stays pointing down.
    fn place_targets(&mut self, block: usize) -> Vec<Pose> {
        let spec = self.blocks[block].clone();
        let goal = crate::world::convert::pose_from_xyz_yaw(spec.goal);
        // Release a millimetre above the goal so that the block settles onto it.
        let goal = Self::raised(&goal, 0.001);
        let nominal: Vec<Pose> = Self::yaws(&spec)
            .into_iter()
            .map(|y| Self::grasp_pose(&spec, &goal, y))
            .collect();
        if !self.holding() {
            return nominal;
        }
        let tcp = self.tcp();
        let (block_pose, _) = self.scene.blocks[block];
        let (_, _, tcp_yaw) = tcp.rotation.euler_angles();
        let (_, _, block_yaw) = block_pose.rotation.euler_angles();
        // The block in the hand: offset in the TCP's yaw frame, height, and yaw.
        let d = block_pose.translation.vector - tcp.translation.vector;
        let unyaw = na::Rotation3::from_axis_angle(&na::Vector3::z_axis(), -tcp_yaw);
        let offset = unyaw * na::Vector3::new(d.x, d.y, 0.0);
        let dyaw = block_yaw - tcp_yaw;
        let (_, _, goal_yaw) = goal.rotation.euler_angles();
        Self::yaws(&spec)
            .into_iter()
            .map(|y| {
                let yaw = goal_yaw + y - dyaw;
                let turn = na::Rotation3::from_axis_angle(&na::Vector3::z_axis(), yaw);
                let xy = goal.translation.vector - turn * offset;
                Pose::from_parts(
                    na::Translation3::new(xy.x, xy.y, goal.translation.z - d.z),
                    na::UnitQuaternion::from_euler_angles(0.0, 0.0, yaw)
                        * na::UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
                )
            })
            .collect()
    }

    fn at(&mut self, q: &[f64; DOF], tolerance: f64) -> bool {
        let now = self.arm.joint_state().q;
        (0..DOF).all(|j| (now[j] - q[j]).abs() < tolerance)
    }

    /// Runs the steps of `action`'s script; plans it with `plan` when none is running.
    fn run(
        &mut self,
        action: Action,
        plan: impl FnOnce(&mut Self) -> Result<VecDeque<Step>, SkillError>,
    ) -> LeafStatus {
        if self.script.as_ref().is_none_or(|(a, _)| *a != action) {
            if self.clock < self.replan_at {
                // A plan just failed: the scene has not changed enough to try again yet.
                return LeafStatus::Failure;
            }
            match plan(self) {
                Ok(steps) => {
                    self.script = Some((action, steps));
                    self.issued = false;
                }
                Err(_) => {
                    self.stats.planning_failures += 1;
                    self.replan_at = self.clock + REPLAN_DELAY;
                    return LeafStatus::Failure;
                }
            }
        }
        loop {
            let Some((_, steps)) = &self.script else {
                return LeafStatus::Failure;
            };
            let Some(step) = steps.front().cloned() else {
                self.script = None;
                if action != Action::Evade {
                    self.resume_slow = false;
                }
                return LeafStatus::Success;
            };
            match self.advance(&step) {
                LeafStatus::Success => {
                    if let Some((_, steps)) = &mut self.script {
                        steps.pop_front();
                    }
                    self.issued = false;
                }
                other => {
                    if other == LeafStatus::Failure {
                        self.script = None;
                        self.issued = false;
                        self.replan_at = self.clock + REPLAN_DELAY;
                    }
                    return other;
                }
            }
        }
    }

    /// Issues a step, or polls it once issued.
    fn advance(&mut self, step: &Step) -> LeafStatus {
        if !self.issued {
            let q = self.arm.joint_state().q;
            let evading = self
                .script
                .as_ref()
                .is_some_and(|(a, _)| *a == Action::Evade);
            let limits = if evading {
                &self.evade_limits
            } else if self.resume_slow {
                &self.slow_limits
            } else {
                &self.limits
            };
            let sent = match step {
                Step::Joint(goal) => motion::joint_motion(q, *goal, limits, self.dt)
                    .map_err(SkillError::from)
                    .and_then(|t| {
                        self.arm
                            .follow(t)
                            .map_err(|e| SkillError::Ik(e.to_string()))
                    }),
                Step::Line(target) => {
                    motion::cartesian_line(&mut self.kin, q, target, limits, self.dt, &mut self.rng)
                        .map_err(SkillError::from)
                        .and_then(|t| {
                            self.arm
                                .follow(t)
                                .map_err(|e| SkillError::Ik(e.to_string()))
                        })
                }
                Step::Open(width) => self
                    .arm
                    .move_gripper(*width, 0.1)
                    .map_err(|e| SkillError::Ik(e.to_string())),
                Step::Grasp(width) => self
                    .arm
                    .grasp(
                        *width,
                        self.config.grasp_tolerance,
                        0.05,
                        self.config.grasp_force,
                    )
                    .map_err(|e| SkillError::Ik(e.to_string())),
                Step::Wait(_) => {
                    self.waited = 0.0;
                    Ok(())
                }
            };
            if sent.is_err() {
                self.stats.planning_failures += 1;
                return LeafStatus::Failure;
            }
            self.issued = true;
        }
        match step {
            Step::Joint(_) | Step::Line(_) => match self.arm.motion() {
                MotionStatus::Done | MotionStatus::Idle => LeafStatus::Success,
                MotionStatus::Moving { .. } => LeafStatus::Running,
                MotionStatus::Stopped | MotionStatus::Failed(_) => LeafStatus::Failure,
            },
            Step::Open(_) => match self.arm.gripper().status {
                GripperStatus::Reached => LeafStatus::Success,
                GripperStatus::Moving => LeafStatus::Running,
                _ => LeafStatus::Failure,
            },
            Step::Grasp(_) => match self.arm.gripper().status {
                GripperStatus::Holding => LeafStatus::Success,
                GripperStatus::Moving => LeafStatus::Running,
                _ => {
                    self.stats.grasp_retries += 1;
                    LeafStatus::Failure
                }
            },
            Step::Wait(seconds) => {
                self.waited += self.dt;
                if self.waited >= *seconds {
                    LeafStatus::Success
                } else {
                    LeafStatus::Running
                }
            }
        }
    }

    fn current(bb: &Blackboard) -> Option<(TaskIdx, Option<String>)> {
        bb.current().map(|d| (d.task, d.block.clone()))
    }

    fn pick(&mut self, bb: &mut Blackboard) -> LeafStatus {
        let Some((task, block)) = Self::current(bb) else {
            return LeafStatus::Failure;
        };
        if self.stage_of(task).is_some() {
            return LeafStatus::Success;
        }
        self.working = Some(task);
        let Some(block) = block.and_then(|id| self.block_index(&id).ok()) else {
            // A task without a block has nothing to pick: it is done by being visited.
            self.progress = Some((task, Stage::Retreated));
            return LeafStatus::Success;
        };
        // An evasion may have cut in after the fingers closed: the block is still in the
        // hand, and opening for a new pick would drop it from wherever the arm is now.
        if self.script.is_none() && self.holding() && self.in_hand(block) {
            self.progress = Some((task, Stage::Holding));
            return LeafStatus::Success;
        }
        let status = self.run(Action::Pick, |s| s.pick_script(block));
        if status == LeafStatus::Success {
            if self.holding() {
                self.progress = Some((task, Stage::Holding));
            } else {
                self.stats.grasp_retries += 1;
                return LeafStatus::Failure;
            }
        }
        status
    }

    fn transport(&mut self, bb: &mut Blackboard) -> LeafStatus {
        let Some((task, block)) = Self::current(bb) else {
            return LeafStatus::Failure;
        };
        match self.stage_of(task) {
            Some(s) if s >= Stage::Above => return LeafStatus::Success,
            Some(Stage::Holding) => {}
            _ => return LeafStatus::Failure,
        }
        let Some(block) = block.and_then(|id| self.block_index(&id).ok()) else {
            return LeafStatus::Success;
        };
        let status = self.run(Action::Transport, |s| {
            let targets = s.place_targets(block);
            let rise = targets
                .first()
                .map(|p| s.above_area(p).translation.z - p.translation.z)
                .unwrap_or(s.config.above_area);
            let (_, q, _) = s.solve_descent(&targets, rise)?;
            let q_now = s.arm.joint_state().q;
            Ok(VecDeque::from(s.transit(q_now, q)))
        });
        if status == LeafStatus::Success {
            self.progress = Some((task, Stage::Above));
        }
        status
    }

    fn place(&mut self, bb: &mut Blackboard) -> LeafStatus {
        let Some((task, block)) = Self::current(bb) else {
            return LeafStatus::Failure;
        };
        match self.stage_of(task) {
            Some(s) if s >= Stage::Placed => return LeafStatus::Success,
            Some(Stage::Above) => {}
            _ => return LeafStatus::Failure,
        }
        let Some(block) = block.and_then(|id| self.block_index(&id).ok()) else {
            return LeafStatus::Success;
        };
        let width = grip_width(&self.blocks[block]);
        let status = self.run(Action::Place, |s| {
            // Straight down from above the goal, keeping the yaw the block is carried with.
            let tcp = s.tcp();
            let targets = s.place_targets(block);
            let target = targets
                .iter()
                .min_by(|a, b| {
                    a.rotation
                        .angle_to(&tcp.rotation)
                        .total_cmp(&b.rotation.angle_to(&tcp.rotation))
                })
                .copied()
                .ok_or_else(|| SkillError::Ik("no place pose".into()))?;
            let mut steps = VecDeque::new();
            let dx = tcp.translation.vector - target.translation.vector;
            if dx.x.hypot(dx.y) > ABOVE_TOLERANCE || dx.z < 0.0 {
                // Not above the goal: an evasion took the arm away after the transport. A line
                // from there straight to the goal would come in at a slant and sweep the block
                // through its neighbours, so go back over the goal first, by a line too (it is
                // high over the wall all the way, and slower than a joint move).
                let above = s.above_area(&target);
                let q = s.arm.joint_state().q;
                motion::cartesian_line(&mut s.kin, q, &above, &s.limits, s.dt, &mut s.rng)?;
                steps.push_back(Step::Line(above));
            }
            steps.extend([
                Step::Line(target),
                Step::Open((width + 0.02).min(2.0 * panda::FINGER_TRAVEL)),
                Step::Wait(0.1),
            ]);
            Ok(steps)
        });
        if status == LeafStatus::Success {
            self.progress = Some((task, Stage::Placed));
        }
        status
    }

    fn retreat(&mut self, bb: &mut Blackboard) -> LeafStatus {
        let Some((task, _)) = Self::current(bb) else {
            return LeafStatus::Failure;
        };
        match self.stage_of(task) {
            Some(Stage::Retreated) => return LeafStatus::Success,
            Some(Stage::Placed) => {}
            _ => return LeafStatus::Failure,
        }
        let status = self.run(Action::Retreat, |s| {
            let tcp = s.tcp();
            let up = s.above_area(&tcp);
            Ok(VecDeque::from([Step::Line(up)]))
        });
        if status == LeafStatus::Success {
            self.progress = Some((task, Stage::Retreated));
            self.settle = 0.0;
        }
        status
    }

    fn finish(&mut self, bb: &mut Blackboard, dt: f64) -> LeafStatus {
        let Some((task, block)) = Self::current(bb) else {
            return LeafStatus::Failure;
        };
        if self.stage_of(task) != Some(Stage::Retreated) {
            return LeafStatus::Failure;
        }
        let Some(block) = block.and_then(|id| self.block_index(&id).ok()) else {
            bb.finish_current();
            self.progress = None;
            self.working = None;
            return LeafStatus::Success;
        };
        let (pose, at_rest) = self.scene.blocks[block];
        let (distance, angle) = goal_error(&self.blocks[block], &pose);
        let placed = distance <= self.config.goal_distance && angle <= self.config.goal_angle;
        if placed && at_rest {
            bb.finish_current();
            self.progress = None;
            self.working = None;
            return LeafStatus::Success;
        }
        self.settle += dt;
        if self.settle < self.config.settle_time && (placed || !at_rest) {
            return LeafStatus::Running;
        }
        // Misplaced: pick it again from where it lies.
        self.stats.place_retries += 1;
        self.progress = None;
        LeafStatus::Failure
    }

    /// To the safe pose. From low over the table (a block being set down between its
    /// neighbours, fingers around a block) the hand first rises straight up to the height it
    /// enters the area from, so that the joint move does not drag anything sideways.
    fn evade_script(&mut self) -> Result<VecDeque<Step>, SkillError> {
        let safe = self.config.safe;
        let tcp = self.tcp();
        let mut steps = VecDeque::new();
        if tcp.translation.z < self.config.above_area - RISE_BEFORE_EVADE {
            let up = self.above_area(&tcp);
            // A rise that cannot be planned is skipped: getting away comes first.
            let q = self.arm.joint_state().q;
            if motion::cartesian_line(&mut self.kin, q, &up, &self.limits, self.dt, &mut self.rng)
                .is_ok()
            {
                steps.push_back(Step::Line(up));
            }
        }
        steps.push_back(Step::Joint(safe));
        Ok(steps)
    }

    fn go_to(&mut self, action: Action, q: [f64; DOF]) -> LeafStatus {
        if self.script.is_none() && self.at(&q, 0.01) {
            return LeafStatus::Success;
        }
        self.run(action, |_| Ok(VecDeque::from([Step::Joint(q)])))
    }
}

/// Evasions move at this fraction of the Panda's limits, faster than work: a hand reaching in
/// at 1 m/s past a robot standing still came within 0.098 m before the evasion got going.
const EVADE_SPEED: f64 = 0.8;
/// After an evasion, the robot goes back to work at this fraction of its working speed until the
/// task step it resumed is done. At full speed its protective distance grew past a hand that
/// had stopped half a metre away, the robot evaded again, and the two took turns forever.
const RESUME_SPEED: f64 = 0.5;
/// How far (m, in the table plane) the TCP may be from over its placement for the placement to
/// go straight down from where it is.
const ABOVE_TOLERANCE: f64 = 0.005;
/// An evasion from a TCP more than this below the area's entry height rises first (m).
const RISE_BEFORE_EVADE: f64 = 0.02;
/// Solutions closer than this to a joint limit (rad or m) are not used.
const LIMIT_MARGIN: f64 = 0.05;
/// A joint-space transit may dip this far below its lower end before it goes via home (m).
const TRANSIT_DIP: f64 = 0.02;
const TRANSIT_SAMPLES: usize = 40;
/// Random IK branches tried for a descent when the nearest branch's line fails.
const DESCENT_BRANCHES: usize = 4;
/// After a planning failure, the skill waits this long before planning again (s).
const REPLAN_DELAY: f64 = 0.5;

/// How far the base joint may turn away from the target's azimuth (rad). Over a table, an arm
/// that faces away from its target reaches it over its own base, sweeping its links
/// through the cell.
const AZIMUTH_SLACK: f64 = 1.2;

/// Joints usable for a table-top reach of `target`: clear of the limits and facing it.
fn plausible(q: &[f64; DOF], target: &Pose) -> bool {
    let t = target.translation.vector;
    let azimuth = t.y.atan2(t.x);
    let off = (q[0] - azimuth + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    limit_margin(q) >= LIMIT_MARGIN && off.abs() <= AZIMUTH_SLACK
}

/// `home` turned at the base to face `target`, with the wrist turned to keep the hand's yaw:
/// an IK start on the branch a table-top reach wants.
fn facing(home: &[f64; DOF], target: &Pose) -> [f64; DOF] {
    let t = target.translation.vector;
    let azimuth = t.y.atan2(t.x);
    let (_, _, yaw) = target.rotation.euler_angles();
    let mut q = *home;
    q[0] = azimuth.clamp(panda::LIMITS[0].q_min + 0.1, panda::LIMITS[0].q_max - 0.1);
    // With the TCP pointing down, turning J1 by a turns the hand's yaw by a and J7 by b turns
    // it by -b; wrap the needed J7 into its range by the hand's half-turn symmetry.
    let mut q7 = home[6] + q[0] - yaw;
    let l = &panda::LIMITS[6];
    while q7 > l.q_max {
        q7 -= std::f64::consts::PI;
    }
    while q7 < l.q_min {
        q7 += std::f64::consts::PI;
    }
    q[6] = q7;
    q
}

/// The smallest distance of any joint to its limits.
pub fn limit_margin(q: &[f64; DOF]) -> f64 {
    (0..DOF)
        .map(|j| {
            let l = &panda::LIMITS[j];
            (q[j] - l.q_min).min(l.q_max - q[j])
        })
        .fold(f64::INFINITY, f64::min)
}

/// Where the TCP grasps a block above its bottom: high enough that the finger tips (0.009 m
/// past the TCP) clear the surface below by 4 mm, and no higher than the block's middle
/// would need.
pub fn grasp_height(spec: &Block) -> f64 {
    let tip = panda::FINGER_PAD[2] + panda::FINGER_ORIGIN[2] - panda::TCP_OFFSET;
    (spec.size[2] / 2.0).max(tip + 0.004).min(spec.size[2])
}

/// The width across which the fingers close on a block.
pub fn grip_width(spec: &Block) -> f64 {
    match spec.shape {
        BlockShape::Brick | BlockShape::Cube => spec.size[1],
        BlockShape::Cylinder => spec.size[0],
    }
}

impl<A: Arm> Skills for RobotSkills<A> {
    fn check(&mut self, c: Condition, bb: &Blackboard) -> bool {
        match c {
            Condition::HumanNear => bb.human_near,
            Condition::HasDueTask => bb.current().is_some(),
        }
    }

    fn act(&mut self, a: Action, bb: &mut Blackboard, dt: f64) -> LeafStatus {
        match a {
            Action::Evade => {
                self.resume_slow = true;
                let safe = self.config.safe;
                if self.script.is_none() && self.at(&safe, 0.01) {
                    // Hold there while the human stays.
                    return LeafStatus::Running;
                }
                match self.run(Action::Evade, |s| s.evade_script()) {
                    LeafStatus::Success => LeafStatus::Running,
                    other => other,
                }
            }
            Action::Pick => self.pick(bb),
            Action::Transport => self.transport(bb),
            Action::WaitForArea => {
                if self.scene.area_free {
                    LeafStatus::Success
                } else {
                    LeafStatus::Running
                }
            }
            Action::Place => self.place(bb),
            Action::Retreat => self.retreat(bb),
            Action::FinishTask => self.finish(bb, dt),
            Action::GoHome => {
                let home = self.config.home;
                self.go_to(Action::GoHome, home)
            }
        }
    }

    fn halt(&mut self, a: Action, _bb: &mut Blackboard) {
        if self.script.as_ref().is_some_and(|(s, _)| *s == a) {
            self.arm.stop();
            self.script = None;
            self.issued = false;
        }
    }
}
