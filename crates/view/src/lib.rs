//! What watches an episode: the rerun recording ([`viz`]) and the worker's console
//! ([`console`]). Both are [`tandem_twin::telemetry::Telemetry`] receivers and see the
//! executive only through its read-only view.

// Index loops over parallel per-link arrays.
#![allow(clippy::needless_range_loop)]

pub mod console;
pub mod viz;
