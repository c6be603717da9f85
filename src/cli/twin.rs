//! `tandem run` (an episode in the physics twin) and `tandem bench twin`.

use std::path::Path;
use std::time::Instant;

use crate::human::live::LiveSource;
use crate::human::recorded::RecordedSource;
use crate::human::synthetic::WorkerConfig;
use crate::human::{HandSource, TrackingConfig};
use crate::robot::kinematics::{self, IkOptions};
use crate::robot::panda;
use crate::task;
use crate::twin::telemetry::{HandTrace, NoTelemetry, Tee, Telemetry};
use crate::twin::{self, TwinConfig, TwinReport};
use crate::viz;

use super::{CliError, ReplayArgs, RunArgs};

impl From<twin::TwinError> for CliError {
    fn from(e: twin::TwinError) -> Self {
        match e {
            twin::TwinError::NotRobotOnly(_) | twin::TwinError::NoRobot => {
                CliError::bad_input(e.to_string())
            }
            other => CliError {
                code: 1,
                message: other.to_string(),
            },
        }
    }
}

/// The hand source a `--human` argument names.
fn hand_source(spec: &str, cell: &Path) -> Result<(Box<dyn HandSource>, bool), CliError> {
    let config = TrackingConfig::load(cell).map_err(|e| CliError::bad_input(e.to_string()))?;
    let source_error = |e: crate::human::SourceError| CliError::bad_input(e.to_string());
    if let Some(path) = spec.strip_prefix("recorded:") {
        let source = RecordedSource::load(Path::new(path), config).map_err(source_error)?;
        return Ok((Box::new(source), false));
    }
    if spec == "live" || spec.starts_with("live:") {
        let address = spec
            .strip_prefix("live:")
            .filter(|a| !a.is_empty())
            .map_or_else(|| config.live_address.clone(), str::to_string);
        let source = LiveSource::bind(&address, config).map_err(source_error)?;
        return Ok((Box::new(source), true));
    }
    Err(CliError::bad_input(format!(
        "--human `{spec}`: expected recorded:PATH, live or live:ADDR"
    )))
}

/// `tandem run [FILE] [--robot-only] [--human SOURCE] [--rrd PATH | --connect [URL] | --no-rrd]`.
pub fn run(args: &RunArgs) -> Result<(), CliError> {
    let set = task::load(&args.file)?;
    let max_time = args.max_time;
    if !(max_time.is_finite() && max_time > 0.0) {
        return Err(CliError::bad_input(format!(
            "--max-time {max_time}: give a positive number of seconds"
        )));
    }
    let mut config = TwinConfig {
        seed: args.seed,
        max_time,
        journal: (!args.no_journal).then(|| args.journal.clone()),
        ..TwinConfig::default()
    };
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
    if let Some(speed) = args.speed
        && !(speed.is_finite() && speed > 0.0)
    {
        return Err(CliError::bad_input(format!(
            "--speed {speed}: give a positive factor of real time"
        )));
    }
    if !(args.console_hold.is_finite() && args.console_hold >= 0.0) {
        return Err(CliError::bad_input(format!(
            "--console-hold {}: give seconds, 0 or more",
            args.console_hold
        )));
    }
    config.pace = args.speed.or(args.console.as_ref().map(|_| 1.0));
    let (console, buttons) = match &args.console {
        Some(addr) => {
            let plays = human == "console" || real_worker;
            let (console, buttons) = start_console(args, addr, &set, plays)?;
            (Some(console), buttons)
        }
        None => (None, None),
    };
    let mut buttons = buttons;
    let mut feed = console
        .as_ref()
        .map(|c| crate::console::ConsoleFeed::new(c, &set));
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
    let mut recorder = match &sink {
        Some(sink) => Some(viz::Recorder::new(sink, &name).map_err(viz_error)?),
        None => None,
    };
    let mut trace = match &args.record_hand {
        Some(_) => {
            let config =
                TrackingConfig::load(&args.cell).map_err(|e| CliError::bad_input(e.to_string()))?;
            Some(HandTrace::new(config.calibration, 60.0))
        }
        None => None,
    };
    let mut none = NoTelemetry;
    let mut receivers: Vec<&mut dyn Telemetry> = Vec::new();
    if let Some(r) = recorder.as_mut() {
        receivers.push(r);
    }
    if let Some(t) = trace.as_mut() {
        receivers.push(t);
    }
    if let Some(f) = feed.as_mut() {
        receivers.push(f);
    }
    if receivers.is_empty() {
        receivers.push(&mut none);
    }
    let mut external = external_arm(&args.arm, &config)?;
    if external.as_ref().is_some_and(|(_, real_time)| *real_time) {
        // A real arm moves in real time; the twin cannot run ahead of it.
        config.pace = Some(1.0);
    }
    let mut tee = Tee(receivers);
    let telemetry: &mut dyn Telemetry = &mut tee;
    let arm = match external.as_mut() {
        Some((a, _)) => twin::ArmChoice::External(a.as_mut()),
        None => twin::ArmChoice::Sim,
    };
    let (report, kind) = if !args.robot_only {
        let rate = args.reaches_per_minute;
        if !(rate.is_finite() && rate >= 0.0) {
            return Err(CliError::bad_input(format!(
                "--reaches-per-minute {rate}: give a number of reaches per minute, 0 or more"
            )));
        }
        let worker = WorkerConfig {
            reaches_per_minute: rate,
            ..WorkerConfig::default()
        };
        let mut tracked = None;
        if real_worker {
            // Live poses arrive in wall time, so the episode must not run ahead of them.
            tracked = Some(hand_source(human, &args.cell)?.0);
            config.pace = Some(1.0);
        }
        let human = match (tracked.as_mut(), buttons.as_mut()) {
            (Some(hand), Some(b)) => twin::Human::Live(hand.as_mut(), b),
            (None, Some(b)) => twin::Human::Played(worker, b),
            _ => twin::Human::Worker(worker),
        };
        let report = twin::run_episode_on(&set, &config, human, arm, telemetry);
        (report, "collaborative episode")
    } else {
        let mut source = match args.human.as_deref() {
            Some(spec) if spec != "synthetic" => {
                let (source, live) = hand_source(spec, &args.cell)?;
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
        let report = twin::run_episode_on(&set, &config, human, arm, telemetry);
        (report, "robot-only episode")
    };
    drop(tee);
    if let Some(console) = console {
        console.end_presses();
        if let (Err(e), Some(f)) = (&report, feed.as_mut()) {
            f.failed(&e.to_string());
        }
        if args.console_hold > 0.0 {
            eprintln!(
                "console: the episode is over; the page stays up for {} s",
                args.console_hold
            );
            std::thread::sleep(std::time::Duration::from_secs_f64(args.console_hold));
        }
        console.close();
    }
    let report = report?;
    if let (Some(path), Some(trace)) = (&args.record_hand, &trace) {
        std::fs::write(path, trace.recording().to_csv()).map_err(|e| CliError {
            code: 1,
            message: format!("cannot write the hand recording {}: {e}", path.display()),
        })?;
    }
    if let Some(r) = recorder {
        r.close().map_err(viz_error)?;
        if let Some(viz::Sink::File(path)) = &sink
            && !args.json
        {
            eprintln!(
                "recording: {} (open it with `rerun {}`)",
                path.display(),
                path.display()
            );
        }
    }
    finish(&set.name, &report, args.json, kind)
}

/// An arm outside the twin, and whether it moves in real time.
type External = (Box<dyn crate::robot::driver::ExternalArm>, bool);

/// The arm an `--arm` argument names, if it is not the simulated one.
fn external_arm(spec: &str, config: &TwinConfig) -> Result<Option<External>, CliError> {
    use crate::robot::driver::Fault;
    use crate::robot::ideal_arm::IdealArm;
    if spec == "sim" {
        return Ok(None);
    }
    if spec == "ideal" || spec.starts_with("ideal:") {
        let mut arm = IdealArm::new(config.skills.home);
        if let Some(option) = spec.strip_prefix("ideal:") {
            let at = option
                .strip_prefix("fail-at=")
                .and_then(|t| t.parse::<f64>().ok())
                .filter(|t| t.is_finite() && *t >= 0.0)
                .ok_or_else(|| {
                    CliError::bad_input(format!(
                        "--arm {spec}: expected ideal or ideal:fail-at=SECONDS"
                    ))
                })?;
            arm = arm.fail_at(
                at,
                Fault::CommunicationLost(format!("the stand-in arm's link was cut at {at} s")),
            );
        }
        return Ok(Some((Box::new(arm), false)));
    }
    if let Some(address) = spec.strip_prefix("franka:") {
        return franka_arm(address).map(|a| Some((a, true)));
    }
    Err(CliError::bad_input(format!(
        "--arm `{spec}`: expected sim, franka:IP or ideal[:fail-at=SECONDS]"
    )))
}

#[cfg(feature = "franka")]
fn franka_arm(address: &str) -> Result<Box<dyn crate::robot::driver::ExternalArm>, CliError> {
    if address.is_empty() {
        return Err(CliError::bad_input(
            "--arm franka:IP needs the robot's address",
        ));
    }
    let arm = crate::robot::franka::FrankaArm::connect(address).map_err(|e| CliError {
        code: 1,
        message: format!("the Panda at {address}: {e}"),
    })?;
    Ok(Box::new(arm))
}

#[cfg(not(feature = "franka"))]
fn franka_arm(address: &str) -> Result<Box<dyn crate::robot::driver::ExternalArm>, CliError> {
    Err(CliError::bad_input(format!(
        "--arm franka:{address}: this tandem was built without the real arm's driver; build \
         it with `cargo run --release --features franka -- run --arm franka:{address}`"
    )))
}

/// Starts the console on `addr` and says where it is.
fn start_console(
    args: &RunArgs,
    addr: &str,
    set: &task::TaskSet,
    buttons: bool,
) -> Result<
    (
        crate::console::Console,
        Option<crate::human::buttons::ChannelButtons>,
    ),
    CliError,
> {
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
    let (console, buttons) = crate::console::Console::start(&config, set, buttons)
        .map_err(|e| CliError::bad_input(e.to_string()))?;
    eprintln!("console: {}", console.url());
    Ok((console, buttons))
}

fn viz_error(e: viz::VizError) -> CliError {
    CliError {
        code: 1,
        message: e.to_string(),
    }
}

/// Prints the report and turns an unfinished episode into a non-zero exit.
fn finish(name: &str, report: &TwinReport, json: bool, kind: &str) -> Result<(), CliError> {
    for note in &report.hand_notes {
        eprintln!("hand: {note}");
    }
    if json {
        let value = serde_json::to_value(report).map_err(|e| CliError::bad_input(e.to_string()))?;
        println!("{value}");
    } else {
        print!("{}", describe(name, report, kind));
    }
    if report.timed_out || report.tasks_done < report.tasks_total || report.stopped.is_some() {
        let why = match (&report.stopped, report.timed_out) {
            (Some(why), _) => format!(" ({why})"),
            (None, true) => " (time limit)".to_string(),
            (None, false) => String::new(),
        };
        return Err(CliError {
            code: 1,
            message: format!(
                "the episode ended with {} of {} tasks done{why}",
                report.tasks_done, report.tasks_total
            ),
        });
    }
    Ok(())
}

fn describe(name: &str, r: &TwinReport, kind: &str) -> String {
    let mut out = String::new();
    for line in &r.log {
        out.push_str(line);
        out.push('\n');
    }
    let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1} s"));
    out.push_str(&format!(
        "\n{name}: {kind}\n\
         makespan            {} (first plan {})\n\
         tasks done          {} of {}\n\
         blocks at goal      {} (off the table: {}); worst error {:.1} mm, {:.2} deg\n\
         grasp retries       {} (place retries {})\n\
         joint-limit use     {:.3} (position {:.3}, velocity {:.3}, torque {:.3})\n\
         re-plans            {}, rejections {}, undos {}\n\
         real-time factor    {:.1}x ({:.1} s simulated in {:.2} s)\n{}",
        opt(r.makespan_s),
        opt(r.planned_makespan_s),
        r.tasks_done,
        r.tasks_total,
        r.blocks_at_goal,
        r.blocks_off_table,
        r.worst_goal_distance_m * 1000.0,
        r.worst_goal_angle_deg,
        r.grasp_retries,
        r.place_retries,
        r.max_joint_limit_use,
        r.joint_position_use,
        r.joint_velocity_use,
        r.joint_torque_use,
        r.replans,
        r.rejections,
        r.undos,
        r.real_time_factor,
        r.sim_time_s,
        r.wall_s,
        match r.min_separation_m {
            Some(d) => format!(
                "hand                min separation {:.3} m; evaded {} times ({:.1} s); unknown {} ticks\n",
                d,
                r.evasions.len(),
                r.evasions.iter().map(|(a, b, _)| b - a).sum::<f64>(),
                r.hand_unknown_ticks
            ),
            None => String::new(),
        },
    ));
    if !r.tasks_by_agent.is_empty() {
        let by: Vec<String> = r
            .tasks_by_agent
            .iter()
            .map(|(a, n)| format!("{a} {n}"))
            .collect();
        out.push_str(&format!("tasks by agent      {}\n", by.join(", ")));
    }
    if !r.faults.is_empty() {
        out.push_str(&format!("faults              {}\n", r.faults.join("; ")));
    }
    if let Some(lag) = r.monitor_lag_rad {
        out.push_str(&format!(
            "monitor             the twin mirrored the arm within {lag:.4} rad\n"
        ));
    }
    if let Some(why) = &r.stopped {
        out.push_str(&format!("stopped             {why}\n"));
    }
    out
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// `tandem bench twin`: the 1 kHz cell's real-time factor, and IK solve times.
pub fn bench(file: &Path, runs: usize, ik_poses: usize) -> Result<(), CliError> {
    let set = task::load(file)?;
    let mut rtf = Vec::new();
    let mut step_us = Vec::new();
    let mut log_share = Vec::new();
    let mut rrd_mb = Vec::new();
    let mut rows = Vec::new();
    for seed in 0..runs as u64 {
        let config = TwinConfig {
            seed,
            ..TwinConfig::default()
        };
        let r = twin::run_robot_only(&set, &config)?;
        // The same episode again, recorded: the physics is deterministic, so the difference in
        // wall time is what logging costs.
        std::fs::create_dir_all("target/bench-twin").map_err(|e| CliError {
            code: 1,
            message: format!("target/bench-twin: {e}"),
        })?;
        let path = std::path::PathBuf::from(format!("target/bench-twin/seed{seed}.rrd"));
        let mut recorder =
            viz::Recorder::new(&viz::Sink::File(path.clone()), &set.name).map_err(viz_error)?;
        let started = Instant::now();
        let recorded = twin::run_episode_with(&set, &config, twin::Human::Absent, &mut recorder)?;
        recorder.close().map_err(viz_error)?;
        let wall_recorded = started.elapsed().as_secs_f64();
        let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        if recorded.makespan_s != r.makespan_s {
            eprintln!("seed {seed}: the recorded run differs from the plain one");
        }
        eprintln!(
            "seed {seed}: {:.1}x real time, {} of {} done; recorded: {:.1}x, {:.1} MB",
            r.real_time_factor,
            r.tasks_done,
            r.tasks_total,
            recorded.sim_time_s / wall_recorded,
            bytes as f64 / 1e6
        );
        step_us.push(r.wall_s / (r.sim_time_s / config.dt) * 1e6);
        rtf.push(r.real_time_factor);
        log_share.push(100.0 * (wall_recorded - r.wall_s).max(0.0) / wall_recorded);
        rrd_mb.push(bytes as f64 / 1e6);
        rows.push(r);
    }
    let mut arm = kinematics::Arm::panda();
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(7);
    let stats = kinematics::measure_ik(&mut arm, ik_poses, &mut rng, &IkOptions::default());
    let started = Instant::now();
    let mut fk = 0usize;
    while started.elapsed().as_millis() < 200 {
        let _ = arm.fk(&panda::Q_READY);
        fk += 1;
    }
    let fk_us = started.elapsed().as_secs_f64() / fk as f64 * 1e6;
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
            median(v.to_vec()),
            min,
            max
        );
    };
    row("real-time factor (x)", &rtf);
    row("wall time per 1 ms step (us)", &step_us);
    row("logging share of recorded wall time (%)", &log_share);
    row(
        &format!("recording size (MB), {} tasks", set.tasks.len()),
        &rrd_mb,
    );
    let makespans: Vec<f64> = rows.iter().filter_map(|r| r.makespan_s).collect();
    row("makespan (s)", &makespans);
    let limit_use: Vec<f64> = rows.iter().map(|r| r.max_joint_limit_use).collect();
    row("max joint-limit use", &limit_use);
    println!(
        "| IK solve (ms), {} random reachable poses | {:.3} | - | {:.3} (p90 {:.3}) |",
        ik_poses, stats.median_ms, stats.max_ms, stats.p90_ms
    );
    println!(
        "| IK success | {:.1} % | | |",
        100.0 * stats.successes as f64 / stats.poses.max(1) as f64
    );
    println!("| FK, flange and TCP (us) | {fk_us:.2} | | |");
    Ok(())
}

/// `tandem replay JOURNAL`: the journal's updates through a fresh executive; the same commands
/// must come out.
pub fn replay(args: &ReplayArgs) -> Result<(), CliError> {
    use crate::executive::journal::{self, JournalError};
    let bad = |e: JournalError| match e {
        JournalError::Io { .. } => CliError {
            code: 1,
            message: e.to_string(),
        },
        _ => CliError::bad_input(e.to_string()),
    };
    let log = journal::read(&args.journal).map_err(bad)?;
    let mut recorder = match &args.rrd {
        Some(path) => {
            let name = format!("{} seed {} (replayed)", log.set.name, log.header.seed);
            let mut r =
                viz::Recorder::new(&viz::Sink::File(path.clone()), &name).map_err(viz_error)?;
            r.start_schedule(&log.set);
            Some(r)
        }
        None => None,
    };
    let mut logged = 0;
    let result = journal::replay(&args.journal, &log, |executive, update| {
        let Some(r) = recorder.as_mut() else {
            return;
        };
        let new_entries: Vec<(f64, String)> = executive.log()[logged..]
            .iter()
            .map(|l| (l.time, crate::executive::Describe(&log.set, l).to_string()))
            .collect();
        logged = executive.log().len();
        let stats = executive.policy().stats();
        r.schedule_update(&twin::telemetry::ExecutiveView {
            time: update.now,
            // The twin's 1 ms steps.
            step: (update.now / TwinConfig::default().dt).round() as u64,
            set: &log.set,
            job: executive.job(),
            plan: executive.policy().plan(),
            tick: executive.policy().tick(),
            stats: &stats,
            new_entries: &new_entries,
            awaiting_done: &[],
        });
    })
    .map_err(bad)?;
    if let Some(r) = recorder {
        r.close().map_err(viz_error)?;
    }
    let same = result.divergence.is_none();
    if args.json {
        let divergence = result.divergence.as_ref().map(|d| {
            serde_json::json!({
                "line": d.line,
                "now": d.now,
                "recorded": d.recorded,
                "replayed": d.replayed,
            })
        });
        println!(
            "{}",
            serde_json::json!({
                "journal": args.journal.display().to_string(),
                "world": log.header.world,
                "seed": log.header.seed,
                "updates": result.updates,
                "recorded_updates": log.updates.len(),
                "commands": result.commands,
                "identical": same,
                "divergence": divergence,
            })
        );
    } else {
        println!(
            "{}: {} ({} seed {}), {} of {} updates replayed, {} commands",
            args.journal.display(),
            log.set.name,
            log.header.world,
            log.header.seed,
            result.updates,
            log.updates.len(),
            result.commands
        );
    }
    match result.divergence {
        None => {
            if !args.json {
                println!("identical: every update gave the recorded commands");
            }
            Ok(())
        }
        Some(d) => Err(CliError {
            code: 1,
            message: format!(
                "{}:{}: at {:.3} s the replay commands {:?}, the journal recorded {:?}",
                args.journal.display(),
                d.line,
                d.now,
                d.replayed,
                d.recorded
            ),
        }),
    }
}
