//! How fast the robot will move, at speed scale 1, on what is left of its motion: the speed
//! that speed and separation monitoring ([`crate::safety`]) scales against.
//!
//! ISO/TS 15066 sizes the protective distance by the robot's own speed. A bound that holds for
//! every motion (the fastest point of the fastest motion) makes a slow motion, a grasp or a
//! placing, crawl near the worker as if it were a fast one. So the bound here is per motion and
//! per part of the robot (each link of the arm's kinematic path with the colliders it carries).
//! A rigid body's velocity is affine in position, so the fastest point of a box it carries is
//! one of the box's corners: the bound of a part is the fastest corner of its colliders' boxes,
//! moved by the arm's kinematics along the trajectory's samples. The bound is taken over the
//! whole rest of the trajectory, so a motion that speeds up later is judged by its fastest part
//! from the start.

use k::nalgebra::Point3;
use tandem_agents::robot::driver::{JointTrajectory, MotionAhead};
use tandem_agents::robot::kinematics;
use tandem_agents::robot::panda::{self, DOF};

use crate::world::Cell;

/// The trajectory's samples are bounded every `STRIDE_S` seconds of planned time. A
/// minimum-jerk motion's speed changes by well under 1 % in that time; [`MARGIN`] covers it.
const STRIDE_S: f64 = 0.005;
/// Covers the speed between bounded samples and the finite difference's error.
const MARGIN: f64 = 1.05;
/// The step of the finite difference that gives a frame's velocity (s of planned time).
const STEP_S: f64 = 1e-4;

/// The robot's speed now and on the rest of its motion, at speed scale 1 (m/s).
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedSpeed {
    /// The fastest point at the arm's place on its trajectory.
    pub now: f64,
    /// The fastest point from here to the trajectory's end.
    pub ahead: f64,
    /// The fastest point of each part (see [`SpeedBound::parts`]) from here to the end.
    pub parts: Vec<f64>,
}

/// One part of the robot as the monitor judges it: its distance to the hand (a lower bound)
/// and the fastest its points will move on the rest of the motion at scale 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Part {
    pub distance: f64,
    pub speed: f64,
}

/// Bounds the speed of every robot collider along the trajectories the arm plays.
pub struct SpeedBound {
    kin: kinematics::Arm,
    /// The parts: each link on the base-to-TCP path that carries colliders.
    parts: Vec<String>,
    /// The corners of the boxes of the colliders each part carries, in the part's frame.
    /// A rigid body's velocity is affine in position, so its fastest point on a box is a
    /// corner; the fingers' boxes, open, span every place the fingers slide to.
    corners: Vec<Vec<Point3<f64>>>,
    /// Whether a part carries a finger, which slides on it at the gripper's speed.
    fingers: Vec<bool>,
    /// The part of each robot collider, in the cell's order.
    collider_part: Vec<usize>,
    /// Where each part's frame stands in [`kinematics::Arm::link_frames`]' list.
    frame_of: Vec<usize>,
    cache: Option<Profile>,
}

/// The bounds of one trajectory, every `stride` samples: the fastest point there, and the
/// fastest point of the robot and of each part from there to the end.
struct Profile {
    generation: u64,
    stride: usize,
    now: Vec<f64>,
    ahead: Vec<f64>,
    parts_ahead: Vec<Vec<f64>>,
}

impl SpeedBound {
    /// Reads the box corners of every robot collider from `cell`, for the arm of `kin`. A
    /// collider on a link that `kin`'s path does not carry makes the bound unknown (`None`).
    pub fn new(cell: &Cell, mut kin: kinematics::Arm) -> Option<SpeedBound> {
        let mut parts: Vec<String> = Vec::new();
        let mut corners: Vec<Vec<Point3<f64>>> = Vec::new();
        let mut fingers: Vec<bool> = Vec::new();
        let mut collider_part = Vec::new();
        for (link, handle) in &cell.robot.colliders {
            let carrier = kin.carrier(link)?;
            let frame = cell.robot.link_pose(&carrier, &cell.physics).ok()?;
            let collider = cell.physics.colliders.get(*handle)?;
            let pose = collider.position();
            let i = match parts.iter().position(|p| *p == carrier) {
                Some(i) => i,
                None => {
                    parts.push(carrier.clone());
                    corners.push(Vec::new());
                    fingers.push(false);
                    parts.len() - 1
                }
            };
            for v in collider.shape().compute_local_aabb().vertices() {
                let p = frame.inverse_transform_point(pose.transform_point(v));
                corners[i].push(Point3::new(p.x as f64, p.y as f64, p.z as f64));
            }
            fingers[i] |= carrier != *link;
            collider_part.push(i);
        }
        let names: Vec<String> = kin
            .link_frames(&[0.0; DOF])
            .ok()?
            .into_iter()
            .map(|(name, _)| name)
            .collect();
        let frame_of = parts
            .iter()
            .map(|p| names.iter().position(|n| n == p))
            .collect::<Option<Vec<usize>>>()?;
        Some(SpeedBound {
            kin,
            frame_of,
            parts,
            corners,
            fingers,
            collider_part,
            cache: None,
        })
    }

    /// The speed bound for what the arm says it will do; `gripper_moving` adds the fingers' own
    /// travel. `None` when the arm does not say, or the kinematics cannot follow its trajectory.
    pub fn planned(
        &mut self,
        ahead: Option<MotionAhead<'_>>,
        gripper_moving: bool,
    ) -> Option<PlannedSpeed> {
        // While the gripper moves, the fingers slide on the hand at half its width speed.
        let slide = if gripper_moving {
            panda::FINGER_SPEED / 2.0
        } else {
            0.0
        };
        let (now, ahead, k) = match ahead? {
            MotionAhead::Holding => (0.0, 0.0, None),
            MotionAhead::Trajectory {
                trajectory,
                index,
                generation,
            } => {
                if self
                    .cache
                    .as_ref()
                    .is_none_or(|p| p.generation != generation)
                {
                    self.cache = Some(self.profile(trajectory, generation)?);
                }
                let p = self.cache.as_ref()?;
                let k = (index / p.stride).min(p.now.len() - 1);
                (MARGIN * p.now[k], MARGIN * p.ahead[k], Some(k))
            }
        };
        let fingers = if self.fingers.contains(&true) {
            slide
        } else {
            0.0
        };
        let parts = (0..self.parts.len())
            .map(|i| {
                let own = match (k, &self.cache) {
                    (Some(k), Some(p)) => MARGIN * p.parts_ahead[k][i],
                    _ => 0.0,
                };
                own + if self.fingers[i] { slide } else { 0.0 }
            })
            .collect();
        Some(PlannedSpeed {
            now: now + fingers,
            ahead: ahead + fingers,
            parts,
        })
    }

    /// The robot's colliders (their numbers in the cell's order) that part `part` carries.
    pub fn colliders_of(&self, part: usize) -> impl Iterator<Item = usize> + '_ {
        self.collider_part
            .iter()
            .enumerate()
            .filter(move |(_, p)| **p == part)
            .map(|(c, _)| c)
    }

    /// Each part's distance to the hand (the nearest of its colliders, from `distances` in
    /// the cell's collider order) and its speed bound from `planned`.
    pub fn parts(&self, planned: &PlannedSpeed, distances: &[f64]) -> Vec<Part> {
        let mut parts: Vec<Part> = planned
            .parts
            .iter()
            .map(|&speed| Part {
                distance: f64::INFINITY,
                speed,
            })
            .collect();
        for (c, d) in distances.iter().enumerate() {
            if let Some(part) = self.collider_part.get(c).and_then(|&i| parts.get_mut(i)) {
                part.distance = part.distance.min(*d);
            }
        }
        parts
    }

    fn profile(&mut self, trajectory: &JointTrajectory, generation: u64) -> Option<Profile> {
        let n = trajectory.q.len();
        if n == 0 || trajectory.dq.len() != n {
            return None;
        }
        let stride = ((STRIDE_S / trajectory.dt).floor() as usize).max(1);
        let mut samples: Vec<Vec<f64>> = Vec::with_capacity(n / stride + 2);
        let mut k = 0;
        loop {
            // Between bounded samples the speed moves little; the last sample is bounded too.
            samples.push(self.sample_bound(&trajectory.q[k], &trajectory.dq[k])?);
            if k == n - 1 {
                break;
            }
            k = (k + stride).min(n - 1);
        }
        // Block b covers samples b·stride up to the next bounded sample: its bound is the
        // larger of its two ends, part by part.
        let last = samples.len() - 1;
        let mut parts_ahead: Vec<Vec<f64>> = (0..samples.len())
            .map(|b| {
                let next = &samples[(b + 1).min(last)];
                samples[b]
                    .iter()
                    .zip(next)
                    .map(|(a, c)| a.max(*c))
                    .collect()
            })
            .collect();
        let fastest = |v: &Vec<f64>| v.iter().copied().fold(0.0, f64::max);
        let now: Vec<f64> = parts_ahead.iter().map(fastest).collect();
        for b in (0..last).rev() {
            let (head, tail) = parts_ahead.split_at_mut(b + 1);
            for (a, c) in head[b].iter_mut().zip(&tail[0]) {
                *a = a.max(*c);
            }
        }
        let ahead = parts_ahead.iter().map(fastest).collect();
        Some(Profile {
            generation,
            stride,
            now,
            ahead,
            parts_ahead,
        })
    }

    /// The fastest point of each part at `q` moving at `dq` (m/s).
    fn sample_bound(&mut self, q: &[f64; DOF], dq: &[f64; DOF]) -> Option<Vec<f64>> {
        let here = self.kin.link_frames(q).ok()?;
        let next_q: Vec<f64> = q.iter().zip(dq).map(|(q, v)| q + v * STEP_S).collect();
        let next = self.kin.link_frames(&next_q).ok()?;
        self.frame_of
            .iter()
            .zip(&self.corners)
            .map(|(&f, corners)| {
                let (a, b) = (&here.get(f)?.1, &next.get(f)?.1);
                Some(
                    corners
                        .iter()
                        .map(|c| (b.transform_point(c) - a.transform_point(c)).norm() / STEP_S)
                        .fold(0.0, f64::max),
                )
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim_arm::SimArm;
    use crate::world::CellLayout;
    use tandem_agents::robot::kinematics::RobotModel;

    fn cell_at(q: [f64; DOF]) -> Cell {
        let set = tandem_core::task::load(&crate::repo_root().join("tasks/wall.toml"))
            .expect("wall loads");
        let mut cell =
            Cell::new(&RobotModel::panda(), &set, CellLayout::default(), 0.001).expect("a cell");
        SimArm::new(&mut cell, q).expect("an arm");
        cell
    }

    #[test]
    fn a_turn_of_the_first_joint_is_bounded_by_the_corner_farthest_from_its_axis() {
        let q = panda::Q_READY;
        let cell = cell_at(q);
        let mut bound = SpeedBound::new(&cell, kinematics::Arm::panda()).expect("a bound");
        let mut dq = [0.0; DOF];
        dq[0] = 1.0;
        let trajectory = JointTrajectory {
            dt: 0.001,
            q: vec![q; 3],
            dq: vec![dq; 3],
        };
        let planned = bound
            .planned(
                Some(MotionAhead::Trajectory {
                    trajectory: &trajectory,
                    index: 0,
                    generation: 1,
                }),
                false,
            )
            .expect("a bound for the trajectory");
        // Independently, from the physics: at 1 rad/s about joint 1's axis every point moves
        // at its distance from that axis; the base does not turn.
        let axis = cell
            .robot
            .link_pose("panda_link1", &cell.physics)
            .expect("link 1");
        let z = axis.rotation * rapier3d::prelude::Vector::Z;
        let mut farthest: f64 = 0.0;
        for (link, handle) in &cell.robot.colliders {
            if link == "panda_link0" {
                continue;
            }
            let c = cell.physics.colliders.get(*handle).expect("a collider");
            for v in c.shape().compute_local_aabb().vertices() {
                let r = c.position().transform_point(v) - axis.translation;
                farthest = farthest.max((r - z * r.dot(z)).length() as f64);
            }
        }
        let got = planned.ahead / MARGIN;
        assert!(
            (got - farthest).abs() < 1e-3 * farthest,
            "bound {got} m/s, farthest corner {farthest} m from the axis"
        );
        assert!((planned.now - planned.ahead).abs() < 1e-12);
        let base = planned.parts[bound.parts.iter().position(|p| p == "panda_link0").unwrap()];
        assert_eq!(base, 0.0, "the base does not move");
    }

    #[test]
    fn an_arm_that_holds_still_moves_only_its_fingers() {
        let cell = cell_at(panda::Q_READY);
        let mut bound = SpeedBound::new(&cell, kinematics::Arm::panda()).expect("a bound");
        let still = bound.planned(Some(MotionAhead::Holding), false).unwrap();
        assert_eq!((still.now, still.ahead), (0.0, 0.0));
        let gripping = bound.planned(Some(MotionAhead::Holding), true).unwrap();
        assert_eq!(gripping.ahead, panda::FINGER_SPEED / 2.0);
        assert!(
            bound.planned(None, false).is_none(),
            "an arm that does not say"
        );
    }
}
