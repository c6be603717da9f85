//! The `tandem` command line. `main.rs` only calls [`run`].

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::scheduler::{self, PlanParams};
use crate::{bench, gantt, task};

mod simulate;
mod study;
mod twin;

/// Exit code for unusable input (bad task file, bad arguments).
pub const EXIT_BAD_INPUT: u8 = 2;

#[derive(Parser, Debug)]
#[command(
    name = "tandem",
    version,
    about = "Human-robot collaborative assembly: task files and the exact scheduler"
)]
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
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
        lambda: f64,
        /// Time limit in seconds.
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
        time_limit: f64,
        /// Seconds per tick.
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
        tick: f64,
        /// Solver: auto, exact or cp.
        #[arg(long, default_value = "auto")]
        solver: String,
        #[arg(long)]
        json: bool,
    },
    /// Run one episode of the paper's probabilistic simulation: the event log and a Gantt
    /// chart of the first plan against what happened.
    Simulate {
        /// A task file, or `case:N` for the study's case N (drawn with --dist-seed), which
        /// reproduces a study episode exactly.
        file: String,
        /// The dist_seed of `case:N`.
        #[arg(long, default_value_t = 0)]
        dist_seed: u64,
        /// cobos, cobos-paper, ra, md or da (cobos takes settings: cobos:estimate=q60:lambda=0).
        #[arg(long, default_value = "cobos")]
        method: String,
        /// Seed of the true durations and of the human's answers.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Seed of the planner's duration samples and the random baseline (default: --seed;
        /// equal seeds mean that a sampling planner sees the true durations, as in the paper).
        #[arg(long)]
        schedule_seed: Option<u64>,
        /// Seed of the answers (default: --seed).
        #[arg(long)]
        answer_seed: Option<u64>,
        /// Perfect knowledge of the answers: tasks the human would reject are robot-only.
        #[arg(long)]
        det_job: bool,
        /// How the shared area is granted: reservation (the paper's code) or first-ready.
        #[arg(long, value_enum, default_value = "reservation")]
        area: AreaArg,
        /// Human answer delay: paper (accept at once, a rejection costs one tick) or
        /// uniform (a whole number of seconds in [1, 10)).
        #[arg(long, value_enum, default_value = "paper")]
        response: ResponseArg,
        #[arg(long)]
        json: bool,
    },
    /// Run the paper's simulation study (or part K/N of it) in parallel; write episodes.csv,
    /// summary.csv and boxplot.png. A rerun skips episodes already in DIR/episodes.csv.
    Study(StudyArgs),
    /// Run an episode in the physics twin: the executive, the behavior tree and the simulated
    /// Panda at 1 kHz in the Rapier cell, recorded for the rerun viewer.
    Run(RunArgs),
    /// Replay an episode's journal through a fresh executive and check that it gives the same
    /// commands; exits 1 at the first that differs.
    Replay(ReplayArgs),
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
}

/// `tandem run`.
#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// The task file; the nine-brick wall by default.
    #[arg(default_value = "tasks/wall.toml")]
    pub file: PathBuf,
    /// The robot builds the job alone (every task must allow the robot).
    #[arg(long)]
    pub robot_only: bool,
    /// Seeds the block start jitter, the IK restarts and the simulated worker.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object instead of the log and summary.
    #[arg(long)]
    pub json: bool,
    /// The worker: `synthetic` (the default: a simulated worker who does the human's tasks),
    /// `console` (the simulated worker's hand, played from the console's buttons: you accept
    /// or reject each offer and say when each task is done; needs --console), `recorded:PATH` (CSV or JSON lines of tracker poses) or `live[:ADDR]` (JSON lines over
    /// UDP; ADDR defaults to assets/cell.toml's). A recorded or live hand does no tasks, so it
    /// goes with --robot-only; the robot evades it.
    #[arg(long, value_name = "SOURCE")]
    pub human: Option<String>,
    /// Give up after this much simulated time (s).
    #[arg(long, value_name = "SECONDS", default_value_t = 900.0)]
    pub max_time: f64,
    /// The cell config: tracker calibration, pose checks, live address.
    #[arg(long, value_name = "FILE", default_value = "assets/cell.toml")]
    pub cell: PathBuf,
    /// Write the rerun recording here.
    #[arg(long, value_name = "PATH", default_value = "episode.rrd", conflicts_with_all = ["connect", "no_rrd"])]
    pub rrd: PathBuf,
    /// Stream to a running rerun viewer instead of a file (default URL: the viewer's own,
    /// rerun+http://127.0.0.1:9876/proxy).
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = crate::viz::DEFAULT_CONNECT_URL)]
    pub connect: Option<String>,
    /// Record nothing.
    #[arg(long)]
    pub no_rrd: bool,
    /// How often the simulated worker, when idle, reaches into the shared storage for no task
    /// (per minute, at random times); the robot must evade each reach.
    #[arg(long, value_name = "N", default_value_t = 0.0)]
    pub reaches_per_minute: f64,
    /// Also write the hand's poses as the tracker would have given them (CSV at 60 Hz,
    /// through the inverse of assets/cell.toml's calibration), for `--human recorded:PATH`.
    #[arg(long, value_name = "PATH")]
    pub record_hand: Option<PathBuf>,
    /// Write the executive's journal here: every update's events in and commands out, as JSON
    /// lines, for `tandem replay`.
    #[arg(
        long,
        value_name = "PATH",
        default_value = "episode.jsonl",
        conflicts_with = "no_journal"
    )]
    pub journal: PathBuf,
    /// Write no journal.
    #[arg(long)]
    pub no_journal: bool,
    /// Serve the worker's console (a web page: Gantt chart, dependency graph, current tasks,
    /// buttons) on this address; 127.0.0.1:8080 when no address is given. Beyond loopback it
    /// needs --console-token. The episode then runs at --speed times real time.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8080")]
    pub console: Option<String>,
    /// The token the console requires on every request (default: $TANDEM_CONSOLE_TOKEN).
    /// Needed when --console listens beyond loopback.
    #[arg(long, value_name = "TOKEN")]
    pub console_token: Option<String>,
    /// Keep the console up this long after the episode ends (s), so the page shows the end.
    #[arg(long, value_name = "SECONDS", default_value_t = 10.0)]
    pub console_hold: f64,
    /// The arm: `sim` (the default: the twin's simulated Panda), `franka:IP` (the real Panda
    /// over FCI, built with `--features franka`; the twin mirrors its measured joints as the
    /// monitor, in real time) or `ideal[:fail-at=SECONDS]` (a stand-in that follows every
    /// trajectory exactly, mirrored the same way: the live cell's code path without hardware,
    /// optionally losing its connection at SECONDS).
    #[arg(long, value_name = "ARM", default_value = "sim")]
    pub arm: String,
    /// Keep simulated time at this many times wall time (default: 1 with --console or a live
    /// hand, as fast as possible otherwise).
    #[arg(long, value_name = "FACTOR")]
    pub speed: Option<f64>,
}

/// `tandem replay`.
#[derive(clap::Args, Debug, Clone)]
pub struct ReplayArgs {
    /// A journal written by `tandem run` (JSON lines).
    pub journal: PathBuf,
    /// Also record the replayed schedule (Gantt chart, graph, plots, log) for rerun here.
    #[arg(long, value_name = "PATH")]
    pub rrd: Option<PathBuf>,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Robot-only episodes of the 1 kHz physics twin: real-time factor and step cost, and IK
    /// solve times. Build with --release.
    Twin {
        #[arg(default_value = "tasks/bench16-robot.toml")]
        file: PathBuf,
        #[arg(long, default_value_t = 5)]
        runs: usize,
        #[arg(long, default_value_t = 1000)]
        ik_poses: usize,
    },
    /// Solve the shipped cases and seeded random instances; print solve-time percentiles.
    Solver {
        /// Task files to solve as a first group (default: the shipped tasks/*.toml).
        files: Vec<PathBuf>,
        /// Random instances per size.
        #[arg(long, default_value_t = 50)]
        instances: usize,
        /// Sizes of the random instances.
        #[arg(long, value_delimiter = ',', default_value = "16,24,40")]
        sizes: Vec<usize>,
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
        time_limit: f64,
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
        lambda: f64,
        #[arg(long, default_value = "auto")]
        solver: String,
        /// Plan on mixture means, or on one seeded sample per task and agent (the paper).
        #[arg(long, value_enum, default_value = "mean")]
        planning: bench::Planning,
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
}

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct StudyArgs {
    #[command(subcommand)]
    pub merge: Option<StudyCommand>,
    #[arg(long, value_delimiter = ',', default_value = "1,2,3,4,5,6,8")]
    pub cases: Vec<u8>,
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "cobos,cobos-paper,ra,md,da"
    )]
    pub methods: Vec<String>,
    /// dist_seed 0..N-1 (draws each case's task set).
    #[arg(long, default_value_t = 10)]
    pub dist_seeds: u64,
    /// schedule_seed 0..N-1 (the planner's samples and the random baseline).
    #[arg(long, default_value_t = 100)]
    pub schedule_seeds: u64,
    /// sim_seed 0..N-1 (the true durations and the answers); the paper uses 1.
    #[arg(long, default_value_t = 1)]
    pub sim_seeds: u64,
    #[arg(long, default_value = "study")]
    pub out: PathBuf,
    /// Run part K of N (K from 0), e.g. --shard $SLURM_ARRAY_TASK_ID/8.
    #[arg(long, default_value = "0/1")]
    pub shard: String,
    /// Wall-clock budget of one re-plan, in milliseconds.
    #[arg(long, default_value_t = 100.0)]
    pub budget_ms: f64,
    /// Search nodes per re-plan (0: no node limit); a node budget keeps results the same on
    /// every machine.
    #[arg(long, default_value_t = 10_000)]
    pub node_limit: u64,
    #[arg(long, value_enum, default_value = "reservation")]
    pub area: AreaArg,
    #[arg(long, value_enum, default_value = "paper")]
    pub response: ResponseArg,
    /// The normaliser: truth (the paper's code: the perfect-knowledge plan) or min-plan (the
    /// smallest det_job plan of cobos-paper over this grid's schedule seeds, as the reference
    /// table was measured).
    #[arg(long, value_enum, default_value = "truth")]
    pub bound: BoundArg,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Subcommand, Debug)]
pub enum StudyCommand {
    /// Combine the episodes.csv of several shard directories, then summarise and plot.
    Merge {
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        #[arg(long, default_value = "study")]
        out: PathBuf,
        /// Method order of the table and plot.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "cobos,cobos-paper,ra,md,da"
        )]
        methods: Vec<String>,
    },
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum AreaArg {
    Reservation,
    FirstReady,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum BoundArg {
    Truth,
    MinPlan,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum ResponseArg {
    Paper,
    Uniform,
}

fn world_config(area: AreaArg, response: ResponseArg) -> crate::sim::WorldConfig {
    crate::sim::WorldConfig {
        area: match area {
            AreaArg::Reservation => crate::sim::AreaRule::Reservation,
            AreaArg::FirstReady => crate::sim::AreaRule::FirstReady,
        },
        response: match response {
            ResponseArg::Paper => crate::sim::Response::Paper,
            ResponseArg::Uniform => crate::sim::Response::Uniform { min: 1, max: 10 },
        },
        ..Default::default()
    }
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
        Command::Study(args) => {
            if let Some(StudyCommand::Merge { dirs, out, methods }) = args.merge {
                return study::merge(&dirs, &out, &methods);
            }
            if let Some(n) = args.threads {
                // Only fails if a pool already exists, which keeps its size: harmless.
                let _ = rayon::ThreadPoolBuilder::new()
                    .num_threads(n.max(1))
                    .build_global();
            }
            let shard =
                crate::study::run::Shard::parse(&args.shard).map_err(CliError::bad_input)?;
            let grid = crate::study::run::Grid {
                cases: args.cases,
                methods: args.methods,
                dist_seeds: (0..args.dist_seeds).collect(),
                schedule_seeds: (0..args.schedule_seeds).collect(),
                sim_seeds: (0..args.sim_seeds).collect(),
                det_jobs: vec![true, false],
            };
            study::run(study::Options {
                grid,
                out: args.out,
                shard,
                world: world_config(args.area, args.response),
                budget: study::budget(args.budget_ms, args.node_limit)?,
                bound: match args.bound {
                    BoundArg::Truth => crate::study::Bound::Truth,
                    BoundArg::MinPlan => crate::study::Bound::MinPlan,
                },
                progress: !args.quiet,
            })
        }
        Command::Simulate {
            file,
            dist_seed,
            method,
            seed,
            schedule_seed,
            answer_seed,
            det_job,
            area,
            response,
            json,
        } => {
            let (set, tag) = simulate::task_set(&file, dist_seed)?;
            let mut world = world_config(area, response);
            // Agents named "human" go first, as in the paper's code.
            world.priority = crate::sim::methods::human_first(&set);
            simulate::run(simulate::Options {
                set,
                tag,
                origin: file,
                method: &method,
                seeds: crate::sim::Seeds {
                    dist: dist_seed,
                    schedule: schedule_seed.unwrap_or(seed),
                    sim: seed,
                    answer: answer_seed.unwrap_or(seed),
                },
                det_job,
                world,
                json,
            })
        }
        Command::Run(args) => twin::run(&args),
        Command::Replay(args) => twin::replay(&args),
        Command::Bench {
            what:
                BenchCommand::Twin {
                    file,
                    runs,
                    ik_poses,
                },
        } => twin::bench(&file, runs, ik_poses),
        Command::Bench {
            what:
                BenchCommand::Solver {
                    files,
                    instances,
                    sizes,
                    time_limit,
                    lambda,
                    solver,
                    planning,
                    seed,
                },
        } => {
            let solver = solver_arg(&solver)?;
            let params = PlanParams {
                lambda: check_lambda(lambda)?,
                ..PlanParams::default()
            };
            let limit = time_limit_arg(time_limit)?;
            let mut groups = bench::default_groups(&sizes, instances, seed);
            // The given files, or the shipped ones.
            let (name, files) = if files.is_empty() {
                ("shipped tasks/*.toml", shipped_task_files())
            } else {
                ("files", files)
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
                let row = bench::run_group(g, solver.as_ref(), &params, planning, seed, limit)
                    .map_err(CliError::bad_input)?;
                eprintln!("{}: done", g.name);
                rows.push(row);
            }
            println!(
                "solver {}, lambda {}, planning on {:?}, time limit {} s, single thread",
                solver.name(),
                params.lambda,
                planning,
                time_limit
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
        Command::Generate { case, seed, output } => {
            let set = task::generate::case(case, seed)
                .ok_or_else(|| CliError::bad_input(format!("unknown case {case} (1-8)")))?;
            let text = task::to_toml(&set);
            match output {
                Some(path) => std::fs::write(&path, text).map_err(|e| CliError {
                    code: 1,
                    message: format!("cannot write {}: {e}", path.display()),
                })?,
                None => print!("{text}"),
            }
            Ok(())
        }
        Command::Schedule {
            file,
            lambda,
            time_limit,
            tick,
            solver,
            json,
        } => schedule(&file, lambda, time_limit, tick, &solver, json),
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

/// Solves one file and prints the chart and summary, or the spec's JSON.
fn schedule(
    file: &std::path::Path,
    lambda: f64,
    time_limit: f64,
    tick: f64,
    solver: &str,
    json: bool,
) -> Result<(), CliError> {
    let set = task::load(file)?;
    let solver = solver_arg(solver)?;
    if !(tick.is_finite() && tick > 0.0) {
        return Err(CliError::bad_input(format!(
            "--tick must be a positive number of seconds, got {tick}"
        )));
    }
    let params = PlanParams {
        lambda: check_lambda(lambda)?,
        tick,
        ..PlanParams::default()
    };
    let problem = scheduler::Problem::new(&set, &params)
        .map_err(|e| CliError::bad_input(format!("{}: {e}", file.display())))?;
    let settings = scheduler::SolveSettings {
        time_limit: time_limit_arg(time_limit)?,
        incumbent: None,
        ..Default::default()
    };
    let solution = solver.solve(&problem, &settings);
    if let Some(s) = &solution.schedule
        && let Err(violations) = scheduler::validate(&problem, s)
    {
        return Err(CliError {
            code: 1,
            message: format!(
                "internal error: the solver returned an invalid schedule: {}",
                violations[0]
            ),
        });
    }
    if json {
        println!("{}", solution.to_json(&problem));
    } else {
        if let Some(s) = &solution.schedule {
            let bars: Vec<gantt::Bar> = s
                .tasks
                .iter()
                .zip(&problem.tasks)
                .map(|(t, pt)| gantt::Bar {
                    lane: t.agent,
                    bounds: [t.start, t.execution_start, t.completion_start, t.end],
                    label: pt.id.clone(),
                })
                .collect();
            print!("{}", gantt::render(&problem.agents, &bars, 100));
        }
        print_summary(&set, &problem, &solution);
    }
    match solution.status {
        scheduler::Status::Optimal | scheduler::Status::Feasible => Ok(()),
        scheduler::Status::Infeasible => Err(CliError {
            code: 1,
            message: format!("{}: no schedule satisfies the rules", file.display()),
        }),
        scheduler::Status::Unknown => Err(CliError {
            code: 1,
            message: format!(
                "{}: no schedule found within the time limit",
                file.display()
            ),
        }),
    }
}

fn print_summary(
    set: &task::TaskSet,
    problem: &scheduler::Problem,
    solution: &scheduler::Solution,
) {
    let per_agent: Vec<String> = problem
        .agents
        .iter()
        .enumerate()
        .map(|(a, name)| {
            let n = solution
                .schedule
                .iter()
                .flat_map(|s| &s.tasks)
                .filter(|t| t.agent == a)
                .count();
            format!("{name} {n}")
        })
        .collect();
    println!(
        "{}: {} tasks ({} allocatable), lambda {}, tick {} s",
        set.name,
        set.tasks.len(),
        set.allocatable_count(),
        problem.lambda,
        problem.tick
    );
    println!(
        "status {} | makespan {} | objective {} | lower bound {:.6} | gap {:.2} % | {:.2} ms ({}, {} nodes)",
        solution.status.name(),
        solution.makespan().map_or("-".into(), |m| m.to_string()),
        solution
            .objective_ticks()
            .map_or("-".into(), |o| format!("{o:.6}")),
        solution.lower_bound_ticks(),
        100.0 * solution.gap().unwrap_or(1.0),
        solution.solve_ms(),
        solution.solver,
        solution.stats.nodes
    );
    println!("tasks per agent: {}", per_agent.join(", "));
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

fn solver_arg(name: &str) -> Result<Box<dyn scheduler::Solver>, CliError> {
    scheduler::solver_by_name(name)
        .ok_or_else(|| CliError::bad_input(format!("unknown solver {name:?} (auto, exact, cp)")))
}

fn check_lambda(lambda: f64) -> Result<f64, CliError> {
    if lambda.is_finite() && lambda >= 0.0 {
        Ok(lambda)
    } else {
        Err(CliError::bad_input(format!(
            "--lambda must be finite and >= 0, got {lambda}"
        )))
    }
}

fn time_limit_arg(seconds: f64) -> Result<std::time::Duration, CliError> {
    std::time::Duration::try_from_secs_f64(seconds).map_err(|_| {
        CliError::bad_input(format!(
            "--time-limit must be a non-negative number of seconds, got {seconds}"
        ))
    })
}
