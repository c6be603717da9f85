//! The robot's skills: what the behavior tree's leaves do, on any [`Arm`].
//!
//! The tree ([`tandem_agents::bt`]) is memoryless: it walks from the top on every tick, so each skill
//! answers `Success` at once when its effect already holds. The skills keep one piece of
//! memory, how far the current task got ([`Stage`]), and check it against what they see: a
//! block that slips out of the hand sends the task back to picking.
//!
//! Skills see the cell only through a [`Scene`], the twin's stand-in for the real cell's
//! fiducial markers, and move the robot only through the driver traits.
//!
//! This module holds the skills' state; the behavior tree's leaves are in `leaves`, where
//! they plan grasps and placements in `grasp`, joint-space transits and evasions in `paths`,
//! and run the planned steps on the arm in `script`.

mod grasp;
mod leaves;
mod paths;
mod script;

pub use grasp::{BrickEnd, OutOfReach, grasp_height, grip_width};

use std::collections::VecDeque;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use tandem_agents::bt::Action;
use tandem_agents::robot::ArmModel;
use tandem_agents::robot::driver::{Arm, GripperStatus};
use tandem_agents::robot::kinematics::{self, IkOptions, Pose};
use tandem_agents::robot::motion::{self, MotionLimits};
use tandem_agents::robot::panda::{self, DOF};
use tandem_core::task::{Block, TaskIdx};

use super::observer::Work;

/// What the skills can see of the cell at one tick.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// Bottom-centre pose of each block (table frame) and whether it is at rest.
    pub blocks: Vec<(Pose, bool)>,
    /// Whether the robot may enter the assembly area now.
    pub area_free: bool,
    /// Whether the worker is bringing a brick to the assembly area or placing one: the robot
    /// then keeps its brick at the waiting pose rather than carry it over the plate.
    pub area_claimed: bool,
}

/// Tunables of the skills.
#[derive(Clone, Debug)]
pub struct SkillConfig {
    /// Fraction of the Panda's velocity, acceleration and jerk limits that motions use.
    pub speed_scale: f64,
    /// The Franka arm the skills drive over the wire, if any (the twin mirrors it): motions
    /// then keep within its limits as well, and within what survives a missed control cycle
    /// (`ArmModel::wire_limits`). `None` for the twin's own arm and a stand-in.
    pub wire: Option<ArmModel>,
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
    /// Where the robot waits with its brick while the assembly area is the worker's: the
    /// evasion's pose, out of the worker's paths. Waiting over the plate instead put the arm
    /// within the protective distance of the worker's hand placing beside it, and held it there.
    pub wait: [f64; DOF],
    /// A block within these of its goal is placed (5 mm and 5°, the bar every episode is held to).
    pub goal_distance: f64,
    pub goal_angle: f64,
    /// How long a placed block may take to come to rest before it is judged.
    pub settle_time: f64,
}

/// Raised and turned to the robot's own side (+y): TCP at about (0.25, 0.39, 0.48) m.
const SAFE_POSE: [f64; DOF] = [1.0, -0.3, 0.0, -2.0, 0.0, 1.7, std::f64::consts::FRAC_PI_4];

impl Default for SkillConfig {
    fn default() -> Self {
        SkillConfig {
            speed_scale: 0.5,
            wire: None,
            approach: 0.08,
            above_area: 0.16,
            grasp_force: 10.0,
            grasp_tolerance: 0.012,
            home: panda::Q_READY,
            safe: SAFE_POSE,
            wait: SAFE_POSE,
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
    /// The transport's script under way goes to [`SkillConfig::wait`], not over the goal.
    to_wait: bool,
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
        let plan = |scale: f64| {
            let scale = scale.clamp(0.05, 1.0);
            // Invariant: the scale is clamped into (0, 1].
            match config.wire {
                Some(arm) => arm.wire_limits(scale),
                None => MotionLimits::panda(scale),
            }
            .expect("a scale within (0, 1]")
        };
        let limits = plan(config.speed_scale);
        let slow_limits = plan(config.speed_scale * RESUME_SPEED);
        let evade_limits = plan(EVADE_SPEED);
        RobotSkills {
            arm,
            kin: kinematics::Arm::panda(),
            blocks,
            scene: Scene::default(),
            config,
            limits,
            slow_limits,
            resume_slow: false,
            to_wait: false,
            evade_limits,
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

    fn at(&mut self, q: &[f64; DOF], tolerance: f64) -> bool {
        let now = self.arm.joint_state().q;
        (0..DOF).all(|j| (now[j] - q[j]).abs() < tolerance)
    }
}

/// Evasions move at this fraction of the Panda's limits, faster than work: a hand reaching in
/// at 1 m/s past a robot standing still came within 0.098 m before the evasion got going.
const EVADE_SPEED: f64 = 0.8;
/// After an evasion, the robot goes back to work at this fraction of its working speed until the
/// task step it resumed is done. At full speed its protective distance grew past a hand that
/// had stopped half a metre away, the robot evaded again, and the two took turns forever.
const RESUME_SPEED: f64 = 0.5;
