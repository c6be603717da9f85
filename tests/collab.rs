//! The collaborative wall in the physics twin: the robot and the simulated worker share the
//! job as the executive allocates it, and the worker also reaches into the shared storage at
//! random times for no task.

use std::path::Path;

use tandem::human::synthetic::WorkerConfig;
use tandem::twin::{TwinConfig, TwinReport};

/// 100 randomised collaborative episodes (seeds 0-99; seed S's worker also
/// reaches into the shared storage unasked, at random times, 2 (S mod 5) times a minute).
/// Every task is done, every brick ends within 5 mm and 5° of its goal (none off the table),
/// and the hand never comes within 0.10 m of the robot while it moves. About 4 minutes in release on two
/// cores, so the README's test command skips it and `.ci/run` runs it on its own. Seeds 0-19
/// also write the executive's journal, and replaying each must give the same commands:
/// `cargo test --release --test collab -- --ignored --nocapture`.
/// The first this many seeds also write their executive's journal, and each is replayed.
const REPLAYED: u64 = 20;

fn journal_path(seed: u64) -> std::path::PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("collab/seed{seed}.jsonl"))
}

#[test]
#[ignore = "4 minutes in release; .ci/run runs it with --release --ignored"]
fn a_hundred_randomised_collaborative_walls_finish_on_goal_and_keep_the_hand_clear() {
    let set = tandem::task::load(Path::new("tasks/wall.toml")).expect("wall.toml loads");
    // TANDEM_COLLAB_SEEDS=3,17 runs only those seeds (to look at one).
    let seeds: Vec<u64> = match std::env::var("TANDEM_COLLAB_SEEDS") {
        Ok(list) => seed_list(&list).unwrap_or_else(|e| panic!("TANDEM_COLLAB_SEEDS: {e}")),
        Err(_) => (0..100).collect(),
    };
    let reports: Vec<(u64, f64, TwinReport)> = std::thread::scope(|scope| {
        let halves: Vec<_> = seeds
            .chunks(seeds.len().div_ceil(2).max(1))
            .map(|chunk| {
                let set = &set;
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|&seed| {
                            // 0 to 8 reaches a minute, so that `tandem run --seed S
                            // --reaches-per-minute R` repeats an episode.
                            let rate = (2 * (seed % 5)) as f64;
                            let config = TwinConfig {
                                seed,
                                max_time: 300.0,
                                journal: (seed < REPLAYED).then(|| journal_path(seed)),
                                ..TwinConfig::default()
                            };
                            let worker = WorkerConfig {
                                reaches_per_minute: rate,
                                ..WorkerConfig::default()
                            };
                            let r = tandem::twin::run_collaborative(set, &config, worker)
                                .expect("episode runs");
                            (seed, rate, r)
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        halves
            .into_iter()
            .flat_map(|h| h.join().expect("no panic"))
            .collect()
    });
    for (seed, rate, r) in &reports {
        eprintln!(
            "seed {seed}: makespan {:?} s (plan {:?}), by agent {:?}, rejections {}, reaches {} ({rate:.1}/min), min separation {:.3} m at {:?}, {:.3} m moving, {} walk-ins, worst {:.1} mm {:.2} deg",
            r.makespan_s,
            r.planned_makespan_s,
            r.tasks_by_agent,
            r.rejections,
            r.worker_reaches,
            r.min_separation_m.unwrap_or(f64::NAN),
            r.min_separation_at,
            r.min_separation_moving_m.unwrap_or(f64::NAN),
            r.walk_ins,
            r.worst_goal_distance_m * 1000.0,
            r.worst_goal_angle_deg
        );
    }
    let reached: u32 = reports.iter().map(|(_, _, r)| r.worker_reaches).sum();
    if seeds.len() == 100 {
        assert!(
            reached > 150,
            "the workers reached into the shared storage {reached} times"
        );
    }
    for (seed, _, r) in &reports {
        assert!(!r.timed_out, "seed {seed}: timed out");
        assert_eq!(r.tasks_done, r.tasks_total, "seed {seed}");
        assert_eq!(r.blocks_off_table, 0, "seed {seed}");
        assert!(r.faults.is_empty(), "seed {seed}: {:?}", r.faults);
        assert_eq!(r.blocks_at_goal, r.tasks_total, "seed {seed}");
        assert!(
            r.worst_goal_distance_m <= 0.005 && r.worst_goal_angle_deg <= 5.0,
            "seed {seed}: {:.1} mm, {:.2} deg",
            r.worst_goal_distance_m * 1000.0,
            r.worst_goal_angle_deg
        );
        // A moving robot keeps the clearance; a hand that walks into the robot at rest (it
        // stops when the hand reaches its protective distance) is counted apart.
        let sep = r.min_separation_moving_m.unwrap_or(f64::INFINITY);
        assert!(
            sep >= 0.10,
            "seed {seed}: the hand came within {sep:.3} m of the moving robot"
        );
    }
    // Replay: each journal, fed through a fresh executive, gives the same
    // command sequence.
    for seed in seeds.iter().copied().filter(|s| *s < REPLAYED) {
        let path = journal_path(seed);
        let log = tandem::executive::journal::read(&path).expect("the journal reads back");
        let replay = tandem::executive::journal::replay(&path, &log, |_, _| {}).expect("replays");
        assert_eq!(replay.divergence, None, "seed {seed}");
        assert_eq!(replay.updates, log.updates.len(), "seed {seed}");
        assert!(replay.commands >= set.tasks.len(), "seed {seed}");
        eprintln!(
            "seed {seed}: the journal's {} updates replay to the same {} commands",
            replay.updates, replay.commands
        );
    }
}

/// `3,17` as seeds. Every entry must be a seed and there must be one at least: a mistyped list
/// must not run no episode and pass.
fn seed_list(list: &str) -> Result<Vec<u64>, String> {
    let seeds = list
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<u64>()
                .map_err(|_| format!("{:?} is not a seed (give seeds like 3,17)", s.trim()))
        })
        .collect::<Result<Vec<u64>, String>>()?;
    if seeds.is_empty() {
        return Err("no seed given".into());
    }
    Ok(seeds)
}

#[test]
fn a_mistyped_seed_list_is_an_error_not_zero_episodes() {
    assert_eq!(seed_list("3,17"), Ok(vec![3, 17]));
    assert_eq!(seed_list(" 5 "), Ok(vec![5]));
    assert!(
        seed_list("3;17")
            .unwrap_err()
            .contains("\"3;17\" is not a seed")
    );
    assert!(
        seed_list("3,,17")
            .unwrap_err()
            .contains("\"\" is not a seed")
    );
    assert!(seed_list("").is_err());
    assert!(seed_list("seven").is_err());
}
