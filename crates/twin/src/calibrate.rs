//! Calibration: the robot's phase durations measured from its own motions in the twin, so
//! that the plan models the cell the robot really works in. A task file's robot durations are
//! guesses until then; `tandem calibrate` runs the job robot-only in the physics over several
//! seeds (the blocks' start jitter and the skills' IK restarts differ by seed), reads each
//! task's observed phases from the executive, and fits one normal mode per phase.
//!
//! The robot works alone here, so the durations are those of its motions, not of its waits for
//! the worker: the plan accounts for the worker through its resources, and the safety monitor's
//! holds are what the executive re-plans around. A task the robot may not do is still laid by
//! it, so that the bricks above it have something to stand on; it is measured but not written
//! back. Its stand-in durations (the first allowed agent's) only shape the robot's plan. Where
//! such a brick lies out of the robot's reach (a worker's storage on the worker's side), it is
//! put on its goal before the robot starts, if it stands on the table, or left out, if it
//! stands on other bricks and no task comes after it.

use std::ops::Range;

use rayon::prelude::*;
use tandem_core::task::{Duration, Mode, PerPhase, TaskOption, TaskSet};

use crate::episode::{TwinConfig, TwinError, out_of_reach, run_robot_only};

/// A spread below this (s) is written as a fixed duration: the twin is deterministic per seed,
/// and a phase that varies by less than this between seeds has no spread worth modelling.
pub const FIXED_BELOW: f64 = 0.05;

/// One task's measured phases, one row per seed that finished it.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskCalibration {
    pub task: String,
    /// Whether the task file lets the robot do it (only those are written back).
    pub robot_allowed: bool,
    /// Whether the robot lays its brick in calibration (not a human's brick out of its reach).
    pub laid: bool,
    /// The file's robot durations (their means), where it has them.
    pub modelled: Option<PerPhase<f64>>,
    /// Preparation, execution and completion (s) of each seed.
    pub samples: Vec<PerPhase<f64>>,
}

impl TaskCalibration {
    /// Mean and (sample) standard deviation of each phase.
    pub fn moments(&self) -> PerPhase<(f64, f64)> {
        std::array::from_fn(|p| {
            let xs: Vec<f64> = self.samples.iter().map(|s| s[p]).collect();
            let n = xs.len() as f64;
            let mean = xs.iter().sum::<f64>() / n.max(1.0);
            let var = if xs.len() > 1 {
                xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)
            } else {
                0.0
            };
            (mean, var.sqrt())
        })
    }

    /// The durations to write: one normal mode per phase (to the centisecond), fixed where the
    /// spread is below [`FIXED_BELOW`].
    pub fn fitted(&self) -> PerPhase<Duration> {
        let round = |x: f64| (x * 100.0).round() / 100.0;
        self.moments().map(|(mean, std)| {
            if std < FIXED_BELOW {
                Duration::fixed(round(mean).max(0.0))
            } else {
                Duration {
                    modes: vec![Mode {
                        mean: round(mean).max(0.0),
                        std: round(std),
                        weight: 1.0,
                    }],
                }
            }
        })
    }
}

/// What a calibration measured.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// In the task file's order.
    pub tasks: Vec<TaskCalibration>,
    /// Seeds whose episode did not lay every brick, with why; their phases are left out.
    pub failed: Vec<(u64, String)>,
    /// Simulated seconds of every episode that finished.
    pub makespans: Vec<f64>,
}

impl Calibration {
    /// The fitted robot durations of the tasks the robot may do, for
    /// [`tandem_core::task::edit::set_durations`].
    pub fn robot_durations(&self) -> Vec<(String, PerPhase<Duration>)> {
        self.tasks
            .iter()
            .filter(|t| t.robot_allowed && !t.samples.is_empty())
            .map(|t| (t.task.clone(), t.fitted()))
            .collect()
    }
}

/// A goal at most this high (m) stands on the table, so its brick can lie there from the start.
const ON_TABLE: f64 = 1e-3;

/// `set` with the robot allowed every task: where it was not, it gets the first allowed agent's
/// durations as a stand-in (and never rejects). A task the robot may not do and whose brick it
/// cannot reach is taken out: its brick lies on its goal from the start if the goal is on the
/// table, and is left out if not and no task comes after it. A robot's brick out of reach, or
/// a brick that can be neither, is an error.
pub fn robot_only_variant(set: &TaskSet, config: &TwinConfig) -> Result<TaskSet, TwinError> {
    let robot = set.agent_index("robot").ok_or(TwinError::NoRobot)?;
    let far = out_of_reach(set, config)?;
    let mut variant = set.clone();
    let (mut gone_tasks, mut gone_blocks) = (Vec::new(), Vec::new());
    for (t, task) in set.tasks.iter().enumerate() {
        let Some(block) = task.block else {
            continue;
        };
        let Some((_, e)) = far.iter().find(|(b, _)| *b == block) else {
            continue;
        };
        if task.option_for(robot).is_some() {
            return Err(e.clone().into());
        }
        let spec = &set.blocks[block];
        if spec.goal[2] <= ON_TABLE {
            variant.blocks[block].start = spec.goal;
        } else if let Some(next) = set.tasks.iter().find(|n| n.after.contains(&t)) {
            return Err(TwinError::CannotStandIn {
                task: task.id.clone(),
                block: spec.id.clone(),
                next: next.id.clone(),
            });
        } else {
            gone_blocks.push(block);
        }
        gone_tasks.push(t);
    }
    for task in &mut variant.tasks {
        if task.option_for(robot).is_none()
            && let Some(first) = task.options.first()
        {
            let stand_in = TaskOption {
                agent: robot,
                duration: first.duration.clone(),
                reject: 0.0,
            };
            task.options.insert(0, stand_in);
        }
    }
    Ok(without(variant, &gone_tasks, &gone_blocks))
}

/// `set` without the tasks `tasks` and the blocks `blocks`, the others renumbered: a task's
/// predecessors that are gone were done (or their bricks laid) before the job began.
fn without(mut set: TaskSet, tasks: &[usize], blocks: &[usize]) -> TaskSet {
    let renumber = |gone: &[usize], n: usize| -> Vec<Option<usize>> {
        let mut next = 0;
        (0..n)
            .map(|i| {
                (!gone.contains(&i)).then(|| {
                    next += 1;
                    next - 1
                })
            })
            .collect()
    };
    let task_to = renumber(tasks, set.tasks.len());
    let block_to = renumber(blocks, set.blocks.len());
    let mut kept = task_to.iter().map(Option::is_some);
    set.tasks.retain(|_| kept.next() == Some(true));
    let mut kept = block_to.iter().map(Option::is_some);
    set.blocks.retain(|_| kept.next() == Some(true));
    for task in &mut set.tasks {
        task.after = task.after.iter().filter_map(|&p| task_to[p]).collect();
        task.block = task.block.and_then(|b| block_to[b]);
    }
    set
}

/// Runs `set` robot-only in the physics for each seed of `seeds` (in parallel, on rayon's
/// pool) and gathers the robot's phases per task.
pub fn calibrate(
    set: &TaskSet,
    seeds: Range<u64>,
    config: &TwinConfig,
) -> Result<Calibration, TwinError> {
    let robot = set.agent_index("robot").ok_or(TwinError::NoRobot)?;
    let variant = robot_only_variant(set, config)?;
    let reports: Vec<(u64, Result<crate::TwinReport, TwinError>)> = seeds
        .into_par_iter()
        .map(|seed| {
            let config = TwinConfig {
                seed,
                ..config.clone()
            };
            (seed, run_robot_only(&variant, &config))
        })
        .collect();
    let mut tasks: Vec<TaskCalibration> = set
        .tasks
        .iter()
        .map(|t| TaskCalibration {
            task: t.id.clone(),
            robot_allowed: t.option_for(robot).is_some(),
            laid: variant.tasks.iter().any(|v| v.id == t.id),
            modelled: t
                .option_for(robot)
                .map(|o| std::array::from_fn(|p| o.duration[p].mean())),
            samples: Vec::new(),
        })
        .collect();
    let mut failed = Vec::new();
    let mut makespans = Vec::new();
    for (seed, report) in reports {
        let report = report?;
        let complete = report.tasks_done == report.tasks_total
            && report.faults.is_empty()
            && !report.timed_out;
        if !complete {
            let why = report.stopped.clone().unwrap_or_else(|| {
                format!(
                    "{} of {} tasks done{}",
                    report.tasks_done,
                    report.tasks_total,
                    if report.faults.is_empty() {
                        String::new()
                    } else {
                        format!(", faults: {}", report.faults.join("; "))
                    }
                )
            });
            failed.push((seed, why));
            continue;
        }
        makespans.extend(report.makespan_s);
        for phases in &report.phases {
            if let Some(t) = tasks.iter_mut().find(|t| t.task == phases.task) {
                t.samples.push(phases.seconds);
            }
        }
    }
    Ok(Calibration {
        tasks,
        failed,
        makespans,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn calibration(samples: Vec<PerPhase<f64>>) -> TaskCalibration {
        TaskCalibration {
            task: "t".into(),
            robot_allowed: true,
            laid: true,
            modelled: None,
            samples,
        }
    }

    #[test]
    fn tasks_taken_out_leave_the_rest_renumbered_and_their_edges_gone() {
        let text = std::fs::read_to_string(crate::repo_root().join("tasks/wall.toml"))
            .expect("tasks/wall.toml");
        let set = tandem_core::task::parse(&text, "wall.toml").expect("the shipped wall");
        // t02 out with b02 kept (it lies on its goal); t05 out with b05.
        let out = without(set.clone(), &[2, 5], &[5]);
        let ids: Vec<&str> = out.tasks.iter().map(|t| t.id.as_str()).collect();
        assert_eq!(ids, ["t00", "t01", "t03", "t04", "t06", "t07", "t08"]);
        let id = |i: usize| out.tasks[i].id.as_str();
        let after = |task: &str| -> Vec<&str> {
            let t = out
                .tasks
                .iter()
                .find(|t| t.id == task)
                .expect("a kept task");
            t.after.iter().map(|&p| id(p)).collect()
        };
        assert_eq!(after("t06"), ["t01"]);
        assert_eq!(after("t07"), ["t03"]);
        assert_eq!(after("t08"), ["t03", "t04"]);
        assert_eq!(out.blocks.len(), 8);
        for task in &out.tasks {
            let original = set
                .tasks
                .iter()
                .find(|t| t.id == task.id)
                .expect("in the wall");
            let block = |s: &TaskSet, b: Option<usize>| s.blocks[b.expect("a block")].id.clone();
            assert_eq!(block(&out, task.block), block(&set, original.block));
        }
    }

    #[test]
    fn a_phase_that_varies_gets_a_normal_mode_and_one_that_does_not_a_fixed_value() {
        let c = calibration(vec![[4.0, 1.4, 0.0], [5.0, 1.4, 0.0], [6.0, 1.42, 0.0]]);
        let [p, e, c] = c.fitted();
        assert_eq!(
            p.modes,
            vec![Mode {
                mean: 5.0,
                std: 1.0,
                weight: 1.0
            }]
        );
        assert!(e.is_fixed() && (e.mean() - 1.41).abs() < 1e-9, "{e:?}");
        assert_eq!(c, Duration::fixed(0.0));
    }
}
