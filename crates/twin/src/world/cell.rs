//! The collaborative cell in Rapier: the table, the black assembly plate, the three part
//! storages, the named zones, the Panda and the task file's blocks.
//!
//! The table frame is the world frame: its origin is on the table top under the robot's base,
//! x points away from the robot towards the worker's side of the plate, z up. The plate is
//! inset flush with the table top, so block goals at z = 0 sit on it.

use rapier3d::prelude::*;

use super::convert::{self, vec_to_physics};
use super::hand::{HandBody, Separation, collider_distance, collider_gaps, separation};
use super::robot::{BLOCK_GROUP, HAND_GROUP, ROBOT_GROUP, RobotBody, RobotBodyError, STATIC_GROUP};
use tandem_agents::robot::kinematics::RobotModel;
use tandem_core::task::{Block, BlockShape, TaskSet};

/// PLA, g/cm³ = 1000 kg/m³ per unit.
pub const PLA_DENSITY: f64 = 1240.0;
/// The cell's typical object size (m), for rapier's tolerances: the size of a brick.
pub const LENGTH_UNIT: f64 = 0.02;
/// PLA on PLA and on the plate's coating; the finger pads are rubber-tipped (1.0).
pub const BLOCK_FRICTION: f64 = 0.6;
pub const TABLE_FRICTION: f64 = 0.5;

pub use tandem_agents::layout::{
    ASSEMBLY_AREA, CellLayout, ROBOT_STORAGE, SHARED_STORAGE, WORKER_STORAGE, Zone,
};

/// A block in the physics.
#[derive(Clone, Debug)]
pub struct BlockBody {
    pub spec: Block,
    pub body: RigidBodyHandle,
    pub collider: ColliderHandle,
}

/// Why the cell could not be built.
#[derive(Debug, thiserror::Error)]
pub enum CellError {
    #[error(transparent)]
    Robot(#[from] RobotBodyError),
    #[error("block {id}: {why}")]
    Block { id: String, why: String },
}

/// The physics world of the cell with handles to what is in it.
pub struct Cell {
    pub physics: PhysicsWorld,
    pub layout: CellLayout,
    pub robot: RobotBody,
    pub blocks: Vec<BlockBody>,
    pub table: RigidBodyHandle,
    /// Simulated seconds since the start.
    pub time: f64,
    pub dt: f64,
    /// The block welded to the hand while both fingers press it, and the weld.
    grasped: Option<(usize, ImpulseJointHandle)>,
    /// The worker's hand, once a hand source is in the episode.
    hand: Option<HandBody>,
    /// The block the worker's hand holds, and the weld.
    worker_grasp: Option<(usize, ImpulseJointHandle)>,
}

impl Cell {
    /// A cell with the robot (base at the table frame's origin) and the task set's blocks at
    /// their start poses. The physics runs at `dt` seconds a step (the arm's 1 kHz: 0.001).
    pub fn new(
        model: &RobotModel,
        set: &TaskSet,
        layout: CellLayout,
        dt: f64,
    ) -> Result<Cell, CellError> {
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, 0.0, -9.81);
        let params = &mut physics.integration_parameters;
        params.dt = dt as Real;
        // At 1 kHz one substep is enough; rapier rebuilds the multibody's mass matrix at every
        // substep (most of a step's cost), so the solver iterates within the one substep
        // instead. Measured in `tandem bench twin`.
        params.num_solver_iterations = 1;
        // Rapier's tolerances scale with its length unit, 1 m by default: 5 mm of allowed
        // penetration and 20 mm of speculative contact margin. Our blocks are 2-6 cm, placed
        // 2 mm apart, so a descending brick's margin reached its neighbour and tipped it.
        params.length_unit = LENGTH_UNIT as Real;
        params.num_internal_pgs_iterations = 4;
        let robot = RobotBody::insert(model, Pose::IDENTITY, &mut physics)?;
        let table = Self::insert_table(&mut physics, &layout);
        let mut blocks = Vec::with_capacity(set.blocks.len());
        for spec in &set.blocks {
            blocks.push(Self::insert_block(&mut physics, spec)?);
        }
        Ok(Cell {
            physics,
            layout,
            robot,
            blocks,
            table,
            time: 0.0,
            dt,
            grasped: None,
            hand: None,
            worker_grasp: None,
        })
    }

    fn insert_table(physics: &mut PhysicsWorld, layout: &CellLayout) -> RigidBodyHandle {
        let table = physics.bodies.insert(RigidBodyBuilder::fixed());
        let groups = InteractionGroups::new(
            STATIC_GROUP,
            ROBOT_GROUP | BLOCK_GROUP | HAND_GROUP,
            InteractionTestMode::And,
        );
        let [x0, y0] = layout.table_min;
        let [x1, y1] = layout.table_max;
        let thickness = 0.05;
        let top = ColliderBuilder::cuboid(
            ((x1 - x0) / 2.0) as Real,
            ((y1 - y0) / 2.0) as Real,
            (thickness / 2.0) as Real,
        )
        .translation(vec_to_physics([
            (x0 + x1) / 2.0,
            (y0 + y1) / 2.0,
            -thickness / 2.0,
        ]))
        .friction(TABLE_FRICTION as Real)
        .collision_groups(groups);
        let PhysicsWorld {
            bodies, colliders, ..
        } = physics;
        colliders.insert_with_parent(top, table, bodies);
        table
    }

    fn insert_block(physics: &mut PhysicsWorld, spec: &Block) -> Result<BlockBody, CellError> {
        let bad = |why: &str| CellError::Block {
            id: spec.id.clone(),
            why: why.to_string(),
        };
        let [sx, sy, sz] = spec.size;
        if !(sx > 0.0 && sy > 0.0 && sz > 0.0) || spec.start.iter().any(|v| !v.is_finite()) {
            return Err(bad("size and start must be finite and positive"));
        }
        let shape = match spec.shape {
            BlockShape::Brick | BlockShape::Cube => {
                ColliderBuilder::cuboid((sx / 2.0) as Real, (sy / 2.0) as Real, (sz / 2.0) as Real)
            }
            BlockShape::Cylinder => {
                ColliderBuilder::cylinder((sz / 2.0) as Real, (sx / 2.0) as Real)
                    // rapier's cylinder stands on its y axis; ours on z.
                    .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0))
            }
        };
        let collider = shape
            .density(PLA_DENSITY as Real)
            .friction(BLOCK_FRICTION as Real)
            .collision_groups(InteractionGroups::new(
                BLOCK_GROUP,
                ROBOT_GROUP | BLOCK_GROUP | STATIC_GROUP | HAND_GROUP,
                InteractionTestMode::And,
            ));
        let [x, y, z, yaw] = spec.start;
        let pose = convert::pose_to_physics(&convert::pose_from_xyz_yaw([x, y, z + sz / 2.0, yaw]));
        let body = physics.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(pose)
                // No CCD: at 1 kHz and the arm's speeds a block moves well under its own size
                // per step, and CCD's extra pass cost more than the blocks themselves.
                .ccd_enabled(false),
        );
        let PhysicsWorld {
            bodies, colliders, ..
        } = physics;
        let collider = colliders.insert_with_parent(collider, body, bodies);
        Ok(BlockBody {
            spec: spec.clone(),
            body,
            collider,
        })
    }

    /// The block that both finger pads touch now, if any.
    pub fn block_between_fingers(&self) -> Option<usize> {
        let pads = |link: &str| -> Vec<ColliderHandle> {
            self.robot
                .colliders
                .iter()
                .filter(|(n, _)| n == link)
                .map(|(_, c)| *c)
                .collect()
        };
        let (left, right) = (
            pads(tandem_agents::robot::panda::LEFT_FINGER_LINK),
            pads(tandem_agents::robot::panda::RIGHT_FINGER_LINK),
        );
        let touches = |pads: &[ColliderHandle], block: ColliderHandle| {
            pads.iter().any(|p| {
                self.physics
                    .narrow_phase
                    .contact_pair(*p, block)
                    .is_some_and(|pair| pair.has_any_active_contact())
            })
        };
        self.blocks
            .iter()
            .position(|b| touches(&left, b.collider) && touches(&right, b.collider))
    }

    /// Welds `block` to the hand where it is now. The weld is allowed to keep a grasp
    /// stable: the arm engages it only while both fingers press the block, and opening the
    /// hand releases it. Without it, the soft contacts let a held brick turn by several
    /// degrees in transport.
    pub fn attach_to_hand(&mut self, block: usize) {
        if self.grasped.is_some_and(|(b, _)| b == block) {
            return;
        }
        self.release_from_hand();
        let Some(body) = self.blocks.get(block).map(|b| b.body) else {
            return;
        };
        let Some(hand_body) = self.robot.body_of(tandem_agents::robot::panda::HAND_LINK) else {
            return;
        };
        self.grasped = self.weld(hand_body, body, true).map(|joint| (block, joint));
    }

    /// A fixed joint that holds `held` at its current pose relative to `holder`.
    fn weld(
        &mut self,
        holder: RigidBodyHandle,
        held: RigidBodyHandle,
        contacts: bool,
    ) -> Option<ImpulseJointHandle> {
        let (hb, bb) = (
            self.physics.bodies.get(holder)?,
            self.physics.bodies.get(held)?,
        );
        let frame1 = hb.position().inverse() * *bb.position();
        let joint = FixedJointBuilder::new()
            .local_frame1(frame1)
            .local_frame2(Pose::IDENTITY)
            .contacts_enabled(contacts);
        Some(
            self.physics
                .impulse_joints
                .insert(holder, held, joint, true),
        )
    }

    pub fn release_from_hand(&mut self) {
        if let Some((_, h)) = self.grasped.take() {
            self.physics.impulse_joints.remove(h, true);
        }
    }

    /// The worker's hand takes `block` where it is now: a weld from the palm, with contacts
    /// between the two off (the hand's shapes are a coarse envelope; a real hand's fingers
    /// wrap the brick). Nothing happens without a hand in the cell.
    pub fn worker_grab(&mut self, block: usize) {
        self.worker_release();
        let (Some(hand), Some(b)) = (&self.hand, self.blocks.get(block)) else {
            return;
        };
        let (palm, body) = (hand.body, b.body);
        self.worker_grasp = self.weld(palm, body, false).map(|joint| (block, joint));
    }

    pub fn worker_release(&mut self) {
        if let Some((_, h)) = self.worker_grasp.take() {
            self.physics.impulse_joints.remove(h, true);
        }
    }

    /// The block the worker's hand holds, if any.
    pub fn worker_holds(&self) -> Option<usize> {
        self.worker_grasp.map(|(b, _)| b)
    }

    /// The block welded to the hand, if any.
    pub fn attached(&self) -> Option<usize> {
        self.grasped.map(|(b, _)| b)
    }

    /// One physics step of `dt`.
    pub fn step(&mut self) {
        self.robot.watch_limits(&mut self.physics);
        self.physics.step();
        self.time += self.dt;
    }

    /// Puts the worker's hand into the cell at `pose` (palm frame, table frame); moves it
    /// there if it is in already.
    pub fn place_hand(&mut self, pose: &convert::Pose) {
        match &self.hand {
            Some(hand) => hand.move_to(&mut self.physics, pose),
            None => self.hand = Some(HandBody::insert(&mut self.physics, pose)),
        }
    }

    /// The worker has left the cell: the hand's body goes, and with it any separation.
    pub fn remove_hand(&mut self) {
        self.worker_release();
        if let Some(hand) = self.hand.take() {
            self.physics.remove_body(hand.body);
        }
    }

    /// The speed of the robot's fastest link body, at its centre of mass (m/s): what the
    /// evade mode of speed and separation monitoring judges by.
    pub fn link_speed(&self) -> f64 {
        self.robot
            .links()
            .filter_map(|(_, h)| self.physics.bodies.get(h))
            .map(|b| b.linvel().length() as f64)
            .fold(0.0, f64::max)
    }

    /// The speed of the robot's fastest point (m/s): for each collider, its body's linear
    /// speed plus its angular speed times the collider's farthest reach from the body's centre
    /// of mass. A link that turns about its own centre moves its ends though its centre stands.
    pub fn robot_speed(&self) -> f64 {
        let bodies = &self.physics.bodies;
        self.robot
            .colliders
            .iter()
            .filter_map(|(_, c)| {
                let collider = self.physics.colliders.get(*c)?;
                let body = bodies.get(collider.parent()?)?;
                let aabb = collider.compute_aabb();
                let centre = body.center_of_mass();
                let reach = aabb
                    .vertices()
                    .iter()
                    .map(|v| (*v - centre).length())
                    .fold(0.0f32, f32::max);
                Some((body.linvel().length() + body.angvel().length() * reach) as f64)
            })
            .fold(0.0, f64::max)
    }

    pub fn hand(&self) -> Option<&HandBody> {
        self.hand.as_ref()
    }

    /// The closest approach of the hand to the robot, if a hand is in the cell.
    pub fn hand_separation(&self) -> Option<Separation> {
        separation(&self.physics, self.hand.as_ref()?, &self.robot)
    }

    /// A lower bound of each robot collider's distance to the hand (their boxes' gap), in
    /// `robot.colliders`' order; `None` without a hand.
    pub fn collider_gaps(&self) -> Option<Vec<f64>> {
        Some(collider_gaps(
            &self.physics,
            self.hand.as_ref()?,
            &self.robot,
        ))
    }

    /// The exact distance of the robot's collider number `index` to the hand (infinite
    /// without a hand).
    pub fn collider_distance(&self, index: usize) -> f64 {
        match &self.hand {
            Some(hand) => collider_distance(&self.physics, hand, &self.robot, index),
            None => f64::INFINITY,
        }
    }

    /// The pose of a block's bottom centre in the table frame, and whether it is at rest.
    pub fn block_pose(&self, block: usize) -> Option<(convert::Pose, bool)> {
        let b = self.blocks.get(block)?;
        let rb = self.physics.bodies.get(b.body)?;
        let centre = convert::pose_from_physics(rb.position());
        let half = k::nalgebra::Vector3::new(0.0, 0.0, b.spec.size[2] / 2.0);
        let bottom = centre * k::nalgebra::Translation3::from(-half);
        let at_rest =
            rb.is_sleeping() || (rb.linvel().length() < 2e-3 && rb.angvel().length() < 2e-2);
        Some((bottom, at_rest))
    }

    /// Puts `block` on its goal, at rest: the live cell's twin, told by the worker that the
    /// real brick is in place (no tracker sees the bricks).
    pub fn put_block_at_goal(&mut self, block: usize) {
        let Some(b) = self.blocks.get(block) else {
            return;
        };
        let [x, y, z, yaw] = b.spec.goal;
        let pose = convert::pose_to_physics(&convert::pose_from_xyz_yaw([
            x,
            y,
            z + b.spec.size[2] / 2.0,
            yaw,
        ]));
        if let Some(rb) = self.physics.bodies.get_mut(b.body) {
            rb.set_position(pose, true);
            rb.set_linvel(Default::default(), true);
            rb.set_angvel(Default::default(), true);
        }
    }

    /// Whether the block lies on neither the table nor anything resting on it: below the
    /// table top, or outside the table's extent.
    pub fn block_off_table(&self, block: usize) -> bool {
        let Some((pose, _)) = self.block_pose(block) else {
            return false;
        };
        let p = pose.translation.vector;
        let [x0, y0] = self.layout.table_min;
        let [x1, y1] = self.layout.table_max;
        p.z < -0.01 || p.x < x0 || p.x > x1 || p.y < y0 || p.y > y1
    }

    pub fn zone(&self, name: &str) -> Option<&Zone> {
        self.layout.zone(name)
    }
}

/// Distance and angle of a block's pose from its goal: metres, and radians about any axis,
/// taking a block's symmetry into account (a brick or cube looks the same turned half a turn
/// about z; a cube also a quarter turn; a cylinder any turn about z).
pub fn goal_error(spec: &Block, pose: &convert::Pose) -> (f64, f64) {
    let goal = convert::pose_from_xyz_yaw(spec.goal);
    let distance = (pose.translation.vector - goal.translation.vector).norm();
    let relative = goal.rotation.inverse() * pose.rotation;
    let angle = match spec.shape {
        BlockShape::Cylinder => {
            // Only the tilt of the axis matters.
            let axis = relative * k::nalgebra::Vector3::z();
            axis.z.clamp(-1.0, 1.0).acos()
        }
        BlockShape::Brick | BlockShape::Cube => {
            let turns: &[f64] = if spec.shape == BlockShape::Cube {
                &[0.0, 0.5, 1.0, 1.5]
            } else {
                &[0.0, 1.0]
            };
            turns
                .iter()
                .map(|t| {
                    let flip = k::nalgebra::UnitQuaternion::from_euler_angles(
                        0.0,
                        0.0,
                        t * std::f64::consts::PI,
                    );
                    (relative * flip).angle()
                })
                .fold(f64::INFINITY, f64::min)
        }
    };
    (distance, angle)
}
