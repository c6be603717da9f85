//! Tandem: human–robot collaborative assembly.
//!
//! Data flows one way: task file ([`task`]) → model and schedule ([`scheduler`]) → (later) the
//! executive, the behavior tree, the driver and the world.

// Index loops over parallel per-task and per-phase arrays read like the model's sums.
#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod cli;
pub mod gantt;
pub mod scheduler;
pub mod task;
