//! The robot: our Panda model ([`panda`]), its kinematics ([`kinematics`]) and motions
//! ([`motion`]), and the driver traits ([`driver`]) through which the behavior tree moves it.
//! [`sim_arm::SimArm`] implements them on the physics twin's multibody; with the cargo feature
//! `franka`, `franka::FrankaArm` implements them on the real arm.

pub mod driver;
#[cfg(feature = "franka")]
pub mod franka;
pub mod ideal_arm;
pub mod kinematics;
pub mod motion;
pub mod panda;
pub mod sim_arm;
