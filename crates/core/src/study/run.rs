//! Running the study grid: episodes in parallel, appended to `episodes.csv` as they finish,
//! skipping those already there, normalised by the paper's lower bound.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use rayon::prelude::*;

use crate::sim::{WorldConfig, methods};

use super::csv::{self, StudyError};
use super::episode::{Bound, lower_bound, paper_plan_makespan, run_episode};
use super::record::EpisodeKey;

/// The episodes of a study: every combination of these.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    pub cases: Vec<u8>,
    pub methods: Vec<String>,
    pub dist_seeds: Vec<u64>,
    pub schedule_seeds: Vec<u64>,
    pub sim_seeds: Vec<u64>,
    pub det_jobs: Vec<bool>,
}

impl Grid {
    /// The paper's grid: cases 1-6 and 8, dist seeds 0-9, schedule seeds 0-99, sim seed 0,
    /// both det_job values.
    pub fn paper(methods: Vec<String>) -> Grid {
        Grid {
            cases: vec![1, 2, 3, 4, 5, 6, 8],
            methods,
            dist_seeds: (0..10).collect(),
            schedule_seeds: (0..100).collect(),
            sim_seeds: vec![0],
            det_jobs: vec![true, false],
        }
    }

    /// Every episode, in a fixed order.
    pub fn keys(&self) -> Vec<EpisodeKey> {
        let mut keys = Vec::new();
        for &case in &self.cases {
            for &dist_seed in &self.dist_seeds {
                for &sim_seed in &self.sim_seeds {
                    for method in &self.methods {
                        for &schedule_seed in &self.schedule_seeds {
                            for &det_job in &self.det_jobs {
                                keys.push(EpisodeKey {
                                    case,
                                    method: method.clone(),
                                    dist_seed,
                                    schedule_seed,
                                    sim_seed,
                                    det_job,
                                });
                            }
                        }
                    }
                }
            }
        }
        keys
    }
}

/// Part K of N of the grid (K counts from 0), for a batch array.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `K/N` with 0 <= K < N.
    pub fn parse(text: &str) -> Result<Shard, String> {
        let bad = || format!("--shard wants K/N with 0 <= K < N, got \"{text}\"");
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        crate::limits::SHARDS
            .check_count("--shard N", count as u64)
            .map_err(|e| e.to_string())?;
        if index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// Episode `i` of the grid's order belongs to this shard. Round robin keeps shards
    /// equally heavy whatever the method mix.
    pub fn owns(&self, i: usize) -> bool {
        i % self.count == self.index
    }
}

/// How a study runs.
#[derive(Clone, Debug)]
pub struct StudyConfig {
    pub grid: Grid,
    pub shard: Shard,
    pub world: WorldConfig,
    pub budget: methods::Budget,
    pub bound: Bound,
    pub progress: bool,
}

/// What one invocation did.
#[derive(Clone, Debug, Default)]
pub struct StudyRun {
    /// Episodes of this shard already in the file.
    pub skipped: usize,
    pub ran: usize,
    /// Every re-plan time of the episodes run now, in milliseconds.
    pub solve_ms: Vec<f64>,
    /// Re-plans the wall-clock cap stopped before their node limit (only their results may
    /// depend on the machine).
    pub over_budget: usize,
    pub wall: Duration,
    /// Lower bounds that were not proven optimal within their budget.
    pub unproven_bounds: usize,
    pub dropped_lines: Vec<String>,
}

/// Runs this shard's episodes that `DIR/episodes.csv` does not hold yet, appending each as it
/// finishes.
pub fn run(config: &StudyConfig, out: &Path) -> Result<StudyRun, StudyError> {
    let started = Instant::now();
    std::fs::create_dir_all(out).map_err(StudyError::io(out))?;
    let path = out.join("episodes.csv");
    let mut result = StudyRun::default();
    let done: BTreeSet<EpisodeKey> = if path.exists() {
        let found = csv::read_episodes(&path)?;
        result.dropped_lines = found.warnings;
        // Rewrite without the partial line, so that appends start on a fresh line.
        csv::rewrite_sorted(&path, &found.records)?;
        found.records.into_iter().map(|r| r.key).collect()
    } else {
        BTreeSet::new()
    };
    let mine: Vec<EpisodeKey> = config
        .grid
        .keys()
        .into_iter()
        .enumerate()
        .filter(|(i, _)| config.shard.owns(*i))
        .map(|(_, k)| k)
        .collect();
    let todo: Vec<EpisodeKey> = mine.iter().filter(|k| !done.contains(k)).cloned().collect();
    result.skipped = mine.len() - todo.len();

    // The normaliser of every (case, dist_seed, sim_seed) this run needs.
    let needed: BTreeSet<(u8, u64, u64)> = todo
        .iter()
        .map(|k| (k.case, k.dist_seed, k.sim_seed))
        .collect();
    let seeds = &config.grid.schedule_seeds;
    let bounds: BTreeMap<(u8, u64, u64), (f64, bool)> = needed
        .into_par_iter()
        .map(|(c, d, s)| {
            let b = match config.bound {
                Bound::Truth => lower_bound(c, d, s, &config.world),
                Bound::MinPlan => seeds
                    .iter()
                    .map(|&k| paper_plan_makespan(c, d, k, s, &config.world, config.budget))
                    .collect::<Option<Vec<f64>>>()
                    .and_then(|v| v.into_iter().reduce(f64::min))
                    .map(|m| (m, true)),
            };
            let b = b.ok_or_else(|| StudyError::BadRecord {
                key: format!("case {c} dist {d} sim {s}"),
                problem: "no lower bound (unknown case or no schedule)".into(),
            })?;
            Ok(((c, d, s), b))
        })
        .collect::<Result<_, StudyError>>()?;
    result.unproven_bounds = bounds.values().filter(|(_, proven)| !proven).count();

    let bar = if config.progress {
        indicatif::ProgressBar::new(todo.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} episodes, {per_sec}, eta {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let writer = Mutex::new(());
    let outcomes: Vec<Result<super::episode::Solves, StudyError>> =
        todo.par_iter()
            .map(|key| {
                let bound = bounds[&(key.case, key.dist_seed, key.sim_seed)].0;
                let (record, solves) = run_episode(key, bound, &config.world, config.budget)
                    .map_err(|problem| StudyError::BadRecord {
                        key: csv::key_label(key),
                        problem,
                    })?;
                {
                    let _guard = writer.lock().unwrap_or_else(|p| p.into_inner());
                    csv::append_rows(&path, std::slice::from_ref(&record))?;
                }
                bar.inc(1);
                Ok(solves)
            })
            .collect();
    bar.finish_and_clear();
    for outcome in outcomes {
        let solves = outcome?;
        result.over_budget += solves.wall_capped as usize;
        result.solve_ms.extend(solves.ms);
        result.ran += 1;
    }
    // Sorted rows: the file's bytes do not depend on thread scheduling.
    let all = csv::read_episodes(&path)?;
    csv::rewrite_sorted(&path, &all.records)?;
    result.wall = started.elapsed();
    Ok(result)
}
