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
//! back. Its stand-in durations (the first allowed agent's) only shape the robot's plan.

use std::ops::Range;

use rayon::prelude::*;
use tandem_core::task::{Duration, Mode, PerPhase, TaskOption, TaskSet};

use crate::episode::{TwinConfig, TwinError, run_robot_only};

/// A spread below this (s) is written as a fixed duration: the twin is deterministic per seed,
/// and a phase that varies by less than this between seeds has no spread worth modelling.
pub const FIXED_BELOW: f64 = 0.05;

/// One task's measured phases, one row per seed that finished it.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskCalibration {
    pub task: String,
    /// Whether the task file lets the robot do it (only those are written back).
    pub robot_allowed: bool,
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

/// `set` with the robot allowed every task: where it was not, it gets the first allowed agent's
/// durations as a stand-in (and never rejects).
pub fn robot_only_variant(set: &TaskSet) -> Result<TaskSet, TwinError> {
    let robot = set.agent_index("robot").ok_or(TwinError::NoRobot)?;
    let mut variant = set.clone();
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
    Ok(variant)
}

/// Runs `set` robot-only in the physics for each seed of `seeds` (in parallel, on rayon's
/// pool) and gathers the robot's phases per task.
pub fn calibrate(
    set: &TaskSet,
    seeds: Range<u64>,
    config: &TwinConfig,
) -> Result<Calibration, TwinError> {
    let robot = set.agent_index("robot").ok_or(TwinError::NoRobot)?;
    let variant = robot_only_variant(set)?;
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
            modelled: None,
            samples,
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
