//! The range of every number Tandem accepts, in one place.
//!
//! Each number is checked once, where it enters: a task file, a command-line flag, a method
//! spec, the cell config, a journal, a tracker's pose, a behavior tree. Past that point the
//! code may rely on the range, and the arithmetic behind it (seconds to ticks, the integer
//! objective) is checked so that any combination of in-range values either gives the right
//! answer or is refused with a reason, never a wrapped number.
//!
//! The ranges are what a user could need and no more: a phase of a day, a tick between a
//! millisecond and a minute, a solve budget of an hour. `docs/` lists every one of them next to
//! the field it bounds.
//!
//! ```
//! use tandem_core::limits::TICK_S;
//! assert_eq!(TICK_S.check("--tick", 0.5), Ok(0.5));
//! assert_eq!(
//!     TICK_S.check("--tick", 1e-300).unwrap_err().to_string(),
//!     "--tick 1e-300 is out of range [0.001, 60] s"
//! );
//! ```

use std::fmt;

/// A closed range `[lo, hi]` of accepted values, and the unit the value is in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
    /// Printed after the range ("s", "ms", "m"); empty for a plain number.
    pub unit: &'static str,
}

/// A number outside its range. `Display` gives `FIELD VALUE is out of range [LO, HI] UNIT`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct OutOfRange {
    pub field: String,
    /// The value as given (numbers print short: 1e-300, not 0.000…1).
    pub value: String,
    pub range: Range,
}

impl fmt::Display for OutOfRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} {} is out of range {}",
            self.field, self.value, self.range
        )
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{}, {}]", number(self.lo), number(self.hi))?;
        if !self.unit.is_empty() {
            write!(f, " {}", self.unit)?;
        }
        Ok(())
    }
}

impl Range {
    pub const fn new(lo: f64, hi: f64, unit: &'static str) -> Range {
        Range { lo, hi, unit }
    }

    /// Whether `v` lies in the range (NaN never does).
    pub fn contains(&self, v: f64) -> bool {
        v >= self.lo && v <= self.hi
    }

    /// `v` if it lies in the range, else an error naming `field`, `v` and the range.
    pub fn check(&self, field: &str, v: f64) -> Result<f64, OutOfRange> {
        if self.contains(v) {
            Ok(v)
        } else {
            Err(self.out(field, number(v)))
        }
    }

    /// The same for a whole number (ranges of counts are far below 2^53, where f64 is exact).
    pub fn check_count(&self, field: &str, v: u64) -> Result<u64, OutOfRange> {
        if self.contains(v as f64) {
            Ok(v)
        } else {
            Err(self.out(field, v.to_string()))
        }
    }

    /// An error for a value that is out of range; `value` is printed as given.
    pub fn out(&self, field: &str, value: impl Into<String>) -> OutOfRange {
        OutOfRange {
            field: field.to_string(),
            value: value.into(),
            range: *self,
        }
    }
}

/// A number for a message: whole numbers without `.0`, very large or small ones in exponent
/// form (`1e-300`, not three hundred zeros), everything else in Rust's shortest form.
pub fn number(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if a != 0.0 && !(1e-4..1e7).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

// ---- task files ----------------------------------------------------------------------------

/// A phase duration, a mode's mean and a mode's std in a task file: up to a day.
pub const DURATION_S: Range = Range::new(0.0, 86_400.0, "s");
/// A rejection probability, and a mode weight (which must also be above 0).
pub const PROBABILITY: Range = Range::new(0.0, 1.0, "");
/// A block's size along each axis: a millimetre to a metre (the gripper opens 8 cm).
pub const BLOCK_SIZE_M: Range = Range::new(0.001, 1.0, "m");
/// A block's x, y and z in the table frame: the table is 1.45 m by 1.6 m.
pub const BLOCK_POSITION_M: Range = Range::new(-5.0, 5.0, "m");
/// An angle: a block's yaw, a calibration's roll, pitch and yaw. A full turn either way.
pub const ANGLE_RAD: Range = Range::new(-std::f64::consts::TAU, std::f64::consts::TAU, "rad");
/// `[[task]]` tables in one file, and `[[block]]` tables: the exact search takes 128 tasks, the
/// CP model more.
pub const TASKS: Range = Range::new(0.0, 1000.0, "");
/// Names in a file's `resources`: a phase's resources are a 64-bit set.
pub const RESOURCES: Range = Range::new(0.0, 64.0, "");

// ---- planning ------------------------------------------------------------------------------

/// Seconds per tick of a plan.
pub const TICK_S: Range = Range::new(0.001, 60.0, "s");
/// Weight of the rejection term of the objective.
pub const LAMBDA: Range = Range::new(0.0, 1e6, "");
/// A point estimate the planner is given (a sample, a quantile, an observed length): sampled
/// durations can run past a task file's day, so this is wider than [`DURATION_S`].
pub const ESTIMATE_S: Range = Range::new(0.0, 1e7, "s");
/// The largest objective, in objective units, that a problem may be able to reach. Every
/// solver counts the objective in `i64` and uses values up to `i64::MAX / 4` as "infinite";
/// a problem whose worst schedule could exceed this is refused rather than wrapped.
pub const MAX_OBJECTIVE_UNITS: i64 = 1 << 60;
/// `tandem schedule --time-limit`, `tandem bench solver --time-limit`.
pub const TIME_LIMIT_S: Range = Range::new(0.0, 3600.0, "s");
/// The wall-clock cap of one re-plan (`--budget-ms`, a journal's `budget_ms`).
pub const SOLVE_BUDGET_MS: Range = Range::new(0.1, 3_600_000.0, "ms");
/// Search nodes of one re-plan (`--node-limit`, a journal's `node_limit`); 0 on the command
/// line means none. The exact search visits about a million nodes a second.
pub const NODE_LIMIT: Range = Range::new(0.0, 1e8, "nodes");
/// Rollout samples per dispatch (`cobos:rollout=N`); each costs a greedy layout per candidate.
pub const ROLLOUT_SAMPLES: Range = Range::new(0.0, 4096.0, "samples");
/// Candidates a rollout compares (a journal's `candidates`; the study uses 6).
pub const ROLLOUT_CANDIDATES: Range = Range::new(1.0, 64.0, "");
/// Ticks a rollout must gain to overrule the plan (`cobos:margin=X`).
pub const MARGIN_TICKS: Range = Range::new(0.0, 86_400.0, "ticks");
/// The planning quantile of `cobos:estimate=qNN`, in percent.
pub const QUANTILE_PERCENT: Range = Range::new(0.1, 99.9, "%");

// ---- episodes ------------------------------------------------------------------------------

/// Any time an executive is told (now, an event's time, a journal's times): about 115 days.
pub const CLOCK_S: Range = Range::new(0.0, 1e7, "s");
/// `tandem run --max-time`: simulated seconds of one episode.
pub const MAX_TIME_S: Range = Range::new(0.001, 86_400.0, "s");
/// `tandem run --speed`: simulated time per wall time.
pub const SPEED: Range = Range::new(0.01, 1000.0, "x real time");
/// `tandem run --console-hold`.
pub const CONSOLE_HOLD_S: Range = Range::new(0.0, 3600.0, "s");
/// `tandem run --reaches-per-minute`.
pub const REACHES_PER_MINUTE: Range = Range::new(0.0, 60.0, "per minute");
/// `tandem run --arm ideal:fail-at=SECONDS`.
pub const FAIL_AT_S: Range = Range::new(0.0, 86_400.0, "s");

// ---- the study and the benchmarks ----------------------------------------------------------

/// `--dist-seeds`, `--schedule-seeds`, `--sim-seeds`: seeds per axis of the study's grid.
pub const SEEDS_PER_AXIS: Range = Range::new(1.0, 10_000.0, "seeds");
/// `--threads`.
pub const THREADS: Range = Range::new(1.0, 1024.0, "threads");
/// `--shard K/N`: the number of parts N.
pub const SHARDS: Range = Range::new(1.0, 100_000.0, "parts");
/// `tandem schedule --robustness`: episodes that execute one plan.
pub const ROBUSTNESS_EPISODES: Range = Range::new(1.0, 1_000_000.0, "episodes");
/// `tandem bench twin --runs`.
pub const BENCH_RUNS: Range = Range::new(1.0, 1000.0, "runs");
/// `tandem bench twin --ik-poses`.
pub const IK_POSES: Range = Range::new(1.0, 1_000_000.0, "poses");
/// `tandem bench solver --instances`.
pub const INSTANCES: Range = Range::new(1.0, 10_000.0, "instances");
/// `tandem bench solver --sizes`: tasks per random instance.
pub const INSTANCE_TASKS: Range = Range::new(1.0, 128.0, "tasks");
/// A makespan in `episodes.csv`.
pub const MAKESPAN_S: Range = CLOCK_S;
/// A normalised makespan in `episodes.csv` (a makespan over its lower bound).
pub const NORMALIZED: Range = Range::new(0.0, 1e6, "");
/// A re-plan time or an episode's wall time in `episodes.csv`.
pub const MEASURED_MS: Range = Range::new(0.0, 1e10, "ms");

// ---- the cell ------------------------------------------------------------------------------

/// A tracker sample's time on the sender's clock (Unix time fits).
pub const TRACKER_TIME_S: Range = Range::new(0.0, 1e10, "s");
/// A tracker position in the tracking frame, and a calibration offset.
pub const TRACKER_POSITION_M: Range = Range::new(-100.0, 100.0, "m");
/// `[tracking.guard] max_age_s`.
pub const GUARD_MAX_AGE_S: Range = Range::new(0.001, 10.0, "s");
/// `[tracking.guard] max_speed_m_s`.
pub const GUARD_MAX_SPEED_M_S: Range = Range::new(0.1, 100.0, "m/s");
/// `[tracking.guard] workspace_min`, `workspace_max`: the box the palm must be in.
pub const WORKSPACE_M: Range = Range::new(-100.0, 100.0, "m");
/// A behavior tree's `Wait` and `Timeout` seconds.
pub const TREE_SECONDS: Range = Range::new(0.0, 86_400.0, "s");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_field_the_value_and_the_range() {
        let e = LAMBDA.check("--lambda", 1e15).unwrap_err();
        assert_eq!(e.to_string(), "--lambda 1e15 is out of range [0, 1000000]");
        let e = DURATION_S.check("mean", f64::NAN).unwrap_err();
        assert_eq!(e.to_string(), "mean NaN is out of range [0, 86400] s");
        let e = ROLLOUT_SAMPLES
            .check_count("rollout", 1_000_000_000_000)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "rollout 1000000000000 is out of range [0, 4096] samples"
        );
    }

    #[test]
    fn the_edges_are_inside() {
        for r in [DURATION_S, TICK_S, LAMBDA, SOLVE_BUDGET_MS, ANGLE_RAD] {
            assert_eq!(r.check("x", r.lo), Ok(r.lo));
            assert_eq!(r.check("x", r.hi), Ok(r.hi));
            assert!(r.check("x", r.hi * (1.0 + 1e-12) + 1e-12).is_err());
            assert!(r.check("x", f64::INFINITY).is_err());
            assert!(r.check("x", -f64::INFINITY).is_err());
        }
    }

    #[test]
    fn numbers_print_short() {
        assert_eq!(number(1e-300), "1e-300");
        assert_eq!(number(1e13), "1e13");
        assert_eq!(number(86400.0), "86400");
        assert_eq!(number(0.001), "0.001");
        assert_eq!(number(-2.5), "-2.5");
        assert_eq!(number(0.0), "0");
        assert_eq!(number(f64::INFINITY), "inf");
    }
}
