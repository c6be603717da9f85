//! `tandem run`: an episode in the physics twin. The episode is the library's
//! ([`crate::twin`]); this turns the arguments into its config, chooses the worker and the
//! arm, opens the console and the recordings, and prints the report.

mod report;
mod sources;

use crate::console::{Console, ConsoleFeed};
use crate::human::HandSource;
use crate::human::buttons::ChannelButtons;
use crate::human::synthetic::WorkerConfig;
use crate::task::{self, TaskSet};
use crate::twin::telemetry::{HandTrace, NoTelemetry, Tee, Telemetry};
use crate::twin::{self, ArmChoice, TwinConfig, TwinError, TwinReport};
use crate::{limits, viz};

use super::error::in_range;
use super::{CliError, RunArgs};

/// The default job, built in so that `tandem run` works from any directory and after
/// `cargo install`; a file given on the command line replaces it.
pub const DEFAULT_TASK_FILE: &str = include_str!("../../tasks/wall.toml");
/// How the built-in job is named in messages.
pub const DEFAULT_TASK_ORIGIN: &str = "tasks/wall.toml (built in)";

/// The task file the arguments name, or the built-in job.
fn task_file(args: &RunArgs) -> Result<TaskSet, CliError> {
    Ok(match &args.file {
        Some(path) => task::load(path)?,
        None => task::parse(DEFAULT_TASK_FILE, DEFAULT_TASK_ORIGIN)?,
    })
}

impl From<TwinError> for CliError {
    fn from(e: TwinError) -> Self {
        match e {
            TwinError::NotRobotOnly(_)
            | TwinError::NoRobot
            | TwinError::NoHuman
            | TwinError::NoBlock { .. }
            | TwinError::CannotStandIn { .. } => CliError::bad_input(e.to_string()),
            TwinError::OutOfReach(_) => CliError::bad_input(format!(
                "{e}; move it closer to the robot, or let only the human do its task"
            )),
            other => CliError {
                code: 1,
                message: other.to_string(),
            },
        }
    }
}

pub(super) fn viz_error(e: viz::VizError) -> CliError {
    // A mesh folder the user named ($TANDEM_PANDA_MESHES) is input like any other: 2.
    let code = if matches!(e, viz::VizError::Meshes { .. }) {
        2
    } else {
        1
    };
    CliError {
        code,
        message: e.to_string(),
    }
}

/// `tandem run [FILE] [--robot-only] [--human SOURCE] [--rrd PATH | --connect [URL] | --no-rrd]`.
pub fn run(args: &RunArgs) -> Result<(), CliError> {
    let set = task_file(args)?;
    let worker = check_args(args)?;
    // A cell config given is checked now, even if this episode would not read it.
    if args.cell.is_some() {
        sources::cell_config(args.cell.as_deref())?;
    }
    let mut config = twin_config(args);
    let (console, mut buttons) = open_console(args, &set, &worker)?;
    let mut outputs = Outputs::open(args, &set, console.as_ref())?;
    let mut external = sources::external_arm(&args.arm, &config)?;
    if external.as_ref().is_some_and(|(_, real_time)| *real_time) {
        // A real arm moves in real time; the twin cannot run ahead of it.
        config.pace = Some(1.0);
    }
    let mut tee = outputs.tee();
    let arm = match external.as_mut() {
        Some((a, _)) => ArmChoice::External(a.as_mut()),
        None => ArmChoice::Sim,
    };
    let (report, kind) = if !args.robot_only {
        let report = collaborative(
            args,
            &worker,
            &mut config,
            &set,
            buttons.as_mut(),
            arm,
            &mut tee,
        )?;
        (report, "collaborative episode")
    } else {
        let report = robot_only(args, &mut config, &set, arm, &mut tee)?;
        (report, "robot-only episode")
    };
    drop(tee);
    if let Some(console) = console {
        close_console(console, outputs.feed.as_mut(), &report, args.console_hold);
    }
    let report = report?;
    outputs.close(args)?;
    report::finish(&set.name, &report, args.json, kind)
}

/// Who works beside the robot, as `--human` and `--robot-only` say.
struct Worker<'a> {
    /// The `--human` argument, `synthetic` when it is not given.
    spec: &'a str,
    /// A real worker in a collaborative episode: the hand from the tracker, the answers and
    /// "done" from the console.
    real: bool,
}

/// Checks the arguments that need no file or device, in the order their errors are reported.
fn check_args(args: &RunArgs) -> Result<Worker<'_>, CliError> {
    in_range(&limits::MAX_TIME_S, "--max-time", args.max_time)?;
    in_range(
        &limits::REACHES_PER_MINUTE,
        "--reaches-per-minute",
        args.reaches_per_minute,
    )?;
    if let Some(speed) = args.speed {
        in_range(&limits::SPEED, "--speed", speed)?;
    }
    in_range(&limits::CONSOLE_HOLD_S, "--console-hold", args.console_hold)?;
    let human = args.human.as_deref().unwrap_or("synthetic");
    let live_human = human == "live" || human.starts_with("live:");
    let collaborative_worker = human == "synthetic" || human == "console" || live_human;
    if !(args.robot_only || collaborative_worker) {
        return Err(CliError::bad_input(
            "a collaborative episode has the simulated worker (--human synthetic, or console \
             to play it) or a real one (--human live[:ADDR]); a recorded hand does no tasks, so \
             use it with --robot-only",
        ));
    }
    if human == "console" && (args.robot_only || args.console.is_none()) {
        return Err(CliError::bad_input(
            "--human console plays the worker from the console's buttons: it needs --console \
             and a collaborative episode (no --robot-only)",
        ));
    }
    // A real worker in a collaborative episode answers and says "done" on the console.
    let real_worker = live_human && !args.robot_only;
    if real_worker && args.console.is_none() {
        return Err(CliError::bad_input(
            "--human live in a collaborative episode is a real worker, whose answers and \
             \"done\" come from the console: add --console (or use --robot-only for a hand \
             that does no tasks)",
        ));
    }
    Ok(Worker {
        spec: human,
        real: real_worker,
    })
}

/// The episode's settings; a live hand or a real arm later pins the pace to real time.
fn twin_config(args: &RunArgs) -> TwinConfig {
    TwinConfig {
        seed: args.seed,
        max_time: args.max_time,
        journal: (!args.no_journal).then(|| args.journal.clone()),
        // The console runs the episode at --speed, real time by default.
        pace: args.speed.or(args.console.as_ref().map(|_| 1.0)),
        safety: crate::twin::safety::SafetyParams {
            mode: args.safety.mode(),
            ..crate::twin::safety::SafetyParams::default()
        },
        ..TwinConfig::default()
    }
}

/// The console, if `--console` asks for it, and its buttons if a person plays the worker.
fn open_console(
    args: &RunArgs,
    set: &TaskSet,
    worker: &Worker,
) -> Result<(Option<Console>, Option<ChannelButtons>), CliError> {
    match &args.console {
        Some(addr) => {
            let plays = worker.spec == "console" || worker.real;
            let (console, buttons) = start_console(args, addr, set, plays)?;
            Ok((Some(console), buttons))
        }
        None => Ok((None, None)),
    }
}

/// Starts the console on `addr` and says where it is.
fn start_console(
    args: &RunArgs,
    addr: &str,
    set: &TaskSet,
    buttons: bool,
) -> Result<(Console, Option<ChannelButtons>), CliError> {
    let addr: std::net::SocketAddr = addr.parse().map_err(|e| {
        CliError::bad_input(format!(
            "--console {addr}: give an address like 127.0.0.1:8080 ({e})"
        ))
    })?;
    let token = args
        .console_token
        .clone()
        .or_else(|| std::env::var("TANDEM_CONSOLE_TOKEN").ok())
        .filter(|t| !t.is_empty());
    let config = crate::console::ConsoleConfig { addr, token };
    let (console, buttons) =
        Console::start(&config, set, buttons).map_err(|e| CliError::bad_input(e.to_string()))?;
    eprintln!("console: {}", console.url());
    Ok((console, buttons))
}

/// A collaborative episode: the simulated worker, played from the console's buttons, or a
/// real worker (live hand, console buttons).
fn collaborative(
    args: &RunArgs,
    worker: &Worker,
    config: &mut TwinConfig,
    set: &TaskSet,
    buttons: Option<&mut ChannelButtons>,
    arm: ArmChoice,
    telemetry: &mut dyn Telemetry,
) -> Result<Result<TwinReport, TwinError>, CliError> {
    let simulated = WorkerConfig {
        // In range: `check_args` saw it.
        reaches_per_minute: args.reaches_per_minute,
        ..WorkerConfig::default()
    };
    let mut tracked = None;
    if worker.real {
        // Live poses arrive in wall time, so the episode must not run ahead of them.
        tracked = Some(sources::hand_source(worker.spec, args.cell.as_deref())?.0);
        config.pace = Some(1.0);
    }
    let human = match (tracked.as_mut(), buttons) {
        (Some(hand), Some(b)) => twin::Human::Live(hand.as_mut(), b),
        (None, Some(b)) => twin::Human::Played(simulated, b),
        _ => twin::Human::Worker(simulated),
    };
    Ok(twin::run_episode_on(set, config, human, arm, telemetry))
}

/// A robot-only episode, alone or around a recorded or live hand that does no tasks.
fn robot_only(
    args: &RunArgs,
    config: &mut TwinConfig,
    set: &TaskSet,
    arm: ArmChoice,
    telemetry: &mut dyn Telemetry,
) -> Result<Result<TwinReport, TwinError>, CliError> {
    let mut source = match args.human.as_deref() {
        Some(spec) if spec != "synthetic" => {
            let (source, live) = sources::hand_source(spec, args.cell.as_deref())?;
            // Live poses arrive in wall time, so the episode must not run ahead of it.
            if live {
                config.pace = Some(1.0);
            }
            Some(source)
        }
        Some(_) => {
            return Err(CliError::bad_input(
                "--robot-only has no worker doing tasks; give --human recorded:PATH or \
                 live[:ADDR] for a hand to evade, or leave --human out",
            ));
        }
        None => None,
    };
    let human = match source.as_mut() {
        Some(s) => twin::Human::Hand(s.as_mut() as &mut dyn HandSource),
        None => twin::Human::Absent,
    };
    Ok(twin::run_episode_on(set, config, human, arm, telemetry))
}

/// Ends the console's buttons, shows a failure on the page, keeps the page up for `hold`
/// seconds, and closes it.
fn close_console(
    console: Console,
    feed: Option<&mut ConsoleFeed>,
    report: &Result<TwinReport, TwinError>,
    hold: f64,
) {
    console.end_presses();
    if let (Err(e), Some(f)) = (report, feed) {
        f.failed(&e.to_string());
    }
    if hold > 0.0 {
        eprintln!("console: the episode is over; the page stays up for {hold} s");
        std::thread::sleep(std::time::Duration::from_secs_f64(hold));
    }
    console.close();
}

/// Where the episode's telemetry goes: the rerun recording, the hand's trace
/// (`--record-hand`) and the console's feed.
struct Outputs {
    sink: Option<viz::Sink>,
    recorder: Option<viz::Recorder>,
    trace: Option<HandTrace>,
    feed: Option<ConsoleFeed>,
    none: NoTelemetry,
}

impl Outputs {
    fn open(args: &RunArgs, set: &TaskSet, console: Option<&Console>) -> Result<Self, CliError> {
        let feed = console.map(|c| ConsoleFeed::new(c, set));
        let sink = if args.no_rrd {
            None
        } else if let Some(url) = &args.connect {
            Some(viz::Sink::Connect(url.clone()))
        } else {
            Some(viz::Sink::File(args.rrd.clone()))
        };
        let name = format!(
            "{} seed {}{}",
            set.name,
            args.seed,
            if args.robot_only { " (robot only)" } else { "" }
        );
        let recorder = match &sink {
            Some(sink) => Some(viz::Recorder::new(sink, &name).map_err(viz_error)?),
            None => None,
        };
        let trace = match &args.record_hand {
            Some(_) => {
                let config = sources::cell_config(args.cell.as_deref())?;
                Some(HandTrace::new(config.calibration, 60.0))
            }
            None => None,
        };
        Ok(Outputs {
            sink,
            recorder,
            trace,
            feed,
            none: NoTelemetry,
        })
    }

    /// Every output at once (nothing, if there is none).
    fn tee(&mut self) -> Tee<'_> {
        let mut receivers: Vec<&mut dyn Telemetry> = Vec::new();
        if let Some(r) = self.recorder.as_mut() {
            receivers.push(r);
        }
        if let Some(t) = self.trace.as_mut() {
            receivers.push(t);
        }
        if let Some(f) = self.feed.as_mut() {
            receivers.push(f);
        }
        if receivers.is_empty() {
            receivers.push(&mut self.none);
        }
        Tee(receivers)
    }

    /// Writes the hand's trace and closes the recording.
    fn close(self, args: &RunArgs) -> Result<(), CliError> {
        if let (Some(path), Some(trace)) = (&args.record_hand, &self.trace) {
            std::fs::write(path, trace.recording().to_csv()).map_err(|e| CliError {
                code: 1,
                message: format!("cannot write the hand recording {}: {e}", path.display()),
            })?;
        }
        if let Some(r) = self.recorder {
            r.close().map_err(viz_error)?;
            if let Some(viz::Sink::File(path)) = &self.sink
                && !args.json
            {
                eprintln!(
                    "recording: {} (open it with `rerun {}`)",
                    path.display(),
                    path.display()
                );
            }
        }
        Ok(())
    }
}
