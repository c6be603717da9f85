//! The command line's arguments: clap's structs, one per command or group of flags.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use crate::bench;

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
    Schedule(ScheduleArgs),
    /// Run one episode of the paper's probabilistic simulation: the event log and a Gantt
    /// chart of the first plan against what happened.
    Simulate(SimulateArgs),
    /// Run the paper's simulation study (or part K/N of it) in parallel; write episodes.csv,
    /// summary.csv and boxplot.png. A rerun skips episodes already in DIR/episodes.csv.
    Study(StudyArgs),
    /// Run an episode in the physics twin: the executive, the behavior tree and the simulated
    /// Panda at 1 kHz in the Rapier cell, recorded for the rerun viewer.
    Run(RunArgs),
    /// Replay an episode's journal through a fresh executive and check that it gives the same
    /// commands; exits 1 at the first that differs.
    Replay(ReplayArgs),
    /// Measure the robot's phase durations in the physics: run FILE robot-only over --seeds
    /// seeds, print what the file says against what the robot took, and with --write put the
    /// measured durations into FILE (or --out), keeping everything else as it is.
    Calibrate(CalibrateArgs),
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
}

/// `tandem schedule`.
#[derive(clap::Args, Debug, Clone)]
pub struct ScheduleArgs {
    pub file: PathBuf,
    /// Weight of the rejection term (0: pure makespan).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub lambda: f64,
    /// Time limit in seconds.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub time_limit: f64,
    /// Seconds per tick.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub tick: f64,
    /// Solver: auto, exact or cp.
    #[arg(long, default_value = "auto")]
    pub solver: String,
    /// Also execute the plan as it stands (no re-planning) in N episodes of the file's
    /// model, and print the p10, p50 and p90 of the makespans it gives.
    #[arg(long, value_name = "N")]
    pub robustness: Option<u64>,
    #[arg(long)]
    pub json: bool,
}

/// `tandem calibrate`.
#[derive(clap::Args, Debug, Clone)]
pub struct CalibrateArgs {
    pub file: PathBuf,
    /// Robot-only episodes, seeds 0..N-1 (the blocks' start jitter and the IK restarts differ).
    #[arg(long, default_value_t = 10)]
    pub seeds: u64,
    /// Write the measured robot durations into FILE.
    #[arg(long, conflicts_with = "out")]
    pub write: bool,
    /// Write FILE with the measured robot durations here instead.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Simulated seconds after which an episode gives up.
    #[arg(long, default_value_t = 600.0, allow_negative_numbers = true)]
    pub max_time: f64,
}

/// `tandem simulate`.
#[derive(clap::Args, Debug, Clone)]
pub struct SimulateArgs {
    /// A task file, or `case:N` for the study's case N (drawn with --dist-seed), which
    /// reproduces a study episode exactly.
    pub file: String,
    /// The dist_seed of `case:N`.
    #[arg(long, default_value_t = 0)]
    pub dist_seed: u64,
    /// cobos, cobos-paper, ra, md or da (cobos takes settings: cobos:estimate=q60:lambda=0).
    #[arg(long, default_value = "cobos")]
    pub method: String,
    /// Seed of the true durations and of the human's answers.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Seed of the planner's duration samples and the random baseline (default: --seed;
    /// equal seeds mean that a sampling planner sees the true durations, as in the paper).
    #[arg(long)]
    pub schedule_seed: Option<u64>,
    /// Seed of the answers (default: --seed).
    #[arg(long)]
    pub answer_seed: Option<u64>,
    /// Perfect knowledge of the answers: tasks the human would reject are robot-only.
    #[arg(long)]
    pub det_job: bool,
    /// Take the realised durations and the human's answers (and, if it has one, the planner's
    /// sample) from this JSON file instead of drawing them (docs/study.md, "Paired runs").
    #[arg(long, value_name = "TRUTH.json")]
    pub truth: Option<PathBuf>,
    /// How the shared area is granted: reservation (the paper's code) or first-ready.
    #[arg(long, value_enum, default_value = "reservation")]
    pub area: AreaArg,
    /// Human answer delay: paper (accept at once, a rejection costs one tick) or
    /// uniform (a whole number of seconds in [1, 10)).
    #[arg(long, value_enum, default_value = "paper")]
    pub response: ResponseArg,
    #[arg(long)]
    pub json: bool,
}

/// `tandem run`.
#[derive(clap::Args, Debug, Clone)]
pub struct RunArgs {
    /// The task file; by default the nine-brick wall (tasks/wall.toml), built into the binary.
    pub file: Option<PathBuf>,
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
    /// goes with --robot-only; the robot keeps clear of it.
    #[arg(long, value_name = "SOURCE")]
    pub human: Option<String>,
    /// Give up after this much simulated time (s).
    #[arg(long, value_name = "SECONDS", default_value_t = 900.0)]
    pub max_time: f64,
    /// The cell config: tracker calibration, pose checks, live address (default:
    /// assets/cell.toml, built into the binary).
    #[arg(long, value_name = "FILE")]
    pub cell: Option<PathBuf>,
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
    /// How the robot keeps clear of the hand: scale (the default: speed scaled with the
    /// separation, a protective stop at the protective distance of a robot at rest) or evade
    /// (the paper's rule: full speed, an evasion when the hand is within the protective
    /// distance).
    #[arg(long, value_enum, default_value = "scale")]
    pub safety: SafetyArg,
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
    Solver(SolverArgs),
}

/// `tandem bench solver`.
#[derive(clap::Args, Debug, Clone)]
pub struct SolverArgs {
    /// Task files to solve as a first group (default: the shipped tasks/*.toml).
    pub files: Vec<PathBuf>,
    /// Random instances per size.
    #[arg(long, default_value_t = 50)]
    pub instances: usize,
    /// Sizes of the random instances.
    #[arg(long, value_delimiter = ',', default_value = "16,24,40")]
    pub sizes: Vec<usize>,
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub time_limit: f64,
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub lambda: f64,
    #[arg(long, default_value = "auto")]
    pub solver: String,
    /// Plan on mixture means, or on one seeded sample per task and agent (the paper).
    #[arg(long, value_enum, default_value = "mean")]
    pub planning: bench::Planning,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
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
    /// Wall-clock cap of one re-plan, in milliseconds: a safety net behind --node-limit (the
    /// study says how many re-plans it stopped).
    #[arg(long, default_value_t = 10_000.0)]
    pub budget_ms: f64,
    /// Search nodes per re-plan (0: no node limit, and results depend on the machine); the
    /// node limit ends each re-plan, so results are the same on every machine.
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
    /// The physics study instead: collaborative episodes of FILE (default tasks/wall.toml) in
    /// the twin, one per seed (`--seeds`), written to --out as episodes.csv and summary.csv.
    #[arg(long, value_name = "FILE", num_args = 0..=1, default_missing_value = "tasks/wall.toml")]
    pub twin: Option<PathBuf>,
    /// With --twin: seeds 0..N-1.
    #[arg(long, default_value_t = 100)]
    pub seeds: u64,
    /// With --twin: robot-only episodes with this hand instead of the simulated worker
    /// (recorded:PATH).
    #[arg(long)]
    pub human: Option<String>,
    /// With --twin: simulated seconds after which an episode gives up.
    #[arg(long, default_value_t = 300.0)]
    pub max_time: f64,
    /// With --twin: how the robot keeps clear of the hand (see `tandem run --help`).
    #[arg(long, value_enum, default_value = "scale")]
    pub safety: SafetyArg,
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

pub(super) fn world_config(area: AreaArg, response: ResponseArg) -> crate::sim::WorldConfig {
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

/// `--safety`: the speed and separation monitor's mode.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SafetyArg {
    Evade,
    Scale,
}

impl SafetyArg {
    pub fn mode(self) -> crate::twin::safety::SafetyMode {
        match self {
            SafetyArg::Evade => crate::twin::safety::SafetyMode::Evade,
            SafetyArg::Scale => crate::twin::safety::SafetyMode::Scale,
        }
    }
}
