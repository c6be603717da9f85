//! The paper's benchmark cases (docs/study.md), drawn from a seed.
//!
//! Every case has two agents, `robot` and `human`, and one shared execution area. Each phase is
//! a two-mode normal mixture (normal execution and a failed attempt); the task file gives both
//! agents the same mixture, and samples are drawn per agent later.

use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::model::{Duration, Mode, Task, TaskOption, TaskSet};

pub const ROBOT: usize = 0;
pub const HUMAN: usize = 1;

/// Who may do a task.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Allocation {
    HumanOnly,
    RobotOnly,
    Allocatable,
}

/// The dependency pattern of a case: `(k, [a, b])` means task k's execution waits for a and b.
pub fn case_dependencies(case: u8) -> Vec<(usize, Vec<usize>)> {
    match case {
        2 | 5 => (0..12).map(|k| (k, vec![k + 4])).collect(),
        3 | 6 => complex_dependencies(16),
        8 => vec![(3, vec![0, 1]), (4, vec![0, 2]), (6, vec![4])],
        _ => Vec::new(),
    }
}

/// The paper's "complex dependencies" for 16 tasks, and the same pattern continued for larger
/// instances: within each block of four, k waits on tasks of the next block.
pub fn complex_dependencies(n: usize) -> Vec<(usize, Vec<usize>)> {
    let pattern: [&[usize]; 4] = [&[4, 5], &[4, 5, 6], &[5, 6, 7], &[6, 7]];
    let mut deps = Vec::new();
    for k in 0..n {
        let base = k - k % 4;
        let preds: Vec<usize> = pattern[k % 4]
            .iter()
            .map(|d| base + d)
            .filter(|&p| p < n)
            .collect();
        if !preds.is_empty() && base + 8 <= n {
            deps.push((k, preds));
        }
    }
    deps
}

/// Draws case `case` (1-8) with `seed`. Returns `None` for an unknown case.
pub fn case(case: u8, seed: u64) -> Option<TaskSet> {
    if !(1..=8).contains(&case) {
        return None;
    }
    // One stream per (case, seed), so case 3 seed 0 and case 4 seed 0 differ.
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ case as u64);
    let n = if case == 8 { 7 } else { 16 };
    let (allocation, deps) = if case == 7 {
        let deps = random_dag(n, 8, &mut rng);
        (Vec::new(), deps)
    } else {
        (draw_allocations(case, n, &mut rng), case_dependencies(case))
    };
    let mut tasks = Vec::with_capacity(n);
    for k in 0..n {
        let agents: Vec<usize> = if case == 7 {
            // A random non-empty subset of the two agents.
            match rng.random_range(0..3) {
                0 => vec![ROBOT],
                1 => vec![HUMAN],
                _ => vec![ROBOT, HUMAN],
            }
        } else {
            match allocation[k] {
                Allocation::RobotOnly => vec![ROBOT],
                Allocation::HumanOnly => vec![HUMAN],
                Allocation::Allocatable => vec![ROBOT, HUMAN],
            }
        };
        tasks.push(paper_task(k, &agents, &mut rng));
    }
    for (k, preds) in deps {
        tasks[k].after = preds;
    }
    let (name, description) = describe(case);
    Some(TaskSet {
        name: format!("case-{case}"),
        description: format!("{description} (seed {seed})"),
        agents: vec!["robot".into(), "human".into()],
        resources: vec!["assembly_area".into()],
        tasks,
        blocks: Vec::new(),
    })
    .map(|mut set| {
        set.name = name.to_string();
        set
    })
}

fn describe(case: u8) -> (&'static str, &'static str) {
    match case {
        1 => ("case-1", "no dependencies, fixed allocation"),
        2 => ("case-2", "chain dependencies k <- k+4, fixed allocation"),
        3 => ("case-3", "complex dependencies, fixed allocation"),
        4 => ("case-4", "no dependencies, allocatable tasks"),
        5 => ("case-5", "chain dependencies k <- k+4, allocatable tasks"),
        6 => ("case-6", "complex dependencies, allocatable tasks"),
        7 => ("case-7", "random dependency graph, random agent subsets"),
        _ => (
            "case-8",
            "seven tasks, small dependency graph, allocatable tasks",
        ),
    }
}

/// Cases 1-3: eight human-only and eight robot-only tasks. Others: tasks drawn without
/// replacement from eight candidates of each kind.
pub fn draw_allocations(case: u8, n: usize, rng: &mut ChaCha8Rng) -> Vec<Allocation> {
    let mut pool: Vec<Allocation> = if case <= 3 {
        [Allocation::HumanOnly, Allocation::RobotOnly]
            .iter()
            .flat_map(|&a| std::iter::repeat_n(a, n.div_ceil(2)))
            .collect()
    } else {
        [
            Allocation::HumanOnly,
            Allocation::RobotOnly,
            Allocation::Allocatable,
        ]
        .iter()
        .flat_map(|&a| std::iter::repeat_n(a, n.div_ceil(2).max(8)))
        .collect()
    };
    pool.shuffle(rng);
    pool.truncate(n);
    pool
}

/// One phase: two integer means from [1, 15), sorted; stds round(0.2 mean) and round(0.6 mean);
/// Dirichlet(1, 1) weights with the short mode the heavier.
pub fn paper_phase(rng: &mut ChaCha8Rng) -> Duration {
    let mut means = [
        rng.random_range(1..15) as f64,
        rng.random_range(1..15) as f64,
    ];
    means.sort_by(f64::total_cmp);
    let u: f64 = rng.random();
    let (heavy, light) = if u >= 0.5 { (u, 1.0 - u) } else { (1.0 - u, u) };
    Duration {
        modes: vec![
            Mode {
                mean: means[0],
                std: (0.2 * means[0]).round(),
                weight: heavy,
            },
            Mode {
                mean: means[1],
                std: (0.6 * means[1]).round(),
                weight: light,
            },
        ],
    }
}

/// A task `t{k:02}` for `agents` with paper-style phases and, when allocatable, a human
/// rejection probability drawn from Uniform(0, 1).
pub fn paper_task(k: usize, agents: &[usize], rng: &mut ChaCha8Rng) -> Task {
    let duration = [paper_phase(rng), paper_phase(rng), paper_phase(rng)];
    let reject_human = if agents.len() > 1 {
        rng.random::<f64>()
    } else {
        0.0
    };
    Task {
        id: format!("t{k:02}"),
        options: agents
            .iter()
            .map(|&agent| TaskOption {
                agent,
                duration: duration.clone(),
                reject: if agent == HUMAN { reject_human } else { 0.0 },
            })
            .collect(),
        after: Vec::new(),
        block: None,
        resources: [Vec::new(), vec![0], Vec::new()],
    }
}

/// A growing-network tree (each new task waits on one earlier task, chosen with probability
/// growing with its degree) plus `extra` random edges that keep the graph acyclic.
pub fn random_dag(n: usize, extra: usize, rng: &mut ChaCha8Rng) -> Vec<(usize, Vec<usize>)> {
    let mut preds: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut degree = vec![1usize; n];
    for k in 1..n {
        let total: usize = degree[..k].iter().sum();
        let mut pick = rng.random_range(0..total);
        let mut target = 0;
        while pick >= degree[target] {
            pick -= degree[target];
            target += 1;
        }
        preds[k].push(target);
        degree[target] += 1;
        degree[k] += 1;
    }
    let mut added = 0;
    let mut tries = 0;
    while added < extra && tries < 100 * extra.max(1) {
        tries += 1;
        let (a, b) = (rng.random_range(0..n), rng.random_range(0..n));
        // Edge b <- a: drop self loops, duplicates and anything that closes a cycle.
        if a == b || preds[b].contains(&a) || reaches(&preds, a, b) {
            continue;
        }
        preds[b].push(a);
        added += 1;
    }
    preds
        .into_iter()
        .enumerate()
        .filter(|(_, p)| !p.is_empty())
        .collect()
}

/// Whether `from` transitively waits on `to` (so an edge `to <- from` would close a cycle).
fn reaches(preds: &[Vec<usize>], from: usize, to: usize) -> bool {
    let mut stack = vec![from];
    let mut seen = vec![false; preds.len()];
    while let Some(v) = stack.pop() {
        if v == to {
            return true;
        }
        if !std::mem::replace(&mut seen[v], true) {
            stack.extend(&preds[v]);
        }
    }
    false
}

/// A paper-style random instance of `n` tasks for benchmarks and tests: the seed picks the
/// dependency shape (none, chains, complex, random DAG) and the allocation weights (fixed, or
/// with allocatable tasks).
pub fn random_instance(n: usize, seed: u64) -> TaskSet {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (n as u64) << 32 ^ 0x7a3d_e7a1);
    let shape = rng.random_range(0..4);
    let allocatable = rng.random_bool(0.5);
    let allocation = draw_allocations(if allocatable { 4 } else { 1 }, n, &mut rng);
    let deps = match shape {
        0 => Vec::new(),
        1 => (0..n.saturating_sub(4)).map(|k| (k, vec![k + 4])).collect(),
        2 => complex_dependencies(n),
        _ => random_dag(n, n / 2, &mut rng),
    };
    let mut tasks: Vec<Task> = (0..n)
        .map(|k| {
            let agents = match allocation[k] {
                Allocation::RobotOnly => vec![ROBOT],
                Allocation::HumanOnly => vec![HUMAN],
                Allocation::Allocatable => vec![ROBOT, HUMAN],
            };
            paper_task(k, &agents, &mut rng)
        })
        .collect();
    for (k, preds) in deps {
        tasks[k].after = preds;
    }
    let shape_name = ["ND", "XD", "CD", "DAG"][shape];
    TaskSet {
        name: format!("random-{n}-{seed}"),
        description: format!(
            "{shape_name}, {}",
            if allocatable { "allocatable" } else { "fixed" }
        ),
        agents: vec!["robot".into(), "human".into()],
        resources: vec!["assembly_area".into()],
        tasks,
        blocks: Vec::new(),
    }
}
