//! Tandem's scheduling core: everything that plans and decides, and nothing that moves.
//!
//! A task file ([`task`]) becomes a model and a schedule ([`scheduler`]); the online
//! [`executive`] follows it, hears events and re-plans; [`sim`] is the paper's abstract world
//! that drives the executive for the [`study`]. [`stats`] and [`gantt`] are shared by every
//! layer above. No physics, rendering or HTTP crate is in this crate's dependency tree, so
//! the scheduler, the study and the parsers of task files and journals build and test alone.
//!
//! ```
//! use tandem_core::scheduler::{AutoSolver, PlanParams, Problem, SolveSettings, Solver, Status, validate};
//!
//! let set = tandem_core::task::parse(
//!     r#"
//! version = 1
//! name = "two bricks"
//! agents = ["robot", "human"]
//! resources = ["assembly_area"]
//! [defaults]
//! resources = { execution = ["assembly_area"] }
//! [[task]]
//! id = "t00"
//! agents = ["robot"]
//! [task.duration.robot]
//! preparation = 4
//! execution = 3
//! completion = 2
//! [[task]]
//! id = "t01"
//! agents = ["human"]
//! [task.duration.human]
//! preparation = 2
//! execution = 3
//! completion = 1
//! "#,
//!     "two.toml",
//! )?;
//! let problem = Problem::new(&set, &PlanParams::default())?;
//! let solution = AutoSolver.solve(&problem, &SolveSettings::default());
//! assert_eq!(solution.status, Status::Optimal);
//! // The human executes in [2, 5) while the robot prepares; the robot then executes in [5, 8).
//! assert_eq!(solution.makespan(), Some(10));
//! validate(&problem, solution.schedule.as_ref().expect("a schedule")).expect("valid");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

// Index loops over parallel per-task and per-phase arrays read like the model's sums.
#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod executive;
pub mod fluency;
pub mod gantt;
pub mod limits;
pub mod scheduler;
pub mod sim;
pub mod stats;
pub mod study;
pub mod task;
