//! The journal reader and `tandem replay`: any bytes either read as a journal or give a
//! `JournalError` naming the line; a journal that reads replays through a fresh executive to
//! an outcome or a `JournalError`, never a panic.
#![no_main]

use std::path::PathBuf;
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use tandem_core::executive::journal::{self, DispatchSpec};
use tandem_core::executive::replay::{NewEntries, Outcome};

/// The reader takes a path, as `tandem replay` does: each input goes to one file per process.
fn scratch() -> &'static PathBuf {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        std::env::temp_dir().join(format!("tandem-fuzz-journal-{}.jsonl", std::process::id()))
    })
}

fuzz_target!(|data: &[u8]| {
    let path = scratch();
    if std::fs::write(path, data).is_err() {
        return;
    }
    let Ok(mut journal) = journal::read(path) else {
        return;
    };
    // The search's work is the recorded budget; a fuzzed one could ask for hours. Bound it so
    // that an input's time is the replay's logic, not the solver's budget.
    let policy = &mut journal.header.policy;
    policy.node_limit = Some(policy.node_limit.unwrap_or(200).min(200));
    policy.budget_ms = policy.budget_ms.min(50.0);
    if let DispatchSpec::Rollout {
        samples,
        candidates,
        ..
    } = &mut policy.dispatch
    {
        *samples = (*samples).min(4);
        *candidates = (*candidates).min(4);
    }
    let mut entries = NewEntries::default();
    let set = journal.set.clone();
    let Ok(replay) = journal::replay(path, &journal, |executive, _| {
        let _ = entries.take(&set, executive);
    }) else {
        return;
    };
    let outcome = Outcome {
        path,
        journal: &journal,
        replay,
    };
    let _ = outcome.summary();
    let _ = outcome.to_json().to_string();
    let _ = outcome.divergence_message();
});
