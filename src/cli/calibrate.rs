//! `tandem calibrate FILE`: the robot's phase durations measured in the physics, printed
//! against the file's, and written back with `--write` (or to `--out`).

use std::fmt::Write as _;

use super::CliError;
use super::args::CalibrateArgs;
use super::error::{count_in_range, in_range};
use crate::limits::{MAX_TIME_S, Range};
use crate::twin::calibrate::{Calibration, calibrate};
use crate::twin::{TwinConfig, TwinError};

/// Seeds of one calibration: enough for a spread, few enough for minutes of two cores.
const SEEDS: Range = Range::new(1.0, 1000.0, "seeds");

pub fn command(args: &CalibrateArgs) -> Result<(), CliError> {
    let seeds = count_in_range(&SEEDS, "--seeds", args.seeds)?;
    let max_time = in_range(&MAX_TIME_S, "--max-time", args.max_time)?;
    let origin = args.file.display().to_string();
    let text = std::fs::read_to_string(&args.file)
        .map_err(|e| CliError::bad_input(format!("{origin}: {e}")))?;
    let set = crate::task::parse(&text, &origin)?;
    let config = TwinConfig {
        max_time,
        ..TwinConfig::default()
    };
    eprintln!("calibrate: {origin}, robot-only in the physics, seeds 0..{seeds}");
    let started = std::time::Instant::now();
    let calibration = calibrate(&set, 0..seeds, &config).map_err(|e| match e {
        TwinError::OutOfReach(_) | TwinError::CannotStandIn { .. } => {
            CliError::bad_input(format!("{origin}: {e}"))
        }
        e => CliError::from(e),
    })?;
    print!("{}", table(&calibration));
    eprintln!(
        "{} episodes in {:.1} s of wall time",
        seeds,
        started.elapsed().as_secs_f64()
    );
    for (seed, why) in &calibration.failed {
        eprintln!("seed {seed} left out: {why}");
    }
    let target = match (&args.out, args.write) {
        (Some(out), _) => Some(out.clone()),
        (None, true) => Some(args.file.clone()),
        (None, false) => None,
    };
    let Some(target) = target else {
        eprintln!("(not written: --write puts these into {origin}, --out PATH elsewhere)");
        return Ok(());
    };
    if calibration.failed.len() as u64 == seeds {
        return Err(CliError {
            code: 1,
            message: "no episode laid every brick; nothing to write".into(),
        });
    }
    let durations = calibration.robot_durations();
    let (out, _) = crate::task::edit::set_durations(&text, &origin, "robot", &durations)
        .map_err(|e| CliError::bad_input(e.to_string()))?;
    std::fs::write(&target, out)
        .map_err(|e| CliError::bad_input(format!("{}: {e}", target.display())))?;
    eprintln!(
        "wrote the robot's durations of {} tasks into {}",
        durations.len(),
        target.display()
    );
    Ok(())
}

/// The file's robot durations (means) against the measured ones (mean ± std), per task.
fn table(c: &Calibration) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<8} {:>9} {:>9} {:>9}   {:>13} {:>13} {:>13} {:>5}",
        "task", "file prep", "exec", "comp", "measured prep", "exec", "comp", "runs"
    );
    let cell = |m: Option<f64>| m.map_or("-".to_string(), |m| format!("{m:.2}"));
    for t in &c.tasks {
        let moments = t.moments();
        let measured = |p: usize| {
            if t.samples.is_empty() {
                "-".to_string()
            } else {
                format!("{:.2} ± {:.2}", moments[p].0, moments[p].1)
            }
        };
        let modelled = |p: usize| cell(t.modelled.map(|m| m[p]));
        let _ = writeln!(
            s,
            "{:<8} {:>9} {:>9} {:>9}   {:>13} {:>13} {:>13} {:>5}{}",
            t.task,
            modelled(0),
            modelled(1),
            modelled(2),
            measured(0),
            measured(1),
            measured(2),
            t.samples.len(),
            match (t.robot_allowed, t.laid) {
                (true, _) => "",
                (false, true) => "  (the human's task: measured, not written)",
                (false, false) => "  (the human's task, out of the robot's reach: not laid)",
            }
        );
    }
    if !c.makespans.is_empty() {
        let median = crate::stats::median(&c.makespans);
        let _ = writeln!(
            s,
            "robot-only makespan: median {median:.1} s over {} episodes",
            c.makespans.len()
        );
    }
    s
}
