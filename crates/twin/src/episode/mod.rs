//! One episode in the physics cell: the executive, unchanged, plans the job; its commands go
//! onto the robot's blackboard; the behavior tree runs the skills on the simulated arm at
//! 1 kHz; the observer turns what the physics shows into the executive's events.
//!
//! ```text
//! executive ──assign──▶ blackboard ──▶ tree ──▶ skills ──▶ SimArm ──▶ Cell (rapier)
//!     ▲                                                                  │
//!     └──────────────────────── events ◀── observer ◀────────────────────┘
//! ```
//!
//! The loop itself is [`pipeline`]: one `Episode` value holds every part of the cell, and each
//! control tick runs its stages in a fixed order, each a method of its own. [`people`] wires
//! the worker (simulated, played at the console, or real) to the executive's commands, and
//! [`report`] says what the episode did.

mod people;
mod pipeline;
mod report;

use tandem_agents::human::HandSource;
use tandem_agents::human::buttons::WorkerButtons;
use tandem_agents::human::synthetic::WorkerConfig;
use tandem_agents::robot::driver::ExternalArm;
use tandem_core::executive::ExecError;
use tandem_core::task::TaskSet;

use crate::arm::Mirrored;
use crate::safety::SafetyParams;
use crate::sim_arm::SimArm;
use crate::skills::SkillConfig;
use crate::telemetry::{NoTelemetry, Telemetry};
use crate::world::CellError;

pub use pipeline::out_of_reach;
pub use report::TwinReport;

/// Settings of a twin episode.
#[derive(Clone, Debug)]
pub struct TwinConfig {
    /// Physics and control period (the arm's 1 kHz).
    pub dt: f64,
    /// The executive is called at least this often (seconds), and at once on any event.
    pub executive_period: f64,
    /// Give up after this much simulated time.
    pub max_time: f64,
    /// Seeds the block start jitter and the skills' IK restarts.
    pub seed: u64,
    /// Jitter of the block start poses: up to this many metres and radians.
    pub start_jitter: (f64, f64),
    pub skills: SkillConfig,
    /// Simulated time after the job is done, to let the robot go home and blocks settle.
    pub linger: f64,
    /// When the robot evades the worker's hand.
    pub safety: SafetyParams,
    /// Keep simulated time from running ahead of wall time times this factor (1 for live hand
    /// poses; a console may run the twin faster). `None` runs as fast as the machine can.
    pub pace: Option<f64>,
    /// Write the executive's journal here (JSON lines; `tandem replay` reads it).
    pub journal: Option<std::path::PathBuf>,
}

impl Default for TwinConfig {
    fn default() -> Self {
        TwinConfig {
            dt: 0.001,
            executive_period: 0.1,
            max_time: 900.0,
            seed: 0,
            start_jitter: (0.004, 4f64.to_radians()),
            skills: SkillConfig::default(),
            linger: 1.0,
            safety: SafetyParams::default(),
            pace: None,
            journal: None,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum TwinError {
    #[error(transparent)]
    Cell(#[from] CellError),
    #[error("the arm: {0}")]
    Arm(#[from] tandem_agents::robot::driver::DriverError),
    #[error("the executive refused an event: {0}")]
    Executive(#[from] ExecError),
    #[error("the task file has no agent named `robot`")]
    NoRobot,
    #[error("the task file has no agent named `human` for the simulated worker")]
    NoHuman,
    #[error(
        "a robot-only episode needs every task to allow the robot; {0} does not (use a robot-only variant such as tasks/wall-robot.toml)"
    )]
    NotRobotOnly(String),
    #[error("task {task} names no block, and the twin needs one for every task")]
    NoBlock { task: String },
    #[error("the journal: {0}")]
    Journal(#[from] tandem_core::executive::journal::JournalError),
    #[error(transparent)]
    OutOfReach(#[from] crate::skills::OutOfReach),
    #[error(
        "block {block} of task {task} is out of the robot's reach and stands on other bricks, and task {next} comes after it: calibration can neither lay it nor put it in place beforehand"
    )]
    CannotStandIn {
        task: String,
        block: String,
        next: String,
    },
}

/// A robot-only episode: the robot builds the whole job alone in the physics cell.
pub fn run_robot_only(set: &TaskSet, config: &TwinConfig) -> Result<TwinReport, TwinError> {
    run_robot_only_with(set, config, None)
}

/// A robot-only episode with a worker's hand in the cell that does no tasks but moves as
/// `hand` says (a recording, or live poses): the robot builds the job and evades the hand.
pub fn run_robot_only_with(
    set: &TaskSet,
    config: &TwinConfig,
    hand: Option<&mut dyn HandSource>,
) -> Result<TwinReport, TwinError> {
    match hand {
        Some(h) => run_episode(set, config, Human::Hand(h)),
        None => run_episode(set, config, Human::Absent),
    }
}

/// The collaborative episode: the robot and the simulated worker share the job as the
/// executive allocates it.
pub fn run_collaborative(
    set: &TaskSet,
    config: &TwinConfig,
    worker: WorkerConfig,
) -> Result<TwinReport, TwinError> {
    run_episode(set, config, Human::Worker(worker))
}

/// Who else is in the cell.
pub enum Human<'a> {
    /// Nobody: the robot works alone.
    Absent,
    /// A hand that moves (recorded or live) but does no tasks; the robot works alone around it.
    Hand(&'a mut dyn HandSource),
    /// The simulated worker, who does the human's tasks.
    Worker(WorkerConfig),
    /// The simulated worker's hand, played by a person through `buttons`: the person accepts
    /// or rejects each offer, and confirms each task done once the hand has placed its brick.
    Played(WorkerConfig, &'a mut dyn WorkerButtons),
    /// A real worker: the hand from the tracker, answers and "done" from `buttons` (see
    /// [`crate::live_worker`]).
    Live(&'a mut dyn HandSource, &'a mut dyn WorkerButtons),
}

/// One episode in the physics cell.
pub fn run_episode(
    set: &TaskSet,
    config: &TwinConfig,
    human: Human<'_>,
) -> Result<TwinReport, TwinError> {
    run_episode_with(set, config, human, &mut NoTelemetry)
}

/// One episode in the physics cell, shown to `telemetry` as it runs (the rerun recording).
pub fn run_episode_with(
    set: &TaskSet,
    config: &TwinConfig,
    human: Human<'_>,
    telemetry: &mut dyn Telemetry,
) -> Result<TwinReport, TwinError> {
    run_episode_on(set, config, human, ArmChoice::Sim, telemetry)
}

/// Which arm an episode drives.
pub enum ArmChoice<'a> {
    /// The simulated Panda: the twin.
    Sim,
    /// An arm outside the twin (the real Panda, or a stand-in), which the twin mirrors as the
    /// monitor. The caller paces the episode (a real arm runs in real time).
    External(&'a mut dyn ExternalArm),
}

/// One episode on `arm`: the same executive, tree and skills whichever arm it is.
pub fn run_episode_on(
    set: &TaskSet,
    config: &TwinConfig,
    human: Human<'_>,
    arm: ArmChoice<'_>,
    telemetry: &mut dyn Telemetry,
) -> Result<TwinReport, TwinError> {
    match arm {
        ArmChoice::Sim => pipeline::run(set, config, human, telemetry, |cell, home| {
            SimArm::new(cell, home)
        }),
        ArmChoice::External(real) => {
            // The skills plan within what the arm they drive takes over the wire.
            let mut config = config.clone();
            config.skills.wire = real.wire_model();
            pipeline::run(set, &config, human, telemetry, |cell, _| {
                // The twin starts where the real arm is.
                let q = real.joint_state().q;
                let twin = SimArm::new(cell, q)?;
                Ok(Mirrored::new(real, twin))
            })
        }
    }
}
