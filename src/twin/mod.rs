//! The digital twin: the executive, the behavior tree and the simulated arm together in the
//! physics cell ([`episode`]); the robot's skills ([`skills`]); task state read from the
//! physics ([`observer`]).

pub mod episode;
pub mod observer;
pub mod skills;

pub use episode::{TwinConfig, TwinError, TwinReport, run_robot_only};
