//! `tandem bench twin` and `tandem bench solver`: the measurements are the libraries'
//! ([`crate::twin::bench`], [`crate::bench`]); this makes the twin's recordings and prints the
//! tables.

use std::path::{Path, PathBuf};

use crate::scheduler::PlanParams;
use crate::twin::bench::{BenchError, Recording, TwinBench};
use crate::twin::telemetry::Telemetry;
use crate::{bench, task, viz};

use super::error::count_in_range;
use super::schedule::{check_lambda, solver_arg, time_limit_arg};
use super::{CliError, SolverArgs};
use crate::limits;

impl From<BenchError> for CliError {
    fn from(e: BenchError) -> Self {
        match e {
            BenchError::Twin(e) => e.into(),
            BenchError::Recording(message) => CliError { code: 1, message },
        }
    }
}

/// A benchmark episode's rerun recording, in `target/bench-twin/`.
struct RrdFile {
    recorder: viz::Recorder,
    path: PathBuf,
}

impl Recording for RrdFile {
    fn telemetry(&mut self) -> &mut dyn Telemetry {
        &mut self.recorder
    }

    fn path(&self) -> &Path {
        &self.path
    }

    fn close(self: Box<Self>) -> Result<(), String> {
        self.recorder.close().map_err(|e| e.to_string())
    }
}

fn rrd_file(set: &task::TaskSet, seed: u64) -> Result<Box<dyn Recording>, String> {
    std::fs::create_dir_all("target/bench-twin").map_err(|e| format!("target/bench-twin: {e}"))?;
    let path = PathBuf::from(format!("target/bench-twin/seed{seed}.rrd"));
    let recorder =
        viz::Recorder::new(&viz::Sink::File(path.clone()), &set.name).map_err(|e| e.to_string())?;
    Ok(Box::new(RrdFile { recorder, path }))
}

/// `tandem bench twin`: the 1 kHz cell's real-time factor, and IK solve times.
pub fn twin(file: &Path, runs: usize, ik_poses: usize) -> Result<(), CliError> {
    count_in_range(&limits::BENCH_RUNS, "--runs", runs as u64)?;
    count_in_range(&limits::IK_POSES, "--ik-poses", ik_poses as u64)?;
    let set = task::load(file)?;
    let measured = crate::twin::bench::run(
        &set,
        runs,
        ik_poses,
        &mut |seed| rrd_file(&set, seed),
        &mut |run| {
            let (seed, r) = (run.seed, &run.plain);
            if run.recorded_differs() {
                eprintln!("seed {seed}: the recorded run differs from the plain one");
            }
            eprintln!(
                "seed {seed}: {:.1}x real time, {} of {} done; recorded: {:.1}x, {:.1} MB",
                r.real_time_factor,
                r.tasks_done,
                r.tasks_total,
                run.recorded_real_time_factor(),
                run.recording_mb()
            );
        },
    )?;
    print_twin(&set, runs, ik_poses, &measured);
    Ok(())
}

/// The twin benchmark's table (markdown).
fn print_twin(set: &task::TaskSet, runs: usize, ik_poses: usize, measured: &TwinBench) {
    let column = |f: &dyn Fn(&crate::twin::bench::BenchRun) -> f64| -> Vec<f64> {
        measured.runs.iter().map(f).collect()
    };
    println!(
        "twin bench: {} ({} blocks), 1 kHz physics and control, {} runs, release build expected",
        set.name,
        set.blocks.len(),
        runs
    );
    println!("| measure | median | min | max |");
    println!("|---|---|---|---|");
    let row = |name: &str, v: &[f64]| {
        let min = v.iter().copied().fold(f64::INFINITY, f64::min);
        let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        println!(
            "| {name} | {:.2} | {:.2} | {:.2} |",
            crate::stats::median(v),
            min,
            max
        );
    };
    row(
        "real-time factor (x)",
        &column(&|r| r.plain.real_time_factor),
    );
    row("wall time per 1 ms step (us)", &column(&|r| r.step_us));
    row(
        "logging share of recorded wall time (%)",
        &column(&|r| r.logging_share_percent()),
    );
    row(
        &format!("recording size (MB), {} tasks", set.tasks.len()),
        &column(&|r| r.recording_mb()),
    );
    let makespans: Vec<f64> = measured
        .runs
        .iter()
        .filter_map(|r| r.plain.makespan_s)
        .collect();
    row("makespan (s)", &makespans);
    row(
        "max joint-limit use",
        &column(&|r| r.plain.max_joint_limit_use),
    );
    let ik = &measured.ik;
    println!(
        "| IK solve (ms), {} random reachable poses | {:.3} | - | {:.3} (p90 {:.3}) |",
        ik_poses, ik.median_ms, ik.max_ms, ik.p90_ms
    );
    println!(
        "| IK success | {:.1} % | | |",
        100.0 * ik.successes as f64 / ik.poses.max(1) as f64
    );
    println!("| FK, flange and TCP (us) | {:.2} | | |", measured.fk_us);
}

/// `tandem bench solver`: the shipped cases (or the given files) and seeded random instances.
pub fn solver(args: SolverArgs) -> Result<(), CliError> {
    let solver = solver_arg(&args.solver)?;
    let params = PlanParams {
        lambda: check_lambda(args.lambda)?,
        ..PlanParams::default()
    };
    let limit = time_limit_arg(args.time_limit)?;
    count_in_range(&limits::INSTANCES, "--instances", args.instances as u64)?;
    for &n in &args.sizes {
        count_in_range(&limits::INSTANCE_TASKS, "--sizes", n as u64)?;
    }
    let mut groups = bench::default_groups(&args.sizes, args.instances, args.seed);
    // The given files, or the shipped ones.
    let (name, files) = if args.files.is_empty() {
        ("shipped tasks/*.toml", shipped_task_files())
    } else {
        ("files", args.files)
    };
    if !files.is_empty() {
        let sets = files
            .iter()
            .map(|f| task::load(f))
            .collect::<Result<Vec<_>, _>>()?;
        groups.insert(
            0,
            bench::Group {
                name: name.into(),
                sets,
            },
        );
    }
    let mut rows = Vec::new();
    for g in &groups {
        let row = bench::run_group(g, solver.as_ref(), &params, args.planning, args.seed, limit)
            .map_err(CliError::bad_input)?;
        eprintln!("{}: done", g.name);
        rows.push(row);
    }
    println!(
        "solver {}, lambda {}, planning on {:?}, time limit {} s, single thread",
        solver.name(),
        params.lambda,
        args.planning,
        args.time_limit
    );
    print!("{}", bench::table(&rows));
    if rows.iter().any(|r| r.invalid > 0) {
        return Err(CliError {
            code: 1,
            message: "the validator rejected a schedule".into(),
        });
    }
    Ok(())
}

/// `tasks/*.toml` in the working directory, sorted; empty when there is none.
fn shipped_task_files() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir("tasks")
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}
