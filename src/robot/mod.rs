//! The robot's body: our Panda model ([`panda`]) and its kinematics ([`kinematics`]).

pub mod kinematics;
pub mod panda;
