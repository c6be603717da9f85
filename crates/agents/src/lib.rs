//! The cell's two agents, as far as they can be described without physics.
//!
//! The robot ([`robot`]): our Panda model, its kinematics and motions, and the driver traits
//! through which the behavior tree ([`bt`]) moves it; the simulated arm on the physics lives in
//! `tandem-twin`, the real arm behind the `franka` feature here. The worker ([`human`]): the
//! hand's sources and wire formats, the guard every pose passes, the tracker calibration, the
//! buttons, and the simulated worker's behaviour. [`pose`] is the pose type both share, and
//! [`layout`] the table, plate and zones both know.

// Index loops over parallel per-joint arrays read like the kinematics' sums.
#![allow(clippy::needless_range_loop)]

pub mod bt;
pub mod human;
pub mod layout;
pub mod pose;
pub mod robot;
