//! The robot: our Panda model ([`panda`]), its kinematics ([`kinematics`]) and motions
//! ([`motion`]), how much of its limits a motion or the arm uses ([`limits`]), and the driver
//! traits ([`driver`]) through which the behavior tree moves it.
//! `tandem_twin::sim_arm::SimArm` implements them on the physics twin's multibody; with the cargo feature
//! `franka`, `franka::FrankaArm` implements them on the real arm.

pub mod driver;
#[cfg(feature = "franka")]
pub mod franka;
pub mod ideal_arm;
pub mod kinematics;
pub mod limits;
pub mod motion;
pub mod panda;
