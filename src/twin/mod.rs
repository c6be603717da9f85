//! The digital twin: the executive, the behavior tree and the simulated arm together in the
//! physics cell ([`episode`]); the robot's skills ([`skills`]); task state read from the
//! physics ([`observer`]); when the robot must evade the worker's hand ([`safety`]).

pub mod arm;
pub mod episode;
pub mod live_worker;
pub mod observer;
pub mod safety;
pub mod skills;
pub mod telemetry;

pub use episode::{
    ArmChoice, Human, TwinConfig, TwinError, TwinReport, run_collaborative, run_episode,
    run_episode_on, run_episode_with, run_robot_only, run_robot_only_with,
};
