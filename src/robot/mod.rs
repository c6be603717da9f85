//! The robot: our Panda model ([`panda`]), its kinematics ([`kinematics`]), and the driver
//! traits ([`driver`]) through which the behavior tree moves it.

pub mod driver;
pub mod kinematics;
pub mod motion;
pub mod panda;
