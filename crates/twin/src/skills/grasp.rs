//! Where the hand goes to pick and place a block: grasp poses for the yaws a block's symmetry
//! allows, placements corrected for where the block sits in the hand, and the IK that picks
//! a branch clear of the joint limits from which the straight descent can be followed.

use std::collections::VecDeque;

use k::nalgebra as na;

use tandem_agents::robot::driver::Arm;
use tandem_agents::robot::kinematics::{IkOptions, Pose};
use tandem_agents::robot::limits::limit_margin;
use tandem_agents::robot::motion;
use tandem_agents::robot::panda::{self, DOF};
use tandem_core::task::{Block, BlockShape};

use super::{RobotSkills, SkillError, Step};

impl<A: Arm> RobotSkills<A> {
    /// The TCP pose that grasps a block lying at `pose` (bottom centre), fingers across its
    /// narrow side, for the hand yaw `yaw_offset` (0 or pi) relative to the block.
    fn grasp_pose(spec: &Block, pose: &Pose, yaw_offset: f64) -> Pose {
        let (_, _, yaw) = pose.rotation.euler_angles();
        let height = grasp_height(spec);
        let lift = pose.rotation * na::Vector3::new(0.0, 0.0, height);
        Pose::from_parts(
            na::Translation3::from(pose.translation.vector + lift),
            na::UnitQuaternion::from_euler_angles(0.0, 0.0, yaw + yaw_offset)
                * na::UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
        )
    }

    /// The pose straight above `pose` at the height from which the robot enters the area.
    pub(super) fn above_area(&self, pose: &Pose) -> Pose {
        let z = pose.translation.z;
        Self::raised(pose, (self.config.above_area - z).max(self.config.approach))
    }

    fn raised(pose: &Pose, by: f64) -> Pose {
        Pose::from_parts(
            na::Translation3::from(pose.translation.vector + na::Vector3::new(0.0, 0.0, by)),
            pose.rotation,
        )
    }

    /// IK for the candidate TCP poses (the hand yaws a symmetric block allows). Each is
    /// solved from the current joints and from home, then from random starts; of the
    /// solutions that keep clear of the joint limits, the one nearest the current joints wins.
    /// A solution at a limit leaves the servo no room and gives wild joint-space paths.
    fn solve(&mut self, candidates: &[Pose]) -> Result<(Pose, [f64; DOF]), SkillError> {
        let q_now = self.arm.joint_state().q;
        let home = self.config.home;
        let seeded = IkOptions {
            attempts: 1,
            ..self.ik.clone()
        };
        let mut best: Option<(f64, Pose, [f64; DOF])> = None;
        let consider = |q: &[f64], target: &Pose, best: &mut Option<(f64, Pose, [f64; DOF])>| {
            let q: [f64; DOF] = std::array::from_fn(|j| q[j]);
            if !plausible(&q, target) {
                return;
            }
            let cost: f64 = (0..DOF).map(|j| (q[j] - q_now[j]).abs()).sum();
            if best.as_ref().is_none_or(|b| cost < b.0) {
                *best = Some((cost, *target, q));
            }
        };
        for target in candidates {
            for seed in [q_now, home, facing(&home, target)] {
                if let Ok(sol) = self.kin.ik(target, Some(&seed), &mut self.rng, &seeded) {
                    consider(&sol.q, target, &mut best);
                }
            }
        }
        if best.is_none() {
            for target in candidates {
                if let Ok(sol) = self.kin.ik(target, None, &mut self.rng, &self.ik) {
                    consider(&sol.q, target, &mut best);
                }
            }
        }
        best.map(|(_, p, q)| (p, q)).ok_or_else(|| {
            SkillError::Ik(format!(
                "TCP at {:.3?}",
                candidates[0].translation.vector.as_slice()
            ))
        })
    }

    /// For candidate low poses (a grasp, or a placement), the pose `rise` above one of them
    /// and its joints, such that the straight line from there down to it can be followed
    /// within the joint limits. The low pose is solved first, and the pose above from its
    /// joints, so both lie on one IK branch; the candidate nearest the current joints wins.
    pub(super) fn solve_descent(
        &mut self,
        lows: &[Pose],
        rise: f64,
    ) -> Result<(Pose, [f64; DOF], Pose), SkillError> {
        let q_now = self.arm.joint_state().q;
        let seeded = IkOptions {
            attempts: 1,
            ..self.ik.clone()
        };
        let mut best: Option<(f64, Pose, [f64; DOF], Pose)> = None;
        for low in lows {
            // The best-placed branch first; if its descent fails, other branches from
            // random starts.
            let mut branches: Vec<[f64; DOF]> = Vec::new();
            if let Ok((_, q)) = self.solve(std::slice::from_ref(low)) {
                branches.push(q);
            }
            for attempt in 0..=DESCENT_BRANCHES {
                if attempt > 0 {
                    match self.kin.ik(low, None, &mut self.rng, &self.ik) {
                        Ok(sol) => branches.push(std::array::from_fn(|j| sol.q[j])),
                        Err(_) => continue,
                    }
                }
                let Some(&q_low) = branches.last() else {
                    continue;
                };
                if !plausible(&q_low, low) {
                    continue;
                }
                let above = Self::raised(low, rise);
                let Ok(sol) = self.kin.ik(&above, Some(&q_low), &mut self.rng, &seeded) else {
                    continue;
                };
                let q_above: [f64; DOF] = std::array::from_fn(|j| sol.q[j]);
                if !plausible(&q_above, &above) {
                    continue;
                }
                let line = motion::cartesian_line(
                    &mut self.kin,
                    q_above,
                    low,
                    &self.limits,
                    self.dt,
                    &mut self.rng,
                );
                if line.is_err() {
                    continue;
                }
                let cost: f64 = (0..DOF).map(|j| (q_above[j] - q_now[j]).abs()).sum();
                if best.as_ref().is_none_or(|b| cost < b.0) {
                    best = Some((cost, above, q_above, *low));
                }
                break;
            }
        }
        best.map(|(_, a, q, l)| (a, q, l)).ok_or_else(|| {
            SkillError::Ik(format!(
                "no descent to {:.3?}",
                lows.first()
                    .map(|p| p.translation.vector.as_slice().to_vec())
            ))
        })
    }

    fn yaws(spec: &Block) -> Vec<f64> {
        use std::f64::consts::{FRAC_PI_2, PI};
        match spec.shape {
            BlockShape::Brick => vec![0.0, PI],
            BlockShape::Cube | BlockShape::Cylinder => vec![0.0, FRAC_PI_2, PI, -FRAC_PI_2],
        }
    }

    pub(super) fn pick_script(&mut self, block: usize) -> Result<VecDeque<Step>, SkillError> {
        let spec = self.blocks[block].clone();
        let (pose, _) = self.scene.blocks[block];
        let grasps: Vec<Pose> = Self::yaws(&spec)
            .into_iter()
            .map(|y| Self::grasp_pose(&spec, &pose, y))
            .collect();
        let (above, q_above, grasp) = self.solve_descent(&grasps, self.config.approach)?;
        let width = grip_width(&spec);
        let q_now = self.arm.joint_state().q;
        let mut steps =
            VecDeque::from([Step::Open((width + 0.03).min(2.0 * panda::FINGER_TRAVEL))]);
        steps.extend(self.transit(q_now, q_above));
        steps.extend([
            Step::Line(grasp),
            Step::Grasp(width),
            Step::Wait(0.1),
            Step::Line(above),
        ]);
        Ok(steps)
    }

    /// Whether the arm can reach `block` at all: some hand yaw the block allows has an IK
    /// solution within the joint limits at its grasp over the start and at its placement on
    /// the goal. A file whose brick lies out of reach is refused before an episode, not
    /// retried until the time limit. This is only the necessary condition, so that no brick
    /// the skills can lay is refused; each pose gets [`REACH_TRIES`] randomised solves. The
    /// skills' random state is restored after, so that checking changes no episode.
    pub fn check_reach(&mut self, block: usize) -> Result<(), OutOfReach> {
        let saved = self.rng.clone();
        let spec = self.blocks[block].clone();
        let start = crate::world::convert::pose_from_xyz_yaw(spec.start);
        let grasps: Vec<Pose> = Self::yaws(&spec)
            .into_iter()
            .map(|y| Self::grasp_pose(&spec, &start, y))
            .collect();
        let pick = self.any_ik(&grasps);
        let targets = self.place_targets(block);
        let place = pick && self.any_ik(&targets);
        self.rng = saved;
        let end = match (pick, place) {
            (false, _) => BrickEnd::Start,
            (true, false) => BrickEnd::Goal,
            (true, true) => return Ok(()),
        };
        Err(OutOfReach::at(&spec, end))
    }

    /// Whether any of `poses` has an IK solution within the joint limits.
    fn any_ik(&mut self, poses: &[Pose]) -> bool {
        (0..REACH_TRIES).any(|_| {
            poses
                .iter()
                .any(|p| self.kin.ik(p, None, &mut self.rng, &self.ik).is_ok())
        })
    }

    /// TCP poses that put `block` on its goal, one per hand yaw the block's symmetry allows.
    ///
    /// While the block is held, the targets correct for where it sits in the hand, as the
    /// camera sees it: a grasp is seldom centred, and the placement must be exact to 5 mm
    /// and 5°. Only the offset in the table plane, the height and the yaw are corrected; the
    /// TCP stays pointing down.
    pub(super) fn place_targets(&mut self, block: usize) -> Vec<Pose> {
        let spec = self.blocks[block].clone();
        let goal = crate::world::convert::pose_from_xyz_yaw(spec.goal);
        // Release a millimetre above the goal so that the block settles onto it.
        let goal = Self::raised(&goal, 0.001);
        let nominal: Vec<Pose> = Self::yaws(&spec)
            .into_iter()
            .map(|y| Self::grasp_pose(&spec, &goal, y))
            .collect();
        if !self.holding() {
            return nominal;
        }
        let tcp = self.tcp();
        let (block_pose, _) = self.scene.blocks[block];
        let (_, _, tcp_yaw) = tcp.rotation.euler_angles();
        let (_, _, block_yaw) = block_pose.rotation.euler_angles();
        // The block in the hand: offset in the TCP's yaw frame, height, and yaw.
        let d = block_pose.translation.vector - tcp.translation.vector;
        let unyaw = na::Rotation3::from_axis_angle(&na::Vector3::z_axis(), -tcp_yaw);
        let offset = unyaw * na::Vector3::new(d.x, d.y, 0.0);
        let dyaw = block_yaw - tcp_yaw;
        let (_, _, goal_yaw) = goal.rotation.euler_angles();
        Self::yaws(&spec)
            .into_iter()
            .map(|y| {
                let yaw = goal_yaw + y - dyaw;
                let turn = na::Rotation3::from_axis_angle(&na::Vector3::z_axis(), yaw);
                let xy = goal.translation.vector - turn * offset;
                Pose::from_parts(
                    na::Translation3::new(xy.x, xy.y, goal.translation.z - d.z),
                    na::UnitQuaternion::from_euler_angles(0.0, 0.0, yaw)
                        * na::UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
                )
            })
            .collect()
    }
}

/// Randomised IK solves per pose before a block is called out of reach: the IK restarts at
/// random, so one failed solve does not prove a pose unreachable.
const REACH_TRIES: usize = 3;

/// A block the robot may handle lies where the arm cannot pick or place it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "block {block}: its {end} ({:.3}, {:.3}, {:.3}) is out of the robot's reach (no inverse kinematics for the hand over it within the joint limits)",
    at[0], at[1], at[2]
)]
pub struct OutOfReach {
    pub block: String,
    pub end: BrickEnd,
    /// That end's position, table frame (m).
    pub at: [f64; 3],
}

impl OutOfReach {
    /// `end` of `block` out of reach, at the position `block` gives it.
    pub fn at(block: &Block, end: BrickEnd) -> Self {
        let p = match end {
            BrickEnd::Start => block.start,
            BrickEnd::Goal => block.goal,
        };
        OutOfReach {
            block: block.id.clone(),
            end,
            at: [p[0], p[1], p[2]],
        }
    }
}

/// Where a brick is picked or where it is placed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BrickEnd {
    Start,
    Goal,
}

impl std::fmt::Display for BrickEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            BrickEnd::Start => "start",
            BrickEnd::Goal => "goal",
        })
    }
}

/// Solutions closer than this to a joint limit (rad or m) are not used.
const LIMIT_MARGIN: f64 = 0.05;
/// Random IK branches tried for a descent when the nearest branch's line fails.
const DESCENT_BRANCHES: usize = 4;

/// How far the base joint may turn away from the target's azimuth (rad). Over a table, an arm
/// that faces away from its target reaches it over its own base, sweeping its links
/// through the cell.
const AZIMUTH_SLACK: f64 = 1.2;

/// Joints usable for a table-top reach of `target`: clear of the limits and facing it.
fn plausible(q: &[f64; DOF], target: &Pose) -> bool {
    let t = target.translation.vector;
    let azimuth = t.y.atan2(t.x);
    let off = (q[0] - azimuth + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    limit_margin(q) >= LIMIT_MARGIN && off.abs() <= AZIMUTH_SLACK
}

/// `home` turned at the base to face `target`, with the wrist turned to keep the hand's yaw:
/// an IK start on the branch a table-top reach wants.
fn facing(home: &[f64; DOF], target: &Pose) -> [f64; DOF] {
    let t = target.translation.vector;
    let azimuth = t.y.atan2(t.x);
    let (_, _, yaw) = target.rotation.euler_angles();
    let mut q = *home;
    q[0] = azimuth.clamp(panda::LIMITS[0].q_min + 0.1, panda::LIMITS[0].q_max - 0.1);
    // With the TCP pointing down, turning J1 by a turns the hand's yaw by a and J7 by b turns
    // it by -b; wrap the needed J7 into its range by the hand's half-turn symmetry.
    let mut q7 = home[6] + q[0] - yaw;
    let l = &panda::LIMITS[6];
    while q7 > l.q_max {
        q7 -= std::f64::consts::PI;
    }
    while q7 < l.q_min {
        q7 += std::f64::consts::PI;
    }
    q[6] = q7;
    q
}

/// Where the TCP grasps a block above its bottom: high enough that the finger tips (0.009 m
/// past the TCP) clear the surface below by 4 mm, and no higher than the block's middle
/// would need.
pub fn grasp_height(spec: &Block) -> f64 {
    let tip = panda::FINGER_PAD[2] + panda::FINGER_ORIGIN[2] - panda::TCP_OFFSET;
    (spec.size[2] / 2.0).max(tip + 0.004).min(spec.size[2])
}

/// The width across which the fingers close on a block.
pub fn grip_width(spec: &Block) -> f64 {
    match spec.shape {
        BlockShape::Brick | BlockShape::Cube => spec.size[1],
        BlockShape::Cylinder => spec.size[0],
    }
}
