//! `tandem study` and `tandem study merge`.

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::sim::{WorldConfig, methods};
use crate::study::csv;
use crate::study::record::{EpisodeKey, EpisodeRecord, TIMING_COLUMNS};
use crate::study::run::{self, Grid, Shard, StudyConfig};
use crate::study::summary;

use super::CliError;
use super::args::{BoundArg, StudyArgs, StudyCommand, world_config};
use super::error::{count_in_range, in_range};
use crate::limits;

/// The method every table compares against.
pub const REFERENCE: &str = "cobos-paper";

fn study_error(e: csv::StudyError) -> CliError {
    let code = match e {
        csv::StudyError::Parse { .. } | csv::StudyError::DuplicateKey { .. } => {
            super::EXIT_BAD_INPUT
        }
        _ => 1,
    };
    CliError {
        code,
        message: e.to_string(),
    }
}

/// `tandem study` and `tandem study merge`: the arguments turned into [`Options`], then
/// [`run`] (or [`merge`]).
pub fn command(args: StudyArgs) -> Result<(), CliError> {
    if let Some(StudyCommand::Merge { dirs, out, methods }) = args.merge {
        return merge(&dirs, &out, &methods);
    }
    if let Some(n) = args.threads {
        count_in_range(&limits::THREADS, "--threads", n as u64)?;
        // Only fails if a pool already exists, which keeps its size: harmless.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global();
    }
    if let Some(file) = &args.twin {
        return super::twin_study::run(file, &args);
    }
    let seeds = |flag: &str, n: u64| count_in_range(&limits::SEEDS_PER_AXIS, flag, n);
    let (dist_seeds, schedule_seeds, sim_seeds) = (
        seeds("--dist-seeds", args.dist_seeds)?,
        seeds("--schedule-seeds", args.schedule_seeds)?,
        seeds("--sim-seeds", args.sim_seeds)?,
    );
    let budget = budget(args.budget_ms, args.node_limit)?;
    let shard = Shard::parse(&args.shard).map_err(CliError::bad_input)?;
    let grid = Grid {
        cases: args.cases,
        methods: args.methods,
        dist_seeds: (0..dist_seeds).collect(),
        schedule_seeds: (0..schedule_seeds).collect(),
        sim_seeds: (0..sim_seeds).collect(),
        det_jobs: vec![true, false],
    };
    run(Options {
        grid,
        out: args.out,
        shard,
        world: world_config(args.area, args.response),
        budget,
        bound: match args.bound {
            BoundArg::Truth => crate::study::Bound::Truth,
            BoundArg::MinPlan => crate::study::Bound::MinPlan,
        },
        progress: !args.quiet,
    })
}

pub struct Options {
    pub grid: Grid,
    pub out: PathBuf,
    pub shard: Shard,
    pub world: WorldConfig,
    pub budget: methods::Budget,
    pub bound: crate::study::Bound,
    pub progress: bool,
}

pub fn run(opts: Options) -> Result<(), CliError> {
    for m in &opts.grid.methods {
        methods::Method::parse(m).map_err(|e| CliError::bad_input(e.to_string()))?;
        if m.contains(['"', '\n']) {
            return Err(CliError::bad_input(format!(
                "method name {m:?} cannot go in a CSV"
            )));
        }
    }
    if let Some(c) = opts.grid.cases.iter().find(|c| !(1..=8).contains(*c)) {
        return Err(CliError::bad_input(format!("unknown case {c} (1-8)")));
    }
    let config = StudyConfig {
        grid: opts.grid.clone(),
        shard: opts.shard,
        world: opts.world,
        budget: opts.budget,
        bound: opts.bound,
        progress: opts.progress,
    };
    let result = run::run(&config, &opts.out).map_err(study_error)?;
    for w in &result.dropped_lines {
        eprintln!("warning: {w}");
    }
    let secs = result.wall.as_secs_f64();
    println!(
        "{} episodes run, {} already in {} (shard {}/{}), {:.1} s wall, {:.0} episodes/s",
        result.ran,
        result.skipped,
        opts.out.join("episodes.csv").display(),
        opts.shard.index,
        opts.shard.count,
        secs,
        result.ran as f64 / secs.max(1e-9)
    );
    if result.over_budget > 0 {
        println!(
            "note: the {} ms wall cap stopped {} re-plans before their node limit: those results \
             depend on this machine's speed (raise --budget-ms)",
            opts.budget.time.as_millis(),
            result.over_budget
        );
    }
    if result.unproven_bounds > 0 {
        println!(
            "note: {} lower bounds were not proven optimal within their node budget",
            result.unproven_bounds
        );
    }
    let mut ms = result.solve_ms.clone();
    if !ms.is_empty() {
        ms.sort_by(f64::total_cmp);
        let q = |p: f64| summary::quantile_sorted(&ms, p);
        println!(
            "re-plan latency over {} solves: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms; {} stopped by the {} ms wall cap",
            ms.len(),
            q(0.5),
            q(0.99),
            ms[ms.len() - 1],
            result.over_budget,
            opts.budget.time.as_millis()
        );
    }
    report(&opts.out, &opts.grid.methods)
}

/// Summary table, `summary.csv` and `boxplot.png` of everything in `DIR/episodes.csv`.
fn report(out: &Path, methods: &[String]) -> Result<(), CliError> {
    let records = csv::read_episodes(&out.join("episodes.csv"))
        .map_err(study_error)?
        .records;
    let rows = summary::summarize(&records, REFERENCE, methods);
    summary::write_summary_csv(&out.join("summary.csv"), &rows).map_err(study_error)?;
    crate::study::boxplot::draw_boxplot(&out.join("boxplot.png"), &records, methods)
        .map_err(study_error)?;
    println!("normalised makespan (final / the paper's lower bound), ratio to {REFERENCE}:");
    print!("{}", summary::format_table(&rows));
    println!(
        "wrote {}, {} and {}",
        out.join("episodes.csv").display(),
        out.join("summary.csv").display(),
        out.join("boxplot.png").display()
    );
    Ok(())
}

/// Whether two records of the same episode agree on everything but the timing columns.
fn same_outcome(a: &EpisodeRecord, b: &EpisodeRecord) -> bool {
    debug_assert_eq!(TIMING_COLUMNS.len(), 3);
    a.key == b.key
        && a.planned_makespan == b.planned_makespan
        && a.final_makespan == b.final_makespan
        && a.normalized_makespan == b.normalized_makespan
        && a.rejections == b.rejections
        && a.replans == b.replans
}

/// Combines the shards' `episodes.csv` into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path, methods: &[String]) -> Result<(), CliError> {
    let mut all: std::collections::BTreeMap<EpisodeKey, EpisodeRecord> = Default::default();
    let mut duplicates = 0;
    for dir in dirs {
        let path = dir.join("episodes.csv");
        let found = csv::read_episodes(&path).map_err(study_error)?;
        for w in &found.warnings {
            eprintln!("warning: {w}");
        }
        for r in found.records {
            match all.get(&r.key) {
                Some(prev) if same_outcome(prev, &r) => duplicates += 1,
                Some(_) => {
                    return Err(CliError::bad_input(format!(
                        "{}: episode {} disagrees with an earlier shard (different seeds or code?)",
                        path.display(),
                        csv::key_label(&r.key)
                    )));
                }
                None => {
                    all.insert(r.key.clone(), r);
                }
            }
        }
    }
    std::fs::create_dir_all(out).map_err(|e| CliError {
        code: 1,
        message: format!("cannot create {}: {e}", out.display()),
    })?;
    let records: Vec<EpisodeRecord> = all.into_values().collect();
    csv::rewrite_sorted(&out.join("episodes.csv"), &records).map_err(study_error)?;
    println!(
        "merged {} episodes from {} directories ({duplicates} duplicates dropped)",
        records.len(),
        dirs.len()
    );
    let found: Vec<String> = records.iter().map(|r| r.key.method.clone()).collect();
    let order = summary::method_order(methods, found.iter().map(String::as_str));
    report(out, &order)
}

/// `--budget-ms` and `--node-limit`: the node limit ends each re-plan; the wall budget is a
/// safety cap behind it.
pub fn budget(ms: f64, nodes: u64) -> Result<methods::Budget, CliError> {
    let ms = in_range(&limits::SOLVE_BUDGET_MS, "--budget-ms", ms)?;
    let nodes = count_in_range(&limits::NODE_LIMIT, "--node-limit", nodes)?;
    Ok(methods::Budget {
        time: Duration::from_secs_f64(ms / 1e3),
        nodes: (nodes > 0).then_some(nodes),
    })
}
