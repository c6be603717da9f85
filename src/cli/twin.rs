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
use crate::twin::{self, TwinConfig, TwinReport};

use super::CliError;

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
    if spec == "synthetic" {
        return Err(CliError::bad_input(
            "the synthetic worker is not built yet; use --human recorded:PATH or live[:ADDR]",
        ));
    }
    Err(CliError::bad_input(format!(
        "--human `{spec}`: expected recorded:PATH, live or live:ADDR"
    )))
}

/// `tandem run FILE --robot-only [--human SOURCE]`.
pub fn run(
    file: &Path,
    robot_only: bool,
    seed: u64,
    json: bool,
    human: Option<&str>,
    max_time: f64,
    cell: &Path,
) -> Result<(), CliError> {
    let set = task::load(file)?;
    if !(max_time.is_finite() && max_time > 0.0) {
        return Err(CliError::bad_input(format!(
            "--max-time {max_time}: give a positive number of seconds"
        )));
    }
    let mut config = TwinConfig {
        seed,
        max_time,
        ..TwinConfig::default()
    };
    if !robot_only {
        if human.is_some_and(|h| h != "synthetic") {
            return Err(CliError::bad_input(
                "a collaborative episode has the simulated worker (--human synthetic); a \
                 recorded or live hand does no tasks, so use it with --robot-only",
            ));
        }
        let report = twin::run_collaborative(&set, &config, WorkerConfig::default())?;
        return finish(&set.name, &report, json, "collaborative episode");
    }
    let mut source = match human {
        Some(spec) => {
            let (source, live) = hand_source(spec, cell)?;
            // Live poses arrive in wall time, so the episode must not run ahead of it.
            config.pace_real_time = live;
            Some(source)
        }
        None => None,
    };
    let hand = source.as_mut().map(|s| s.as_mut() as &mut dyn HandSource);
    let report = twin::run_robot_only_with(&set, &config, hand)?;
    finish(&set.name, &report, json, "robot-only episode")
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
    if report.timed_out || report.tasks_done < report.tasks_total {
        return Err(CliError {
            code: 1,
            message: format!(
                "the episode ended with {} of {} tasks done{}",
                report.tasks_done,
                report.tasks_total,
                if report.timed_out {
                    " (time limit)"
                } else {
                    ""
                }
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
    let mut rows = Vec::new();
    for seed in 0..runs as u64 {
        let config = TwinConfig {
            seed,
            ..TwinConfig::default()
        };
        let r = twin::run_robot_only(&set, &config)?;
        eprintln!(
            "seed {seed}: {:.1}x real time, {} of {} done",
            r.real_time_factor, r.tasks_done, r.tasks_total
        );
        step_us.push(r.wall_s / (r.sim_time_s / config.dt) * 1e6);
        rtf.push(r.real_time_factor);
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
