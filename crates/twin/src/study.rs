//! The physics study: many collaborative episodes of one job in the twin, one per seed, run in
//! parallel, and what they show: makespans against the first plan, the robot's time evading,
//! stopped and slowed, the fluency figures, the closest approach and the walk-ins.
//!
//! Seed `S` jitters the block starts, seeds the skills and draws the simulated worker's
//! durations, answers and unscheduled reaches into the shared storage, `2 (S mod 5)` a minute:
//! the same episodes `tandem run --seed S --reaches-per-minute R` gives one at a time.

use std::io::Write as _;
use std::path::Path;

use rayon::prelude::*;
use tandem_agents::human::HandSource;
use tandem_agents::human::synthetic::WorkerConfig;
use tandem_core::stats::quantile_sorted;
use tandem_core::task::TaskSet;

use crate::episode::{Human, TwinConfig, TwinError, TwinReport, run_episode};
use crate::safety::{SafetyMode, SafetyParams};

/// One episode's row of `episodes.csv`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct EpisodeRow {
    pub seed: u64,
    pub reaches_per_minute: f64,
    pub makespan_s: f64,
    pub planned_makespan_s: f64,
    pub plan_ratio: f64,
    pub robot_evading_s: f64,
    pub robot_stopped_s: f64,
    pub robot_slowed_s: f64,
    pub robot_idle_s: f64,
    pub human_idle_s: f64,
    pub concurrent_s: f64,
    pub functional_delay_s: f64,
    pub min_separation_m: f64,
    pub min_separation_moving_m: f64,
    pub walk_ins: u32,
    pub tasks_done: usize,
    pub tasks_total: usize,
    pub max_brick_error_m: f64,
    pub max_brick_error_deg: f64,
    pub faults: usize,
    pub timed_out: bool,
}

/// The columns of `episodes.csv`, in order.
pub const COLUMNS: [&str; 21] = [
    "seed",
    "reaches_per_minute",
    "makespan_s",
    "planned_makespan_s",
    "plan_ratio",
    "robot_evading_s",
    "robot_stopped_s",
    "robot_slowed_s",
    "robot_idle_s",
    "human_idle_s",
    "concurrent_s",
    "functional_delay_s",
    "min_separation_m",
    "min_separation_moving_m",
    "walk_ins",
    "tasks_done",
    "tasks_total",
    "max_brick_error_m",
    "max_brick_error_deg",
    "faults",
    "timed_out",
];

/// A missing figure (an episode that did not finish has no makespan) is NaN in the row and
/// empty in the file.
fn or_nan(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

impl EpisodeRow {
    pub fn of(seed: u64, reaches_per_minute: f64, r: &TwinReport) -> Self {
        let f = r.fluency.unwrap_or_default();
        let done = r.fluency.is_some();
        EpisodeRow {
            seed,
            reaches_per_minute,
            makespan_s: or_nan(r.makespan_s),
            planned_makespan_s: or_nan(r.planned_makespan_s),
            plan_ratio: or_nan(r.plan_ratio),
            robot_evading_s: r.robot_evading_s,
            robot_stopped_s: r.robot_stopped_s,
            robot_slowed_s: r.robot_slowed_s,
            robot_idle_s: if done { f.robot_idle } else { f64::NAN },
            human_idle_s: if done { f.human_idle } else { f64::NAN },
            concurrent_s: if done { f.concurrent } else { f64::NAN },
            functional_delay_s: if done { f.functional_delay } else { f64::NAN },
            min_separation_m: or_nan(r.min_separation_m),
            min_separation_moving_m: or_nan(r.min_separation_moving_m),
            walk_ins: r.walk_ins,
            tasks_done: r.tasks_done,
            tasks_total: r.tasks_total,
            max_brick_error_m: r.worst_goal_distance_m,
            max_brick_error_deg: r.worst_goal_angle_deg,
            faults: r.faults.len(),
            timed_out: r.timed_out,
        }
    }

    /// The row's numeric columns, for the summary (in `COLUMNS` order, after `seed`).
    fn numbers(&self) -> [f64; 20] {
        [
            self.reaches_per_minute,
            self.makespan_s,
            self.planned_makespan_s,
            self.plan_ratio,
            self.robot_evading_s,
            self.robot_stopped_s,
            self.robot_slowed_s,
            self.robot_idle_s,
            self.human_idle_s,
            self.concurrent_s,
            self.functional_delay_s,
            self.min_separation_m,
            self.min_separation_moving_m,
            self.walk_ins as f64,
            self.tasks_done as f64,
            self.tasks_total as f64,
            self.max_brick_error_m,
            self.max_brick_error_deg,
            self.faults as f64,
            if self.timed_out { 1.0 } else { 0.0 },
        ]
    }

    fn csv_line(&self) -> String {
        let mut cells = vec![self.seed.to_string()];
        cells.extend(self.numbers().iter().map(|v| {
            if v.is_finite() {
                // Shortest round-trip: the file's bytes are the numbers' bits.
                format!("{v}")
            } else {
                String::new()
            }
        }));
        // Integers and the flag as written, not as floats.
        cells[14] = self.walk_ins.to_string();
        cells[15] = self.tasks_done.to_string();
        cells[16] = self.tasks_total.to_string();
        cells[19] = self.faults.to_string();
        cells[20] = self.timed_out.to_string();
        cells.join(",")
    }
}

/// The unscheduled reaches of seed `seed`'s worker, a minute.
pub fn reaches_for(seed: u64) -> f64 {
    (2 * (seed % 5)) as f64
}

/// The twin's settings for seed `seed` of a study.
pub fn config_for(seed: u64, max_time: f64, mode: SafetyMode) -> TwinConfig {
    TwinConfig {
        seed,
        max_time,
        safety: SafetyParams {
            mode,
            ..SafetyParams::default()
        },
        ..TwinConfig::default()
    }
}

/// Runs the collaborative episode of every seed in parallel (on rayon's pool); `tick` is called
/// after each episode (a progress bar). Rows come back in seed order.
pub fn run(
    set: &TaskSet,
    seeds: &[u64],
    max_time: f64,
    mode: SafetyMode,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<EpisodeRow>, TwinError> {
    seeds
        .par_iter()
        .map(|&seed| {
            let rate = reaches_for(seed);
            let worker = WorkerConfig {
                reaches_per_minute: rate,
                ..WorkerConfig::default()
            };
            let r = run_episode(
                set,
                &config_for(seed, max_time, mode),
                Human::Worker(worker),
            )?;
            tick();
            Ok(EpisodeRow::of(seed, rate, &r))
        })
        .collect()
}

/// Robot-only episodes with a recorded hand: the same rows, one per seed, with the recording
/// opened afresh for each (`open`).
pub fn run_with_hand(
    set: &TaskSet,
    seeds: &[u64],
    max_time: f64,
    mode: SafetyMode,
    open: &(dyn Fn() -> Result<Box<dyn HandSource + Send>, String> + Sync),
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<EpisodeRow>, String> {
    seeds
        .par_iter()
        .map(|&seed| {
            let mut hand = open()?;
            let r = run_episode(
                set,
                &config_for(seed, max_time, mode),
                Human::Hand(hand.as_mut()),
            )
            .map_err(|e| e.to_string())?;
            tick();
            Ok(EpisodeRow::of(seed, 0.0, &r))
        })
        .collect()
}

/// Writes `episodes.csv` (one row per seed) and `summary.csv` (percentiles of every column)
/// into `dir`, and returns the summary as a Markdown table for the terminal.
pub fn write(dir: &Path, rows: &[EpisodeRow]) -> std::io::Result<String> {
    std::fs::create_dir_all(dir)?;
    let mut episodes = std::fs::File::create(dir.join("episodes.csv"))?;
    writeln!(episodes, "{}", COLUMNS.join(","))?;
    for r in rows {
        writeln!(episodes, "{}", r.csv_line())?;
    }
    let summary = summarise(rows);
    let mut file = std::fs::File::create(dir.join("summary.csv"))?;
    writeln!(file, "column,n,min,p10,p50,p90,max,mean")?;
    let mut table = String::from("| column | n | min | p10 | p50 | p90 | max | mean |\n");
    table.push_str("|---|---|---|---|---|---|---|---|\n");
    for s in &summary {
        writeln!(
            file,
            "{},{},{},{},{},{},{},{}",
            s.column, s.n, s.min, s.p10, s.p50, s.p90, s.max, s.mean
        )?;
        table.push_str(&format!(
            "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
            s.column, s.n, s.min, s.p10, s.p50, s.p90, s.max, s.mean
        ));
    }
    Ok(table)
}

/// Percentiles of one column over the episodes where it is defined.
#[derive(Clone, Debug, PartialEq)]
pub struct ColumnSummary {
    pub column: &'static str,
    pub n: usize,
    pub min: f64,
    pub p10: f64,
    pub p50: f64,
    pub p90: f64,
    pub max: f64,
    pub mean: f64,
}

pub fn summarise(rows: &[EpisodeRow]) -> Vec<ColumnSummary> {
    (0..20)
        .map(|i| {
            let mut v: Vec<f64> = rows
                .iter()
                .map(|r| r.numbers()[i])
                .filter(|x| x.is_finite())
                .collect();
            v.sort_by(f64::total_cmp);
            let q = |p: f64| {
                if v.is_empty() {
                    f64::NAN
                } else {
                    quantile_sorted(&v, p)
                }
            };
            ColumnSummary {
                column: COLUMNS[i + 1],
                n: v.len(),
                min: v.first().copied().unwrap_or(f64::NAN),
                p10: q(0.1),
                p50: q(0.5),
                p90: q(0.9),
                max: v.last().copied().unwrap_or(f64::NAN),
                mean: if v.is_empty() {
                    f64::NAN
                } else {
                    v.iter().sum::<f64>() / v.len() as f64
                },
            }
        })
        .collect()
}

/// The column's summary by name.
pub fn column<'a>(summary: &'a [ColumnSummary], name: &str) -> Option<&'a ColumnSummary> {
    summary.iter().find(|s| s.column == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(seed: u64, makespan: f64) -> EpisodeRow {
        EpisodeRow {
            seed,
            reaches_per_minute: reaches_for(seed),
            makespan_s: makespan,
            planned_makespan_s: 50.0,
            plan_ratio: makespan / 50.0,
            robot_evading_s: 0.0,
            robot_stopped_s: 1.0,
            robot_slowed_s: 2.0,
            robot_idle_s: 3.0,
            human_idle_s: 4.0,
            concurrent_s: 5.0,
            functional_delay_s: 0.5,
            min_separation_m: 0.2,
            min_separation_moving_m: f64::NAN,
            walk_ins: 0,
            tasks_done: 9,
            tasks_total: 9,
            max_brick_error_m: 0.001,
            max_brick_error_deg: 0.5,
            faults: 0,
            timed_out: false,
        }
    }

    #[test]
    fn the_summary_has_percentiles_of_defined_values_only() {
        let rows: Vec<_> = (0..5).map(|s| row(s, 50.0 + s as f64)).collect();
        let summary = summarise(&rows);
        let m = column(&summary, "makespan_s").expect("a makespan column");
        assert_eq!((m.n, m.min, m.p50, m.max), (5, 50.0, 52.0, 54.0));
        let moving = column(&summary, "min_separation_moving_m").expect("the column");
        assert_eq!(moving.n, 0, "NaN cells are not values");
        assert_eq!(
            column(&summary, "reaches_per_minute").map(|c| c.max),
            Some(8.0)
        );
    }

    #[test]
    fn rows_are_written_with_every_column_and_empty_cells_for_missing_figures() {
        let dir = std::env::temp_dir().join(format!("tandem-twin-study-{}", std::process::id()));
        write(&dir, &[row(3, 55.0)]).expect("writes");
        let text = std::fs::read_to_string(dir.join("episodes.csv")).expect("reads");
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(COLUMNS.join(",").as_str()));
        let cells: Vec<&str> = lines.next().expect("a row").split(',').collect();
        assert_eq!(cells.len(), COLUMNS.len());
        assert_eq!(cells[0], "3");
        assert_eq!(cells[1], "6");
        assert_eq!(cells[13], "", "no moving approach: an empty cell");
        assert_eq!(cells[15], "9");
        assert_eq!(cells[20], "false");
        assert!(dir.join("summary.csv").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
