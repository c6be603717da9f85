//! The `tandem` command line. `main.rs` only calls [`run`]; each command lives in its own
//! module, and the work itself in the library crates.

use std::process::ExitCode;

use clap::Parser;

mod args;
mod bench;
mod calibrate;
mod error;
mod replay;
mod schedule;
mod simulate;
mod study;
mod twin;
mod twin_study;

pub use args::{
    AreaArg, BenchCommand, BoundArg, CalibrateArgs, Cli, Command, ReplayArgs, ResponseArg, RunArgs,
    SimulateArgs, SolverArgs, StudyArgs, StudyCommand,
};
pub use error::{CliError, EXIT_BAD_INPUT};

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
        Command::Check { files } => schedule::check(&files),
        Command::Generate { case, seed, output } => schedule::generate(case, seed, output),
        Command::Schedule(args) => schedule::schedule(&args),
        Command::Simulate(args) => simulate::command(args),
        Command::Study(args) => study::command(args),
        Command::Run(args) => twin::run(&args),
        Command::Replay(args) => replay::replay(&args),
        Command::Calibrate(args) => calibrate::command(&args),
        Command::Bench {
            what:
                BenchCommand::Twin {
                    file,
                    runs,
                    ik_poses,
                },
        } => bench::twin(&file, runs, ik_poses),
        Command::Bench {
            what: BenchCommand::Solver(args),
        } => bench::solver(args),
    }
}
