//! Running a skill: its script of steps planned once, then issued to the arm one at a time and
//! polled until each is done.

use std::collections::VecDeque;

use tandem_agents::bt::{Action, LeafStatus};
use tandem_agents::robot::driver::{Arm, GripperStatus, JointTrajectory, MotionStatus};
use tandem_agents::robot::motion::{self, MotionError, MotionLimits};

use super::{RobotSkills, SkillError, Step};

impl<A: Arm> RobotSkills<A> {
    /// Runs the steps of `action`'s script; plans it with `plan` when none is running.
    pub(super) fn run(
        &mut self,
        action: Action,
        plan: impl FnOnce(&mut Self) -> Result<VecDeque<Step>, SkillError>,
    ) -> LeafStatus {
        if self.script.as_ref().is_none_or(|(a, _)| *a != action) {
            if self.clock < self.replan_at {
                // A plan just failed: the scene has not changed enough to try again yet.
                return LeafStatus::Failure;
            }
            match plan(self) {
                Ok(steps) => {
                    self.script = Some((action, steps));
                    self.issued = false;
                }
                Err(_) => {
                    self.stats.planning_failures += 1;
                    self.replan_at = self.clock + REPLAN_DELAY;
                    return LeafStatus::Failure;
                }
            }
        }
        loop {
            let Some((_, steps)) = &self.script else {
                return LeafStatus::Failure;
            };
            let Some(step) = steps.front().cloned() else {
                self.script = None;
                if action != Action::Evade {
                    self.resume_slow = false;
                }
                return LeafStatus::Success;
            };
            match self.advance(&step) {
                LeafStatus::Success => {
                    if let Some((_, steps)) = &mut self.script {
                        steps.pop_front();
                    }
                    self.issued = false;
                }
                other => {
                    if other == LeafStatus::Failure {
                        self.script = None;
                        self.issued = false;
                        self.replan_at = self.clock + REPLAN_DELAY;
                    }
                    return other;
                }
            }
        }
    }

    /// Issues a step, or polls it once issued.
    fn advance(&mut self, step: &Step) -> LeafStatus {
        if !self.issued {
            let q = self.arm.joint_state().q;
            let evading = self
                .script
                .as_ref()
                .is_some_and(|(a, _)| *a == Action::Evade);
            let limits = if evading {
                self.evade_limits
            } else if self.resume_slow {
                self.slow_limits
            } else {
                self.limits
            };
            let sent = match step {
                Step::Joint(goal) => {
                    let planned =
                        self.plan_motion(limits, |s, l| motion::joint_motion(q, *goal, l, s.dt));
                    self.send(planned)
                }
                Step::Line(target) => {
                    let planned = self.plan_motion(limits, |s, l| {
                        motion::cartesian_line(&mut s.kin, q, target, l, s.dt, &mut s.rng)
                    });
                    self.send(planned)
                }
                Step::Open(width) => self
                    .arm
                    .move_gripper(*width, 0.1)
                    .map_err(|e| SkillError::Ik(e.to_string())),
                Step::Grasp(width) => self
                    .arm
                    .grasp(
                        *width,
                        self.config.grasp_tolerance,
                        0.05,
                        self.config.grasp_force,
                    )
                    .map_err(|e| SkillError::Ik(e.to_string())),
                Step::Wait(_) => {
                    self.waited = 0.0;
                    Ok(())
                }
            };
            if sent.is_err() {
                self.stats.planning_failures += 1;
                return LeafStatus::Failure;
            }
            self.issued = true;
        }
        match step {
            Step::Joint(_) | Step::Line(_) => match self.arm.motion() {
                MotionStatus::Done | MotionStatus::Idle => LeafStatus::Success,
                MotionStatus::Moving { .. } => LeafStatus::Running,
                MotionStatus::Stopped | MotionStatus::Failed(_) => LeafStatus::Failure,
            },
            Step::Open(_) => match self.arm.gripper().status {
                GripperStatus::Reached => LeafStatus::Success,
                GripperStatus::Moving => LeafStatus::Running,
                _ => LeafStatus::Failure,
            },
            Step::Grasp(_) => match self.arm.gripper().status {
                GripperStatus::Holding => LeafStatus::Success,
                GripperStatus::Moving => LeafStatus::Running,
                _ => {
                    self.stats.grasp_retries += 1;
                    LeafStatus::Failure
                }
            },
            Step::Wait(seconds) => {
                self.waited += self.dt;
                if self.waited >= *seconds {
                    LeafStatus::Success
                } else {
                    LeafStatus::Running
                }
            }
        }
    }
}

impl<A: Arm> RobotSkills<A> {
    /// Plans a motion within `limits` and, on an arm with a velocity envelope (the FR3), slows
    /// it until it uses at most [`ENVELOPE_SHARE`] of the envelope everywhere.
    fn plan_motion(
        &mut self,
        limits: MotionLimits,
        mut plan: impl FnMut(&mut Self, &MotionLimits) -> Result<JointTrajectory, MotionError>,
    ) -> Result<JointTrajectory, MotionError> {
        let Some(arm) = self.config.wire else {
            return plan(self, &limits);
        };
        let mut limits = limits;
        for _ in 0..ENVELOPE_TRIES {
            let trajectory = plan(self, &limits)?;
            let used = arm.envelope_use(&trajectory) / ENVELOPE_SHARE;
            if used <= 1.0 {
                return Ok(trajectory);
            }
            limits = limits.slowed(used * 1.05);
        }
        // The driver checks the envelope too, and refuses what still breaks it.
        plan(self, &limits)
    }

    /// Hands a planned motion to the arm.
    fn send(&mut self, planned: Result<JointTrajectory, MotionError>) -> Result<(), SkillError> {
        let trajectory = planned?;
        self.arm
            .follow(trajectory)
            .map_err(|e| SkillError::Ik(e.to_string()))
    }
}

/// The share of the FR3's velocity envelope a planned motion may use. The simulated FR3's
/// measured velocity overshot a command close to the envelope by 18 % near joint 4's stop, and
/// the robot judges the measured velocity.
const ENVELOPE_SHARE: f64 = 0.7;
/// Re-timings tried to bring a motion within the envelope.
const ENVELOPE_TRIES: usize = 4;

/// After a planning failure, the skill waits this long before planning again (s).
const REPLAN_DELAY: f64 = 0.5;
