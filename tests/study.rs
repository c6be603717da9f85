//! A small study end to end: the CSV's schema, determinism, resuming after an interruption,
//! sharding and merging.

use std::path::{Path, PathBuf};
use std::process::Command;

use tandem::sim::{WorldConfig, methods};
use tandem::study::csv;
use tandem::study::record::{COLUMNS, TIMING_COLUMNS};
use tandem::study::run::{self, Grid, Shard, StudyConfig};

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tandem-study-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn small_grid() -> Grid {
    Grid {
        cases: vec![1, 4, 8],
        methods: methods::DEFAULT_METHODS
            .iter()
            .map(|m| m.to_string())
            .collect(),
        dist_seeds: vec![0, 1],
        schedule_seeds: (0..5).collect(),
        sim_seeds: vec![0],
        det_jobs: vec![true, false],
    }
}

fn config(grid: Grid, shard: Shard) -> StudyConfig {
    StudyConfig {
        grid,
        shard,
        world: WorldConfig::default(),
        budget: methods::Budget::default(),
        bound: tandem::study::Bound::Truth,
        progress: false,
    }
}

/// The file without its timing columns.
fn outcome_columns(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).expect("read csv");
    let timing: Vec<usize> = TIMING_COLUMNS
        .iter()
        .map(|c| COLUMNS.iter().position(|x| x == c).expect("timing column"))
        .collect();
    text.lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| !timing.contains(i))
                .map(|(_, f)| f)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

#[test]
fn a_small_study_has_the_schema_is_deterministic_and_resumes() {
    let grid = small_grid();
    let n = grid.keys().len();
    assert_eq!(n, 300);
    let a = temp_dir("a");
    let first = run::run(&config(grid.clone(), Shard::WHOLE), &a).expect("study runs");
    assert_eq!((first.ran, first.skipped), (n, 0));
    let path = a.join("episodes.csv");

    // Schema: the header, one row per episode, values that fit together.
    let text = std::fs::read_to_string(&path).expect("csv");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(COLUMNS.join(",").as_str()));
    let records = csv::read_episodes(&path).expect("parses").records;
    assert_eq!(records.len(), n);
    for r in &records {
        assert!(
            r.final_makespan > 0.0 && r.normalized_makespan > 0.5,
            "{r:?}"
        );
        assert!(r.solve_ms_p50 <= r.solve_ms_max && r.wall_ms > 0.0);
        let plans = r.key.method.starts_with("cobos");
        assert_eq!(r.planned_makespan.is_some(), plans, "{r:?}");
        assert_eq!(r.replans > 0, plans);
        if r.key.det_job {
            assert_eq!(r.rejections, 0, "perfect knowledge: nobody rejects");
        }
    }
    // One normaliser per case and dist_seed: final / normalised is the same for all methods.
    for r in &records {
        let bound = r.final_makespan / r.normalized_makespan;
        let same = records
            .iter()
            .find(|o| o.key.case == r.key.case && o.key.dist_seed == r.key.dist_seed)
            .map(|o| o.final_makespan / o.normalized_makespan)
            .expect("itself");
        assert!((bound - same).abs() < 1e-9);
    }
    assert!(
        records.iter().any(|r| r.rejections > 0),
        "case 4 and 8 have rejections"
    );

    // The same seeds again: the same file, timing columns aside.
    let b = temp_dir("b");
    run::run(&config(grid.clone(), Shard::WHOLE), &b).expect("study runs again");
    assert_eq!(
        outcome_columns(&path),
        outcome_columns(&b.join("episodes.csv"))
    );

    // Interrupted: drop the last 40 rows and cut the one before in half.
    let keep: Vec<&str> = text.lines().take(text.lines().count() - 40).collect();
    let mut cut = keep.join("\n");
    cut.truncate(cut.len() - 7);
    std::fs::write(&path, cut).expect("truncate");
    let resumed = run::run(&config(grid, Shard::WHOLE), &a).expect("resume");
    assert_eq!(resumed.ran, 41, "the 40 lost rows and the cut one");
    assert_eq!(resumed.skipped, n - 41);
    assert_eq!(resumed.dropped_lines.len(), 1);
    assert_eq!(
        outcome_columns(&path),
        outcome_columns(&b.join("episodes.csv"))
    );

    // Nothing left to do.
    let again = run::run(&config(small_grid(), Shard::WHOLE), &a).expect("rerun");
    assert_eq!((again.ran, again.skipped), (0, n));
    for d in [a, b] {
        let _ = std::fs::remove_dir_all(d);
    }
}

fn tandem(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(args)
        .output()
        .expect("run tandem")
}

#[test]
fn shards_merge_into_the_whole_study() {
    let base = temp_dir("shards");
    let dir = |name: &str| base.join(name).display().to_string();
    let common = [
        "--cases",
        "8",
        "--methods",
        "cobos-paper,md",
        "--dist-seeds",
        "2",
        "--schedule-seeds",
        "3",
        "--quiet",
    ];
    for shard in ["0/2", "1/2"] {
        let out = dir(&format!("s{}", &shard[..1]));
        let mut args = vec!["study", "--shard", shard, "--out", &out];
        args.extend(common);
        let o = tandem(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let whole = dir("whole");
    let mut args = vec!["study", "--out", &whole];
    args.extend(common);
    assert!(tandem(&args).status.success());
    let merged = dir("merged");
    let o = tandem(&["study", "merge", &dir("s0"), &dir("s1"), "--out", &merged]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("merged 24 episodes"), "{stdout}");
    assert!(
        stdout.contains("cobos-paper"),
        "the summary table is printed: {stdout}"
    );
    assert_eq!(
        outcome_columns(&base.join("merged/episodes.csv")),
        outcome_columns(&base.join("whole/episodes.csv"))
    );
    for f in ["summary.csv", "boxplot.png"] {
        let bytes = std::fs::read(base.join("merged").join(f)).expect("written");
        assert!(!bytes.is_empty(), "{f}");
    }
    let summary = std::fs::read_to_string(base.join("merged/summary.csv")).expect("summary");
    assert!(summary.starts_with("case,method,n,mean,p10,p90,std,ratio_to_reference\n"));
    assert!(summary.contains("\n8,md,12,"), "{summary}");

    // A damaged shard is refused with its file and line.
    std::fs::write(
        base.join("s1/episodes.csv"),
        format!("{}\n8,md,x\n", COLUMNS.join(",")),
    )
    .expect("damage");
    let o = tandem(&["study", "merge", &dir("s0"), &dir("s1"), "--out", &merged]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("episodes.csv:2:"), "{err}");
    // Bad arguments.
    let o = tandem(&["study", "--shard", "2/2", "--out", &dir("bad")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--shard wants K/N"));
    let o = tandem(&["study", "--methods", "cobos,nope", "--out", &dir("bad")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown method \"nope\""));
    let _ = std::fs::remove_dir_all(base);
}
