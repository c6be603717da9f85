//! Tandem: human–robot collaborative assembly.
//!
//! Data flows one way: task file ([`task`]) → model and schedule ([`scheduler`]) → (later) the
//! executive, the behavior tree, the driver and the world.

pub mod bench;
pub mod cli;
pub mod gantt;
pub mod scheduler;
pub mod task;
