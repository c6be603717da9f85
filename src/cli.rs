//! The `tandem` command line. `main.rs` only calls [`run`].

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::task;

/// Exit code for unusable input (bad task file, bad arguments).
pub const EXIT_BAD_INPUT: u8 = 2;

#[derive(Parser, Debug)]
#[command(name = "tandem", version, about = "Human-robot collaborative assembly: task files and the exact scheduler")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Validate task files and print a one-line summary of each.
    Check {
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Write the paper's benchmark case N (1-8) drawn with seed S.
    Generate {
        #[arg(long, value_parser = clap::value_parser!(u8).range(1..=8))]
        case: u8,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output file (default: standard output).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Solve a task file and print a Gantt chart (or the spec's JSON).
    Schedule {
        file: PathBuf,
        /// Weight of the rejection term (0: pure makespan).
        #[arg(long, default_value_t = 1.0)]
        lambda: f64,
        /// Time limit in seconds.
        #[arg(long, default_value_t = 1.0)]
        time_limit: f64,
        /// Seconds per tick.
        #[arg(long, default_value_t = 1.0)]
        tick: f64,
        /// Solver: auto, exact or cp.
        #[arg(long, default_value = "auto")]
        solver: String,
        #[arg(long)]
        json: bool,
    },
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
}

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Solve the shipped cases and seeded random instances; print solve-time percentiles.
    Solver {
        /// Task files to add (default: tasks/case*.toml).
        files: Vec<PathBuf>,
        /// Random instances per size.
        #[arg(long, default_value_t = 50)]
        instances: usize,
        /// Sizes of the random instances.
        #[arg(long, value_delimiter = ',', default_value = "16,24,40")]
        sizes: Vec<usize>,
        #[arg(long, default_value_t = 1.0)]
        time_limit: f64,
        #[arg(long, default_value_t = 1.0)]
        lambda: f64,
        #[arg(long, default_value = "auto")]
        solver: String,
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
}

/// An error for the user, with the exit code it maps to.
#[derive(Debug)]
pub struct CliError {
    pub code: u8,
    pub message: String,
}

impl CliError {
    pub fn bad_input(message: impl Into<String>) -> Self {
        CliError {
            code: EXIT_BAD_INPUT,
            message: message.into(),
        }
    }
}

impl From<task::LoadError> for CliError {
    fn from(e: task::LoadError) -> Self {
        CliError::bad_input(e.to_string())
    }
}

pub fn run() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_BAD_INPUT } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match dispatch(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", e.message);
            ExitCode::from(e.code)
        }
    }
}

fn dispatch(command: Command) -> Result<(), CliError> {
    match command {
        Command::Check { files } => check(&files),
        _ => Err(CliError {
            code: 1,
            message: "not available yet".into(),
        }),
    }
}

/// Loads every file, prints a summary line for each good one and every error, and fails if
/// any file is bad.
fn check(files: &[PathBuf]) -> Result<(), CliError> {
    let mut bad = 0;
    for path in files {
        match task::load(path) {
            Ok(set) => println!(
                "{}: ok: {:?}, {} tasks ({} allocatable), {} edges, {} agents, {} resources, {} blocks",
                path.display(),
                set.name,
                set.tasks.len(),
                set.allocatable_count(),
                set.edge_count(),
                set.agents.len(),
                set.resources.len(),
                set.blocks.len()
            ),
            Err(e) => {
                eprintln!("error: {e}");
                bad += 1;
            }
        }
    }
    if bad > 0 {
        return Err(CliError::bad_input(format!(
            "{bad} of {} files failed to load",
            files.len()
        )));
    }
    Ok(())
}
