//! Checking a journal: read it ([`journal::read`]), feed its updates through a fresh executive
//! ([`journal::replay`]) and say whether the same commands came out, and if not, at which line
//! they first differ. `tandem replay` prints what [`Outcome`] says; a recording of the replay
//! takes each update's new log lines from [`NewEntries`].

use std::path::Path;

use serde_json::{Value, json};

use super::journal::{self, Journal, JournalError, Update};
use super::{Describe, Executive};
use crate::task::TaskSet;

/// A journal read back, ready to replay.
#[derive(Clone, Debug)]
pub struct Replayer<'a> {
    path: &'a Path,
    journal: Journal,
}

impl<'a> Replayer<'a> {
    /// Reads the journal at `path`.
    pub fn open(path: &'a Path) -> Result<Self, JournalError> {
        Ok(Replayer {
            path,
            journal: journal::read(path)?,
        })
    }

    pub fn journal(&self) -> &Journal {
        &self.journal
    }

    /// Feeds every update through a fresh executive up to the first whose commands differ
    /// from the recorded ones; `each` sees every replayed update.
    pub fn run(&self, each: impl FnMut(&Executive, &Update)) -> Result<Outcome<'_>, JournalError> {
        let replay = journal::replay(self.path, &self.journal, each)?;
        Ok(Outcome {
            path: self.path,
            journal: &self.journal,
            replay,
        })
    }
}

/// What replaying a journal found.
#[derive(Clone, Debug)]
pub struct Outcome<'a> {
    pub path: &'a Path,
    pub journal: &'a Journal,
    pub replay: journal::Replay,
}

impl Outcome<'_> {
    /// Every update gave the recorded commands.
    pub fn identical(&self) -> bool {
        self.replay.divergence.is_none()
    }

    /// One JSON object: the journal, how much was replayed, and where it diverged.
    pub fn to_json(&self) -> Value {
        let (log, result) = (self.journal, &self.replay);
        let divergence = result.divergence.as_ref().map(|d| {
            json!({
                "line": d.line,
                "now": d.now,
                "recorded": d.recorded,
                "replayed": d.replayed,
                "solves": d.solves.as_ref().map(|(r, p)| json!({"recorded": r, "replayed": p})),
            })
        });
        json!({
            "journal": self.path.display().to_string(),
            "world": log.header.world,
            "seed": log.header.seed,
            "updates": result.updates,
            "recorded_updates": log.updates.len(),
            "commands": result.commands,
            "identical": self.identical(),
            "divergence": divergence,
        })
    }

    /// One line: the journal, its task set and run, and how much was replayed.
    pub fn summary(&self) -> String {
        let (log, result) = (self.journal, &self.replay);
        format!(
            "{}: {} ({} seed {}), {} of {} updates replayed, {} commands",
            self.path.display(),
            log.set.name,
            log.header.world,
            log.header.seed,
            result.updates,
            log.updates.len(),
            result.commands
        )
    }

    /// Where the replay's commands first differ from the journal's, as `PATH:LINE: ...`.
    pub fn divergence_message(&self) -> Option<String> {
        self.replay.divergence.as_ref().map(|d| match &d.solves {
            Some((recorded, replayed)) => format!(
                "{}:{}: at {:.3} s the replay's solves ended {:?}, the journal recorded {:?}",
                self.path.display(),
                d.line,
                d.now,
                replayed,
                recorded
            ),
            None => format!(
                "{}:{}: at {:.3} s the replay commands {:?}, the journal recorded {:?}",
                self.path.display(),
                d.line,
                d.now,
                d.replayed,
                d.recorded
            ),
        })
    }
}

/// The executive's log lines since the last call, described with the task set's names: what a
/// recording shows after each update.
#[derive(Clone, Debug, Default)]
pub struct NewEntries {
    seen: usize,
}

impl NewEntries {
    pub fn take(&mut self, set: &TaskSet, executive: &Executive) -> Vec<(f64, String)> {
        let entries = executive.log()[self.seen..]
            .iter()
            .map(|l| (l.time, Describe(set, l).to_string()))
            .collect();
        self.seen = executive.log().len();
        entries
    }
}
