//! `tandem replay`: a journal through a fresh executive (the work is
//! [`crate::executive::replay`]); this prints what it found and records the replay for rerun.

use crate::executive::journal::JournalError;
use crate::executive::replay::{NewEntries, Replayer};
use crate::executive::{Executive, journal};
use crate::twin::{self, TwinConfig};
use crate::viz;

use super::twin::viz_error;
use super::{CliError, ReplayArgs};

/// A journal that cannot be read is an error of 1; one that does not parse or replay is bad
/// input.
fn journal_error(e: JournalError) -> CliError {
    match e {
        JournalError::Io { .. } => CliError {
            code: 1,
            message: e.to_string(),
        },
        _ => CliError::bad_input(e.to_string()),
    }
}

/// `tandem replay JOURNAL`: the journal's updates through a fresh executive; the same commands
/// must come out.
pub fn replay(args: &ReplayArgs) -> Result<(), CliError> {
    let replayer = Replayer::open(&args.journal).map_err(journal_error)?;
    let log = replayer.journal();
    let mut recorder = match &args.rrd {
        Some(path) => Some(ReplayRecorder::new(path, log)?),
        None => None,
    };
    let outcome = replayer
        .run(|executive, update| {
            if let Some(r) = recorder.as_mut() {
                r.update(&log.set, executive, update);
            }
        })
        .map_err(journal_error)?;
    if let Some(r) = recorder {
        r.recorder.close().map_err(viz_error)?;
    }
    if args.json {
        println!("{}", outcome.to_json());
    } else {
        println!("{}", outcome.summary());
    }
    match outcome.divergence_message() {
        None => {
            if !args.json {
                println!("identical: every update gave the recorded commands");
            }
            Ok(())
        }
        Some(message) => Err(CliError { code: 1, message }),
    }
}

/// The replayed schedule (Gantt chart, graph, plots, log) recorded for rerun.
struct ReplayRecorder {
    recorder: viz::Recorder,
    entries: NewEntries,
}

impl ReplayRecorder {
    fn new(path: &std::path::Path, log: &journal::Journal) -> Result<Self, CliError> {
        let name = format!("{} seed {} (replayed)", log.set.name, log.header.seed);
        let mut recorder =
            viz::Recorder::new(&viz::Sink::File(path.to_path_buf()), &name).map_err(viz_error)?;
        recorder.start_schedule(&log.set);
        Ok(ReplayRecorder {
            recorder,
            entries: NewEntries::default(),
        })
    }

    fn update(
        &mut self,
        set: &crate::task::TaskSet,
        executive: &Executive,
        update: &journal::Update,
    ) {
        let new_entries = self.entries.take(set, executive);
        let stats = executive.policy().stats();
        self.recorder
            .schedule_update(&twin::telemetry::ExecutiveView {
                time: update.now,
                // The twin's 1 ms steps.
                step: (update.now / TwinConfig::default().dt).round() as u64,
                set,
                job: executive.job(),
                plan: executive.policy().plan(),
                tick: executive.policy().tick(),
                stats: &stats,
                new_entries: &new_entries,
                awaiting_done: &[],
            });
    }
}
