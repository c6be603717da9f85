//! The task model: what a collaborative assembly job is, independent of any file format.
//!
//! Indices (`AgentIdx`, `TaskIdx`, ...) are positions in the owning [`TaskSet`]'s vectors;
//! ids are the names the task file uses.

use serde::{Deserialize, Serialize};

/// Position of an agent in [`TaskSet::agents`].
pub type AgentIdx = usize;
/// Position of a task in [`TaskSet::tasks`].
pub type TaskIdx = usize;
/// Position of a resource in [`TaskSet::resources`].
pub type ResourceIdx = usize;
/// Position of a block in [`TaskSet::blocks`].
pub type BlockIdx = usize;

/// The three phases of every subtask (paper, section III.B).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    /// Picking parts and moving to the workspace.
    Preparation,
    /// Work in the (possibly shared) workspace.
    Execution,
    /// Leaving the workspace, tidying up.
    Completion,
}

impl Phase {
    pub const ALL: [Phase; 3] = [Phase::Preparation, Phase::Execution, Phase::Completion];

    pub fn index(self) -> usize {
        self as usize
    }

    pub fn name(self) -> &'static str {
        match self {
            Phase::Preparation => "preparation",
            Phase::Execution => "execution",
            Phase::Completion => "completion",
        }
    }
}

/// One normal mode of a duration mixture, in seconds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mode {
    pub mean: f64,
    pub std: f64,
    pub weight: f64,
}

/// A phase duration: a mixture of normal modes whose weights sum to 1.
/// A fixed duration is one mode with `std = 0` and `weight = 1`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Duration {
    pub modes: Vec<Mode>,
}

impl Duration {
    pub fn fixed(seconds: f64) -> Self {
        Duration {
            modes: vec![Mode {
                mean: seconds,
                std: 0.0,
                weight: 1.0,
            }],
        }
    }

    /// True when the duration is a single mode without spread.
    pub fn is_fixed(&self) -> bool {
        self.modes.len() == 1 && self.modes[0].std == 0.0
    }

    /// The mixture mean in seconds.
    pub fn mean(&self) -> f64 {
        self.modes.iter().map(|m| m.weight * m.mean).sum()
    }

    /// The mixture's mean given that it lasts longer than `elapsed` seconds: each mode's
    /// truncated-normal mean, weighted by its weight times its mass beyond `elapsed`. With no
    /// mass left beyond it, `elapsed`. Like [`Duration::mean`], it is the unrounded mixture's:
    /// a planning estimate, not the mean of [`Duration::sample`]'s whole seconds.
    pub fn mean_beyond(&self, elapsed: f64) -> f64 {
        let (mut mass, mut sum) = (0.0, 0.0);
        for m in &self.modes {
            if m.std > 0.0 {
                let a = (elapsed - m.mean) / m.std;
                let tail = 1.0 - normal_cdf(a);
                if tail > 1e-12 {
                    let pdf = (-0.5 * a * a).exp() / (2.0 * std::f64::consts::PI).sqrt();
                    mass += m.weight * tail;
                    sum += m.weight * tail * (m.mean + m.std * pdf / tail);
                }
            } else if m.mean > elapsed {
                mass += m.weight;
                sum += m.weight * m.mean;
            }
        }
        if mass > 1e-12 {
            (sum / mass).max(elapsed)
        } else {
            elapsed
        }
    }

    /// One draw in seconds, as the paper samples: a mode by weight, a normal draw from it,
    /// rounded to whole seconds and at least 1. A fixed duration is returned as it is.
    pub fn sample<R: rand::Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        use rand::RngExt;
        use rand_distr::{Distribution, Normal};
        if self.is_fixed() {
            return self.modes[0].mean;
        }
        let u: f64 = rng.random();
        let mut acc = 0.0;
        let mut mode = self.modes[self.modes.len() - 1];
        for m in &self.modes {
            acc += m.weight;
            if u < acc {
                mode = *m;
                break;
            }
        }
        // A validated mode has a finite mean and std >= 0, so the normal exists.
        let draw = Normal::new(mode.mean, mode.std).map_or(mode.mean, |n| n.sample(rng));
        draw.round().max(1.0)
    }
}

/// The standard normal distribution function (Abramowitz and Stegun 7.1.26, |error| < 1.5e-7).
pub(crate) fn normal_cdf(z: f64) -> f64 {
    let x = z.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erf = 1.0 - poly * (-x * x).exp();
    if z >= 0.0 {
        0.5 * (1.0 + erf)
    } else {
        0.5 * (1.0 - erf)
    }
}

impl Duration {
    /// The mixture's `q`-quantile in seconds (bisection on its distribution function).
    pub fn quantile(&self, q: f64) -> f64 {
        if self.is_fixed() {
            return self.modes[0].mean;
        }
        let cdf = |x: f64| -> f64 {
            self.modes
                .iter()
                .map(|m| {
                    let step = if x >= m.mean { 1.0 } else { 0.0 };
                    m.weight
                        * if m.std > 0.0 {
                            normal_cdf((x - m.mean) / m.std)
                        } else {
                            step
                        }
                })
                .sum()
        };
        let spread = self
            .modes
            .iter()
            .map(|m| m.mean.abs() + 8.0 * m.std)
            .fold(1.0, f64::max);
        let (mut lo, mut hi) = (-spread, spread);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if cdf(mid) < q {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        hi.max(0.0)
    }
}

/// Per-phase values, indexed by [`Phase::index`].
pub type PerPhase<T> = [T; 3];

/// Seconds per task, per agent (in [`TaskSet::agents`] order) and per phase: a duration
/// sample, the means, or what was observed.
pub type AgentDurations = Vec<Vec<PerPhase<f64>>>;

/// One agent that may do a task, with its durations and its rejection probability.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskOption {
    pub agent: AgentIdx,
    pub duration: PerPhase<Duration>,
    /// Probability that this agent rejects the task when it is offered.
    pub reject: f64,
}

/// One subtask: pick and place one block, say.
#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    pub id: String,
    /// Allowed agents in file order; more than one means the task is allocatable.
    pub options: Vec<TaskOption>,
    /// This task's execution starts no earlier than the end of each listed task's execution.
    pub after: Vec<TaskIdx>,
    pub block: Option<BlockIdx>,
    /// Resources occupied by each phase (after merging `[defaults]`).
    pub resources: PerPhase<Vec<ResourceIdx>>,
}

impl Task {
    pub fn option_for(&self, agent: AgentIdx) -> Option<&TaskOption> {
        self.options.iter().find(|o| o.agent == agent)
    }

    pub fn is_allocatable(&self) -> bool {
        self.options.len() > 1
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BlockShape {
    Brick,
    Cube,
    Cylinder,
}

impl BlockShape {
    pub fn name(self) -> &'static str {
        match self {
            BlockShape::Brick => "brick",
            BlockShape::Cube => "cube",
            BlockShape::Cylinder => "cylinder",
        }
    }
}

/// A 3D-printed block for the digital twin.
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    pub id: String,
    pub shape: BlockShape,
    /// Metres (x, y, z); for a cylinder `[diameter, diameter, height]`.
    pub size: [f64; 3],
    pub color: String,
    /// x, y, z of the bottom centre and yaw (rad), table frame.
    pub start: [f64; 4],
    pub goal: [f64; 4],
}

/// A whole collaborative job: the validated content of one task file.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskSet {
    pub name: String,
    pub description: String,
    /// Display order.
    pub agents: Vec<String>,
    pub resources: Vec<String>,
    pub tasks: Vec<Task>,
    pub blocks: Vec<Block>,
}

impl TaskSet {
    /// Each task's place in a drawing of the dependency graph: its layer (the longest chain of
    /// predecessors) and its row within the layer, so the graph reads left to right as the job
    /// is built. Task sets are acyclic (the loader refuses cycles), so `n` passes settle every
    /// layer.
    pub fn graph_layout(&self) -> Vec<(usize, usize)> {
        let n = self.tasks.len();
        let mut depth = vec![0usize; n];
        for _ in 0..n {
            let mut changed = false;
            for (t, task) in self.tasks.iter().enumerate() {
                let d = task.after.iter().map(|&p| depth[p] + 1).max().unwrap_or(0);
                if d != depth[t] {
                    depth[t] = d;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        let mut used = std::collections::BTreeMap::<usize, usize>::new();
        (0..n)
            .map(|t| {
                let r = used.entry(depth[t]).or_default();
                let row = *r;
                *r += 1;
                (depth[t], row)
            })
            .collect()
    }

    pub fn task_index(&self, id: &str) -> Option<TaskIdx> {
        self.tasks.iter().position(|t| t.id == id)
    }

    pub fn agent_index(&self, name: &str) -> Option<AgentIdx> {
        self.agents.iter().position(|a| a == name)
    }

    /// The paper's rule for the shared area (the authors' simulation, which the simulated world
    /// and the rollout's futures both follow): the execution start of `task`, ready at tick
    /// `ready` and executing for `e` ticks, against the execution windows `[from, to)` of the
    /// coworkers' tasks under way, fixed when each of them started. `task` goes first only if
    /// its whole execution fits before a window and it does not depend on that task;
    /// otherwise it starts at the window's end.
    pub fn reserve_execution(
        &self,
        task: TaskIdx,
        ready: i64,
        e: i64,
        under_way: impl Iterator<Item = (TaskIdx, (i64, i64))> + Clone,
    ) -> i64 {
        let mut x = ready;
        // x only grows, each time to the end of a window, so it settles within one round more
        // than there are windows.
        for _ in 0..=under_way.clone().count() {
            let before = x;
            for (other, (cs, ce)) in under_way.clone() {
                let depends = self.tasks[task].after.contains(&other);
                if !depends && !self.executions_share(task, other) {
                    continue;
                }
                if cs >= x + e {
                    if depends {
                        x = x.max(ce);
                    }
                } else if ce > x {
                    x = ce;
                }
            }
            if x == before {
                break;
            }
        }
        x
    }

    /// Whether the executions of tasks `a` and `b` need a common resource (so cannot overlap).
    pub fn executions_share(&self, a: TaskIdx, b: TaskIdx) -> bool {
        let k = Phase::Execution.index();
        let (ra, rb) = (&self.tasks[a].resources[k], &self.tasks[b].resources[k]);
        ra.iter().any(|r| rb.contains(r))
    }

    pub fn resource_index(&self, name: &str) -> Option<ResourceIdx> {
        self.resources.iter().position(|r| r == name)
    }

    /// A duration table for [`Estimate::Seconds`](crate::scheduler::Estimate::Seconds): one
    /// sample per task, option and phase (per agent independently, as in the paper).
    pub fn sample_durations<R: rand::Rng + ?Sized>(&self, rng: &mut R) -> Vec<Vec<PerPhase<f64>>> {
        self.tasks
            .iter()
            .map(|t| {
                t.options
                    .iter()
                    .map(|o| [0, 1, 2].map(|k| o.duration[k].sample(rng)))
                    .collect()
            })
            .collect()
    }

    /// Number of tasks with more than one allowed agent.
    pub fn allocatable_count(&self) -> usize {
        self.tasks.iter().filter(|t| t.is_allocatable()).count()
    }

    /// Number of `after` edges.
    pub fn edge_count(&self) -> usize {
        self.tasks.iter().map(|t| t.after.len()).sum()
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    /// A short mode most of the time and a long, wide one sometimes, as the paper's phases.
    fn short_and_long() -> Duration {
        Duration {
            modes: vec![
                Mode {
                    mean: 3.0,
                    std: 0.6,
                    weight: 0.8,
                },
                Mode {
                    mean: 9.0,
                    std: 5.4,
                    weight: 0.2,
                },
            ],
        }
    }

    #[test]
    fn samples_follow_the_mixture_and_the_seed() {
        let d = short_and_long();
        let draw = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            (0..4000).map(|_| d.sample(&mut rng)).collect::<Vec<f64>>()
        };
        let a = draw(7);
        assert_eq!(a, draw(7), "the same seed gives the same draws");
        assert_ne!(a, draw(8));
        assert!(a.iter().all(|s| *s >= 1.0 && s.fract() == 0.0));
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        // Mixture mean 4.2; rounding and the floor at 1 shift it a little.
        assert!((mean - d.mean()).abs() < 0.3, "mean {mean}");
        // About a fifth of the draws come from the long mode (they exceed 6 far more often).
        let long = a.iter().filter(|s| **s >= 6.0).count() as f64 / a.len() as f64;
        assert!((0.1..0.3).contains(&long), "long share {long}");
        assert_eq!(
            Duration::fixed(2.5).sample(&mut ChaCha8Rng::seed_from_u64(0)),
            2.5
        );
    }

    /// The conditional mean against draws of the same mixture (unrounded) that last longer
    /// than the elapsed time; it never lies below the elapsed time and grows with it.
    #[test]
    fn the_mean_beyond_an_elapsed_time_is_the_conditional_mean() {
        use rand::RngExt;
        use rand_distr::{Distribution, Normal};
        let d = short_and_long();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let draws: Vec<f64> = (0..400_000)
            .map(|_| {
                let m = if rng.random::<f64>() < 0.8 {
                    d.modes[0]
                } else {
                    d.modes[1]
                };
                Normal::new(m.mean, m.std)
                    .expect("both modes have a finite mean and a positive std")
                    .sample(&mut rng)
            })
            .collect();
        let mut last = f64::NEG_INFINITY;
        for elapsed in [-50.0, 0.0, 2.0, 3.5, 5.0, 10.0, 20.0] {
            let beyond: Vec<f64> = draws.iter().copied().filter(|&x| x > elapsed).collect();
            let empirical = beyond.iter().sum::<f64>() / beyond.len() as f64;
            let exact = d.mean_beyond(elapsed);
            assert!(
                (exact - empirical).abs() < 0.05 * empirical.max(1.0),
                "elapsed {elapsed}: {exact} against {empirical} from {} draws",
                beyond.len()
            );
            assert!(
                exact >= elapsed && exact >= last,
                "elapsed {elapsed}: {exact}"
            );
            last = exact;
        }
        assert!((d.mean_beyond(-50.0) - d.mean()).abs() < 1e-9);
        // Past one mode, what is left is the other: beyond 6 s the short mode has no mass.
        assert!(d.mean_beyond(6.0) > 11.0);
        // A fixed duration: its value while it can still end there, then the elapsed time.
        assert_eq!(Duration::fixed(4.0).mean_beyond(1.0), 4.0);
        assert_eq!(Duration::fixed(4.0).mean_beyond(7.0), 7.0);
        // Far in the tail, with no mass left to weigh: the elapsed time, not a NaN.
        assert_eq!(Duration::fixed(4.0).mean_beyond(1e9), 1e9);
        let narrow = Duration {
            modes: vec![Mode {
                mean: 1.0,
                std: 0.1,
                weight: 1.0,
            }],
        };
        assert_eq!(narrow.mean_beyond(100.0), 100.0);
    }
}
