//! `tandem study --twin`: the physics study, one collaborative episode a seed (or robot-only
//! episodes with a recorded hand), its rows and its summary.

use std::path::Path;

use super::CliError;
use super::args::StudyArgs;
use crate::twin::study;

/// The most seeds one study runs: a few hours of two cores.
const MAX_SEEDS: u64 = 100_000;

pub fn run(file: &Path, args: &StudyArgs) -> Result<(), CliError> {
    if args.seeds == 0 || args.seeds > MAX_SEEDS {
        return Err(CliError::bad_input(format!(
            "--seeds {} is out of range [1, {MAX_SEEDS}]",
            args.seeds
        )));
    }
    if !(args.max_time.is_finite() && args.max_time > 0.0 && args.max_time <= 86_400.0) {
        return Err(CliError::bad_input(format!(
            "--max-time {} is out of range (0, 86400] s",
            args.max_time
        )));
    }
    let set = crate::task::load(file)?;
    let seeds: Vec<u64> = (0..args.seeds).collect();
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(args.seeds)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} twin episodes, eta {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let tick = || bar.inc(1);
    let started = std::time::Instant::now();
    let mode = args.safety.mode();
    let rows = match &args.human {
        None => study::run(&set, &seeds, args.max_time, mode, &tick)?,
        Some(spec) => {
            let Some(path) = spec.strip_prefix("recorded:") else {
                return Err(CliError::bad_input(format!(
                    "--human `{spec}`: the physics study takes recorded:PATH"
                )));
            };
            let config = crate::human::TrackingConfig::load(Path::new(
                crate::human::calibration::CELL_CONFIG,
            ))
            .map_err(|e| CliError::bad_input(e.to_string()))?;
            let recording = crate::human::recorded::RecordedSource::load(Path::new(path), config)
                .map_err(|e| CliError::bad_input(e.to_string()))?;
            let open = || -> Result<Box<dyn crate::human::HandSource + Send>, String> {
                Ok(Box::new(recording.clone()))
            };
            study::run_with_hand(&set, &seeds, args.max_time, mode, &open, &tick)
                .map_err(|message| CliError { code: 1, message })?
        }
    };
    bar.finish_and_clear();
    let table = study::write(&args.out, &rows).map_err(|e| CliError {
        code: 1,
        message: format!("{}: {e}", args.out.display()),
    })?;
    println!(
        "{} twin episodes of {} in {:.1} s of wall time; rows in {}",
        rows.len(),
        file.display(),
        started.elapsed().as_secs_f64(),
        args.out.join("episodes.csv").display()
    );
    print!("{table}");
    Ok(())
}
