//! What each leaf of the behavior tree does: the conditions it checks on the blackboard, and the
//! actions, which take the due task from the blackboard, check how far it got and run the
//! skill's script for the next stage.

use std::collections::VecDeque;

use crate::world::goal_error;
use tandem_agents::bt::{Action, Blackboard, Condition, LeafStatus, Skills};
use tandem_agents::robot::driver::Arm;
use tandem_agents::robot::motion;
use tandem_agents::robot::panda::{self, DOF};
use tandem_core::task::TaskIdx;

use super::{RobotSkills, SkillError, Stage, Step, grip_width};

impl<A: Arm> RobotSkills<A> {
    fn current(bb: &Blackboard) -> Option<(TaskIdx, Option<String>)> {
        bb.current().map(|d| (d.task, d.block.clone()))
    }

    fn pick(&mut self, bb: &mut Blackboard) -> LeafStatus {
        let Some((task, block)) = Self::current(bb) else {
            return LeafStatus::Failure;
        };
        if self.stage_of(task).is_some() {
            return LeafStatus::Success;
        }
        self.working = Some(task);
        let Some(block) = block.and_then(|id| self.block_index(&id).ok()) else {
            // A task without a block has nothing to pick: it is done by being visited.
            self.progress = Some((task, Stage::Retreated));
            return LeafStatus::Success;
        };
        // An evasion may have cut in after the fingers closed: the block is still in the
        // hand, and opening for a new pick would drop it from wherever the arm is now.
        if self.script.is_none() && self.holding() && self.in_hand(block) {
            self.progress = Some((task, Stage::Holding));
            return LeafStatus::Success;
        }
        let status = self.run(Action::Pick, |s| s.pick_script(block));
        if status == LeafStatus::Success {
            if self.holding() {
                self.progress = Some((task, Stage::Holding));
            } else {
                self.stats.grasp_retries += 1;
                return LeafStatus::Failure;
            }
        }
        status
    }

    fn transport(&mut self, bb: &mut Blackboard) -> LeafStatus {
        let Some((task, block)) = Self::current(bb) else {
            return LeafStatus::Failure;
        };
        match self.stage_of(task) {
            Some(s) if s >= Stage::Above => return LeafStatus::Success,
            Some(Stage::Holding) => {}
            _ => return LeafStatus::Failure,
        }
        let Some(block) = block.and_then(|id| self.block_index(&id).ok()) else {
            return LeafStatus::Success;
        };
        // While the worker brings a brick to the assembly area or uses it, carry the brick to
        // the waiting pose, out of the worker's paths, and hold it there; once the area is
        // free, go over the goal. A motion under way is finished first (switching mid-motion
        // would jerk the arm).
        let under_way = self
            .script
            .as_ref()
            .is_some_and(|(a, _)| *a == Action::Transport);
        if !under_way {
            let wait = self.config.wait;
            let keep_out = self.scene.area_claimed || !self.scene.area_free;
            if keep_out && self.at(&wait, 0.01) {
                return LeafStatus::Running;
            }
            self.to_wait = keep_out;
        }
        let to_wait = self.to_wait;
        let wait = self.config.wait;
        let status = self.run(Action::Transport, |s| {
            if to_wait {
                return Ok(VecDeque::from([Step::Joint(wait)]));
            }
            let targets = s.place_targets(block);
            let rise = targets
                .first()
                .map(|p| s.above_area(p).translation.z - p.translation.z)
                .unwrap_or(s.config.above_area);
            let (_, q, _) = s.solve_descent(&targets, rise)?;
            let q_now = s.arm.joint_state().q;
            Ok(VecDeque::from(s.transit(q_now, q)))
        });
        if status == LeafStatus::Success {
            if to_wait {
                self.to_wait = false;
                return LeafStatus::Running;
            }
            self.progress = Some((task, Stage::Above));
        }
        status
    }

    fn place(&mut self, bb: &mut Blackboard) -> LeafStatus {
        let Some((task, block)) = Self::current(bb) else {
            return LeafStatus::Failure;
        };
        match self.stage_of(task) {
            Some(s) if s >= Stage::Placed => return LeafStatus::Success,
            Some(Stage::Above) => {}
            _ => return LeafStatus::Failure,
        }
        let Some(block) = block.and_then(|id| self.block_index(&id).ok()) else {
            return LeafStatus::Success;
        };
        let width = grip_width(&self.blocks[block]);
        let status = self.run(Action::Place, |s| {
            // Straight down from above the goal, keeping the yaw the block is carried with.
            let tcp = s.tcp();
            let targets = s.place_targets(block);
            let target = targets
                .iter()
                .min_by(|a, b| {
                    a.rotation
                        .angle_to(&tcp.rotation)
                        .total_cmp(&b.rotation.angle_to(&tcp.rotation))
                })
                .copied()
                .ok_or_else(|| SkillError::Ik("no place pose".into()))?;
            let mut steps = VecDeque::new();
            let dx = tcp.translation.vector - target.translation.vector;
            if dx.x.hypot(dx.y) > ABOVE_TOLERANCE || dx.z < 0.0 {
                // Not above the goal: an evasion took the arm away after the transport. A line
                // from there straight to the goal would come in at a slant and sweep the block
                // through its neighbours, so go back over the goal first, by a line too (it is
                // high over the wall all the way, and slower than a joint move).
                let above = s.above_area(&target);
                let q = s.arm.joint_state().q;
                motion::cartesian_line(&mut s.kin, q, &above, &s.limits, s.dt, &mut s.rng)?;
                steps.push_back(Step::Line(above));
            }
            steps.extend([
                Step::Line(target),
                Step::Open((width + 0.02).min(2.0 * panda::FINGER_TRAVEL)),
                Step::Wait(0.1),
            ]);
            Ok(steps)
        });
        if status == LeafStatus::Success {
            self.progress = Some((task, Stage::Placed));
        }
        status
    }

    fn retreat(&mut self, bb: &mut Blackboard) -> LeafStatus {
        let Some((task, _)) = Self::current(bb) else {
            return LeafStatus::Failure;
        };
        match self.stage_of(task) {
            Some(Stage::Retreated) => return LeafStatus::Success,
            Some(Stage::Placed) => {}
            _ => return LeafStatus::Failure,
        }
        let status = self.run(Action::Retreat, |s| {
            let tcp = s.tcp();
            let up = s.above_area(&tcp);
            Ok(VecDeque::from([Step::Line(up)]))
        });
        if status == LeafStatus::Success {
            self.progress = Some((task, Stage::Retreated));
            self.settle = 0.0;
        }
        status
    }

    fn finish(&mut self, bb: &mut Blackboard, dt: f64) -> LeafStatus {
        let Some((task, block)) = Self::current(bb) else {
            return LeafStatus::Failure;
        };
        if self.stage_of(task) != Some(Stage::Retreated) {
            return LeafStatus::Failure;
        }
        let Some(block) = block.and_then(|id| self.block_index(&id).ok()) else {
            bb.finish_current();
            self.progress = None;
            self.working = None;
            return LeafStatus::Success;
        };
        let (pose, at_rest) = self.scene.blocks[block];
        let (distance, angle) = goal_error(&self.blocks[block], &pose);
        let placed = distance <= self.config.goal_distance && angle <= self.config.goal_angle;
        if placed && at_rest {
            bb.finish_current();
            self.progress = None;
            self.working = None;
            return LeafStatus::Success;
        }
        self.settle += dt;
        if self.settle < self.config.settle_time && (placed || !at_rest) {
            return LeafStatus::Running;
        }
        // Misplaced: pick it again from where it lies.
        self.stats.place_retries += 1;
        self.progress = None;
        LeafStatus::Failure
    }

    fn go_to(&mut self, action: Action, q: [f64; DOF]) -> LeafStatus {
        if self.script.is_none() && self.at(&q, 0.01) {
            return LeafStatus::Success;
        }
        self.run(action, |_| Ok(VecDeque::from([Step::Joint(q)])))
    }
}

/// How far (m, in the table plane) the TCP may be from over its placement for the placement to
/// go straight down from where it is.
const ABOVE_TOLERANCE: f64 = 0.005;

impl<A: Arm> Skills for RobotSkills<A> {
    fn check(&mut self, c: Condition, bb: &Blackboard) -> bool {
        match c {
            Condition::HumanNear => bb.human_near,
            Condition::HasDueTask => bb.current().is_some(),
        }
    }

    fn act(&mut self, a: Action, bb: &mut Blackboard, dt: f64) -> LeafStatus {
        match a {
            Action::Evade => {
                self.resume_slow = true;
                let safe = self.config.safe;
                if self.script.is_none() && self.at(&safe, 0.01) {
                    // Hold there while the human stays.
                    return LeafStatus::Running;
                }
                match self.run(Action::Evade, |s| s.evade_script()) {
                    LeafStatus::Success => LeafStatus::Running,
                    other => other,
                }
            }
            Action::Pick => self.pick(bb),
            Action::Transport => self.transport(bb),
            Action::WaitForArea => {
                if self.scene.area_free {
                    LeafStatus::Success
                } else {
                    LeafStatus::Running
                }
            }
            Action::Place => self.place(bb),
            Action::Retreat => self.retreat(bb),
            Action::FinishTask => self.finish(bb, dt),
            Action::GoHome => {
                let home = self.config.home;
                self.go_to(Action::GoHome, home)
            }
        }
    }

    fn halt(&mut self, a: Action, _bb: &mut Blackboard) {
        if self.script.as_ref().is_some_and(|(s, _)| *s == a) {
            self.arm.stop();
            self.script = None;
            self.issued = false;
        }
    }
}
