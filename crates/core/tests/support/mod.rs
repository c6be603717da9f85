//! Random instances for the scheduler tests, drawn from a seed.
#![allow(dead_code)]

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tandem_core::scheduler::{Frozen, Observed, Schedule};
use tandem_core::task::{Duration, Task, TaskOption, TaskSet};

/// Knobs for [`small_set`].
#[derive(Clone, Copy, Debug)]
pub struct Shape {
    pub agents: usize,
    /// Give some preparations a second, shared resource.
    pub shared_storage: bool,
    /// Allow zero-length preparation and completion phases.
    pub zero_phases: bool,
}

impl Default for Shape {
    fn default() -> Self {
        Shape {
            agents: 2,
            shared_storage: true,
            zero_phases: true,
        }
    }
}

/// A small job: every execution uses the assembly area; random allocation, rejection
/// probabilities, integer durations and a random DAG.
pub fn small_set(n: usize, seed: u64, shape: Shape) -> TaskSet {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let agents: Vec<String> = ["robot", "human", "third"][..shape.agents]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let mut tasks = Vec::new();
    for k in 0..n {
        let mut allowed: Vec<usize> = (0..shape.agents).filter(|_| rng.random_bool(0.6)).collect();
        if allowed.is_empty() {
            allowed.push(rng.random_range(0..shape.agents));
        }
        let lo = if shape.zero_phases { 0 } else { 1 };
        let options = allowed
            .iter()
            .map(|&agent| TaskOption {
                agent,
                duration: [
                    Duration::fixed(rng.random_range(lo..5) as f64),
                    Duration::fixed(rng.random_range(1..6) as f64),
                    Duration::fixed(rng.random_range(lo..4) as f64),
                ],
                reject: if allowed.len() > 1 && rng.random_bool(0.5) {
                    (rng.random_range(0..100) as f64) / 100.0
                } else {
                    0.0
                },
            })
            .collect();
        let after = (0..k).filter(|_| rng.random_bool(0.2)).collect();
        let prep = if shape.shared_storage && rng.random_bool(0.4) {
            vec![1]
        } else {
            vec![]
        };
        tasks.push(Task {
            id: format!("t{k:02}"),
            options,
            after,
            block: None,
            resources: [prep, vec![0], vec![]],
        });
    }
    TaskSet {
        name: format!("small-{n}-{seed}"),
        description: String::new(),
        agents,
        resources: vec!["assembly_area".into(), "shared_storage".into()],
        tasks,
        blocks: vec![],
    }
}

/// A frozen past cut from `plan` at a random `now`: tasks started before now are observed with
/// their boundaries jittered by a tick (observations rarely match the plan).
pub fn frozen_from(plan: &Schedule, seed: u64) -> Frozen {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xf00d);
    let makespan = plan.makespan().max(1);
    let now = rng.random_range(0..makespan);
    let mut observed = std::collections::BTreeMap::new();
    for (i, t) in plan.tasks.iter().enumerate() {
        if t.start >= now {
            continue;
        }
        let mut jitter = |v: i64, lo: i64| (v + rng.random_range(-1..=1)).clamp(lo, now);
        let start = jitter(t.start, 0).min(now - 1).max(0);
        let mut last = start;
        let mut next = |v: i64| {
            (v < now).then(|| {
                last = jitter(v, last);
                last
            })
        };
        let execution_start = next(t.execution_start);
        let completion_start = execution_start.and_then(|_| next(t.completion_start));
        let end = completion_start.and_then(|_| next(t.end));
        observed.insert(
            i,
            Observed {
                agent: t.agent,
                start,
                execution_start,
                completion_start,
                end,
            },
        );
    }
    Frozen { now, observed }
}
