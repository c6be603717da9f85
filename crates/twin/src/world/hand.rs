//! The worker's hand in the physics: a kinematic body, palm and fingers as primitives, moved
//! by a [`HandSource`](tandem_agents::human::HandSource) each tick. It touches nothing: the
//! twin measures its distance to the robot (exactly, shape to shape) and judges safety on that,
//! and a hand that reaches a robot at rest is counted as walking into it, not simulated as a
//! kinematic body (infinite mass) shoving a servoed arm off its path, which no hand does (the
//! real arm would stop on the contact). It passes through blocks for the same reason: a
//! person's hand is compliant and careful with bricks, while a kinematic body that grazes one
//! launches it (in a collaborative seed the hand brushing the wall threw a brick 183 m). A
//! block the worker holds moves with the palm through a weld (`Cell::worker_grab`).
//!
//! The palm frame: origin at the palm's centre, x towards the fingertips, z out of the back of
//! the hand. The fingers are straight, as a reaching hand's are.

use rapier3d::prelude::*;

use super::convert;
use super::robot::{HAND_GROUP, RobotBody};

/// Palm half-extents (m): 9 cm long, 8.5 cm wide, 3 cm thick, an adult's.
const PALM_HALF: [f32; 3] = [0.045, 0.0425, 0.015];
/// Finger capsules: radius and the length between the cap centres (about 8 cm fingers).
const FINGER_RADIUS: f32 = 0.009;
const FINGER_LENGTH: f32 = 0.062;
/// Lateral offsets of the four fingers from the palm's centre line.
const FINGER_Y: [f32; 4] = [-0.03, -0.01, 0.01, 0.03];

/// The hand's body and colliders.
#[derive(Debug, Clone)]
pub struct HandBody {
    pub body: RigidBodyHandle,
    pub colliders: Vec<ColliderHandle>,
}

/// The hand's shapes in the palm frame.
pub fn hand_shapes() -> Vec<(SharedShape, Pose)> {
    let mut shapes = vec![(
        SharedShape::cuboid(PALM_HALF[0], PALM_HALF[1], PALM_HALF[2]),
        Pose::IDENTITY,
    )];
    // A capsule lies along its y axis; turn it onto x and put its base at the palm's edge.
    let along_x = Rotation::from_rotation_z(-std::f32::consts::FRAC_PI_2);
    for y in FINGER_Y {
        let centre = Vector::new(PALM_HALF[0] + FINGER_LENGTH / 2.0, y, 0.0);
        shapes.push((
            SharedShape::capsule_y(FINGER_LENGTH / 2.0, FINGER_RADIUS),
            Pose::from_parts(centre, along_x),
        ));
    }
    // The thumb: from the palm's side, pointing forward and out at 45°.
    let thumb_dir = Rotation::from_rotation_z(-std::f32::consts::FRAC_PI_4);
    let thumb_len = 0.045;
    let base = Vector::new(-0.01, PALM_HALF[1], 0.0);
    let centre = base + thumb_dir * Vector::new(0.0, thumb_len / 2.0, 0.0);
    shapes.push((
        SharedShape::capsule_y(thumb_len / 2.0, 0.011),
        Pose::from_parts(centre, thumb_dir),
    ));
    shapes
}

impl HandBody {
    /// Puts the hand in the world at `pose` (palm frame in the table frame).
    pub fn insert(physics: &mut PhysicsWorld, pose: &convert::Pose) -> HandBody {
        let body = physics.bodies.insert(
            RigidBodyBuilder::kinematic_position_based().pose(convert::pose_to_physics(pose)),
        );
        let groups = InteractionGroups::new(HAND_GROUP, Group::NONE, InteractionTestMode::And);
        let PhysicsWorld {
            bodies, colliders, ..
        } = physics;
        let handles = hand_shapes()
            .into_iter()
            .map(|(shape, at)| {
                let collider = ColliderBuilder::new(shape)
                    .position(at)
                    .friction(0.8)
                    .collision_groups(groups);
                colliders.insert_with_parent(collider, body, bodies)
            })
            .collect();
        HandBody {
            body,
            colliders: handles,
        }
    }

    /// Moves the hand to `pose` over the next step.
    pub fn move_to(&self, physics: &mut PhysicsWorld, pose: &convert::Pose) {
        if let Some(rb) = physics.bodies.get_mut(self.body) {
            rb.set_next_kinematic_position(convert::pose_to_physics(pose));
        }
    }

    pub fn pose(&self, physics: &PhysicsWorld) -> convert::Pose {
        physics
            .bodies
            .get(self.body)
            .map(|rb| convert::pose_from_physics(rb.position()))
            .unwrap_or_else(convert::Pose::identity)
    }
}

/// The closest approach between the hand and the robot.
#[derive(Clone, Debug, PartialEq)]
pub struct Separation {
    /// Metres; 0 when they touch.
    pub distance: f64,
    /// The robot link (URDF name, after lumping) that is closest.
    pub link: String,
}

/// The distance between the hand's colliders and the robot's, with parry's exact shape
/// distance. Pairs whose bounding boxes are already farther apart than the best distance so
/// far are skipped, so a hand far from the robot costs a few box tests.
pub fn separation(
    physics: &PhysicsWorld,
    hand: &HandBody,
    robot: &RobotBody,
) -> Option<Separation> {
    let colliders = &physics.colliders;
    let hand_parts: Vec<(&Collider, parry3d::bounding_volume::Aabb)> = hand
        .colliders
        .iter()
        .filter_map(|h| colliders.get(*h))
        .map(|c| (c, c.compute_aabb()))
        .collect();
    let mut best: Option<(f32, &str)> = None;
    for (link, handle) in &robot.colliders {
        let Some(rc) = colliders.get(*handle) else {
            continue;
        };
        let raabb = rc.compute_aabb();
        for (hc, haabb) in &hand_parts {
            let gap = aabb_gap(haabb, &raabb);
            if best.is_some_and(|(d, _)| gap >= d) {
                continue;
            }
            let Ok(d) =
                parry3d::query::distance(hc.position(), hc.shape(), rc.position(), rc.shape())
            else {
                continue;
            };
            if best.is_none_or(|(b, _)| d.distance < b) {
                best = Some((d.distance, link.as_str()));
            }
        }
    }
    best.map(|(d, link)| Separation {
        distance: d as f64,
        link: link.to_string(),
    })
}

/// For each of the robot's colliders (in `robot.colliders`' order), a lower bound of its
/// distance to the hand: the gap between their bounding boxes. Cheap; [`collider_distance`]
/// gives the exact one where it matters.
pub fn collider_gaps(physics: &PhysicsWorld, hand: &HandBody, robot: &RobotBody) -> Vec<f64> {
    let colliders = &physics.colliders;
    let hand_boxes: Vec<parry3d::bounding_volume::Aabb> = hand
        .colliders
        .iter()
        .filter_map(|h| colliders.get(*h))
        .map(|c| c.compute_aabb())
        .collect();
    robot
        .colliders
        .iter()
        .map(|(_, handle)| {
            // A collider that has gone is no part of the robot to keep clear of.
            let Some(rc) = colliders.get(*handle) else {
                return f64::INFINITY;
            };
            let raabb = rc.compute_aabb();
            hand_boxes
                .iter()
                .map(|h| aabb_gap(h, &raabb))
                .fold(f32::INFINITY, f32::min) as f64
        })
        .collect()
}

/// The exact distance (parry's) between the hand and the robot's collider number `index`
/// (in `robot.colliders`' order); a pair parry cannot measure counts by its boxes' gap, a
/// lower bound.
pub fn collider_distance(
    physics: &PhysicsWorld,
    hand: &HandBody,
    robot: &RobotBody,
    index: usize,
) -> f64 {
    let colliders = &physics.colliders;
    let Some(rc) = robot
        .colliders
        .get(index)
        .and_then(|(_, h)| colliders.get(*h))
    else {
        return f64::INFINITY;
    };
    hand.colliders
        .iter()
        .filter_map(|h| colliders.get(*h))
        .map(|hc| {
            match parry3d::query::distance(hc.position(), hc.shape(), rc.position(), rc.shape()) {
                Ok(d) => d.distance,
                Err(_) => aabb_gap(&hc.compute_aabb(), &rc.compute_aabb()),
            }
        })
        .fold(f32::INFINITY, f32::min) as f64
}

/// A lower bound of the distance between two boxes: the length of their gap on each axis.
fn aabb_gap(a: &parry3d::bounding_volume::Aabb, b: &parry3d::bounding_volume::Aabb) -> f32 {
    let gap = (a.mins - b.maxs).max(b.mins - a.maxs).max(Vector::ZERO);
    gap.length()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hand_has_a_palm_four_fingers_and_a_thumb_of_hand_size() {
        let shapes = hand_shapes();
        assert_eq!(shapes.len(), 6);
        let mut lo = Vector::splat(f32::MAX);
        let mut hi = Vector::splat(f32::MIN);
        for (s, at) in &shapes {
            let aabb = s.compute_aabb(at);
            lo = lo.min(aabb.mins);
            hi = hi.max(aabb.maxs);
        }
        let size = hi - lo;
        // 16 cm from the heel of the palm to the fingertips (adult hands measure 17-20 cm
        // from the wrist crease) and 11-13 cm across with the thumb.
        assert!((0.15..0.20).contains(&size.x), "{size:?}");
        assert!((0.10..0.14).contains(&size.y), "{size:?}");
    }
}
