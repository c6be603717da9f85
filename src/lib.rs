//! Tandem: human–robot collaborative assembly.
//!
//! Data flows one way: task file ([`task`]) → model and schedule ([`scheduler`]) → the online
//! [`executive`] → the behavior tree ([`bt`]) → the arm's driver ([`robot`]) → the cell
//! ([`world`], run by [`twin`]) → events back into the executive. [`sim`] is the paper's
//! abstract world for the [`study`]; [`viz`] (rerun) and [`console`] (the worker's page) watch
//! an episode; [`human`] is the worker's hand and buttons.
//!
//! ```
//! use tandem::scheduler::{AutoSolver, PlanParams, Problem, SolveSettings, Solver, Status, validate};
//!
//! let set = tandem::task::parse(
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
pub mod bt;
pub mod cli;
pub mod console;
pub mod executive;
pub mod gantt;
pub mod human;
pub mod robot;
pub mod scheduler;
pub mod sim;
pub mod study;
pub mod task;
pub mod twin;
pub mod viz;
pub mod world;
