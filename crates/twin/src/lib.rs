//! The digital twin: the executive, the behavior tree and the simulated arm together in the
//! physics cell ([`episode`]); the cell itself, a rapier world ([`world`]); the driver traits
//! on its multibody ([`sim_arm`]); the robot's skills ([`skills`]); task state read from the
//! physics ([`observer`]); when the robot must evade the worker's hand ([`safety`]).

// Index loops over parallel per-joint arrays read like the kinematics' sums.
#![allow(clippy::needless_range_loop)]

pub mod arm;
pub mod bench;
pub mod calibrate;
pub mod episode;
pub mod live_worker;
pub mod observer;
pub mod safety;
pub mod sim_arm;
pub mod skills;
pub mod speed_bound;
pub mod study;
pub mod telemetry;
pub mod worker_cell;
pub mod world;

pub use episode::{
    ArmChoice, Human, TwinConfig, TwinError, TwinReport, run_collaborative, run_episode,
    run_episode_on, run_episode_with, run_robot_only, run_robot_only_with,
};

/// The repository's root, where `assets/` and `tasks/` are (the crates live in `crates/`).
pub fn repo_root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}
