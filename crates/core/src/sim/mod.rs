//! The paper's probabilistic simulation (section V): a discrete-event world with two-mode phase
//! durations, human rejections and the shared execution area, driven by the same
//! [`Executive`](crate::executive::Executive) as the twin and the real cell.

pub mod draws;
pub mod episode;
pub mod methods;
pub mod robustness;
pub mod truth;
pub mod world;

pub use draws::{Response, Seeds};
pub use episode::{Episode, Scenario, SimError, WorldConfig, run};
pub use truth::{Truth, TruthError};
pub use world::{AreaRule, SimWorld};
