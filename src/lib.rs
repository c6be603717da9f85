//! Tandem: human–robot collaborative assembly.
//!
//! Data flows one way: task file ([`task`]) → model and schedule ([`scheduler`]) → the online
//! [`executive`] → the behavior tree ([`bt`]) → the arm's driver ([`robot`]) → the cell
//! ([`world`], run by [`twin`]) → events back into the executive. [`sim`] is the paper's
//! abstract world for the [`study`]; [`viz`] (rerun) and [`console`] (the worker's page) watch
//! an episode; [`human`] is the worker's hand and buttons.
//!
//! This crate is the command line ([`cli`]) and one namespace over the workspace's library
//! crates: `tandem-core` (task, scheduler, executive, sim, study), `tandem-agents` (robot, bt,
//! human), `tandem-twin` (world, twin) and `tandem-view` (viz, console).

pub mod cli;

pub use tandem_agents::{bt, human, pose, robot};
pub use tandem_core::{bench, executive, gantt, limits, scheduler, sim, stats, study, task};
pub use tandem_twin as twin;
pub use tandem_twin::world;
pub use tandem_view::{console, viz};
