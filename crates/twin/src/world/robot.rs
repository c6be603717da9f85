//! The arm's body in the physics: a URDF loaded by rapier3d-urdf as one multibody (reduced
//! coordinates, like the real arm's joint space), with a motor on every moving joint.
//!
//! This is the world's side only: it reads joint coordinates and takes motor targets. The
//! servo law that computes those targets lives in [`crate::sim_arm`].

use std::collections::HashMap;
use std::path::Path;

use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};

use crate::world::convert;
use crate::world::lump::lump_fixed_joints;
use tandem_agents::robot::kinematics::RobotModel;

/// Collision group of the robot's links; blocks and the table collide with it, the robot's
/// links do not collide with each other (the planner keeps them apart, as on the real arm).
pub const ROBOT_GROUP: Group = Group::GROUP_1;
pub const BLOCK_GROUP: Group = Group::GROUP_2;
pub const STATIC_GROUP: Group = Group::GROUP_3;
pub const HAND_GROUP: Group = Group::GROUP_4;

#[derive(Debug, thiserror::Error)]
pub enum RobotBodyError {
    #[error("the URDF could not be turned into physics bodies: {0}")]
    Load(String),
    #[error("the URDF has no joint named `{0}`")]
    MissingJoint(String),
    #[error("the URDF has no link named `{0}`")]
    MissingLink(String),
    #[error("joint `{0}` is not a moving joint of the multibody")]
    NotMoving(String),
}

/// One moving joint of the multibody.
#[derive(Clone, Copy, Debug)]
pub struct JointSlot {
    pub handle: MultibodyJointHandle,
    pub link: usize,
    /// The joint's free axis in rapier's joint frame (AngX for revolute, LinX for prismatic).
    pub axis: JointAxis,
    /// Whether the URDF gave the joint limits (rapier then holds it in them).
    pub limited: bool,
}

/// How close to a limit (rad or m) a joint's limit constraint is kept in the solver; well
/// above the distance a joint covers in one step (2.6 rad/s * 1 ms).
const LIMIT_WATCH: Real = 0.02;

/// A robot inserted into a physics world.
#[derive(Debug)]
pub struct RobotBody {
    joints: HashMap<String, JointSlot>,
    /// One rigid body per moving part (fixed joints are lumped into their parent).
    links: HashMap<String, RigidBodyHandle>,
    /// Every URDF link, lumped or not: the body that carries it and its pose on that body.
    frames: HashMap<String, (RigidBodyHandle, Pose)>,
    /// Every collider of the robot with the link it belongs to.
    pub colliders: Vec<(String, ColliderHandle)>,
    root: MultibodyJointHandle,
}

impl RobotBody {
    /// Inserts `model` into the world with its root fixed at `base` (world frame). Robot
    /// bodies ignore gravity: the Panda compensates it internally, so its joint servo only
    /// sees the dynamics; the model's gravity torques are added back where torques are
    /// reported.
    pub fn insert(
        model: &RobotModel,
        base: Pose,
        world: &mut PhysicsWorld,
    ) -> Result<Self, RobotBodyError> {
        let options = UrdfLoaderOptions {
            make_roots_fixed: true,
            shift: base,
            rigid_body_blueprint: RigidBodyBuilder::dynamic()
                .gravity_scale(0.0)
                .can_sleep(false),
            collider_blueprint: ColliderBuilder::default()
                .density(0.0)
                .friction(1.0)
                .collision_groups(InteractionGroups::new(
                    ROBOT_GROUP,
                    BLOCK_GROUP | STATIC_GROUP | HAND_GROUP,
                    InteractionTestMode::And,
                )),
            ..UrdfLoaderOptions::default()
        };
        let lumped = lump_fixed_joints(&model.robot);
        // Mesh filenames in a `RobotModel` are already absolute paths (it resolved
        // package:// itself), and joining an absolute path onto "/" leaves it unchanged.
        let urdf = UrdfRobot::from_robot(&lumped.robot, options, Path::new("/"));
        let link_names: Vec<String> = urdf
            .links
            .iter()
            .map(|l| lumped.robot.links[l.urdf_link_index].name.clone())
            .collect();
        let joint_names: Vec<(String, urdf_rs::JointType)> = urdf
            .joints
            .iter()
            .map(|j| {
                let joint = &lumped.robot.joints[j.urdf_joint_index];
                (joint.name.clone(), joint.joint_type.clone())
            })
            .collect();
        let handles = urdf.insert_using_multibody_joints(
            &mut world.bodies,
            &mut world.colliders,
            &mut world.multibody_joints,
            UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
        );
        let mut links = HashMap::new();
        let mut colliders = Vec::new();
        for (name, link) in link_names.iter().zip(&handles.links) {
            links.insert(name.clone(), link.body);
            colliders.extend(link.colliders.iter().map(|c| (name.clone(), c.handle)));
        }
        let frames = lumped
            .frames
            .iter()
            .filter_map(|(name, (owner, offset))| {
                let body = *links.get(owner)?;
                Some((name.clone(), (body, convert::pose_to_physics(offset))))
            })
            .collect();
        let mut joints = HashMap::new();
        let mut root = None;
        for ((name, kind), handle) in joint_names.iter().zip(&handles.joints) {
            let Some(h) = handle.joint else { continue };
            root.get_or_insert(h);
            let axis = match kind {
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => JointAxis::AngX,
                urdf_rs::JointType::Prismatic => JointAxis::LinX,
                _ => continue,
            };
            let (mb, link) = world
                .multibody_joints
                .get(h)
                .ok_or_else(|| RobotBodyError::Load(format!("joint `{name}` was not inserted")))?;
            let limited = mb.link(link).is_some_and(|l| {
                l.joint()
                    .data
                    .limit_axes
                    .contains(JointAxesMask::from(axis))
            });
            joints.insert(
                name.clone(),
                JointSlot {
                    handle: h,
                    link,
                    axis,
                    limited,
                },
            );
        }
        let root = root.ok_or_else(|| RobotBodyError::Load("the URDF has no joints".into()))?;
        Ok(RobotBody {
            joints,
            links,
            frames,
            colliders,
            root,
        })
    }

    pub fn joint(&self, name: &str) -> Result<JointSlot, RobotBodyError> {
        let slot = self
            .joints
            .get(name)
            .copied()
            .ok_or_else(|| RobotBodyError::MissingJoint(name.to_string()))?;
        Ok(slot)
    }

    /// The body of a link that was not lumped into its parent.
    pub fn link(&self, name: &str) -> Result<RigidBodyHandle, RobotBodyError> {
        self.links
            .get(name)
            .copied()
            .ok_or_else(|| RobotBodyError::MissingLink(name.to_string()))
    }

    /// Every rigid body of the robot, named after its (kept) link.
    pub fn links(&self) -> impl Iterator<Item = (&str, RigidBodyHandle)> {
        self.links.iter().map(|(n, h)| (n.as_str(), *h))
    }

    fn multibody<'w>(&self, world: &'w PhysicsWorld) -> &'w Multibody {
        // Invariant: the root handle came from this world's multibody set at insertion and
        // the robot is never removed.
        world
            .multibody_joints
            .get(self.root)
            .map(|(mb, _)| mb)
            .expect("the robot's multibody exists")
    }

    fn multibody_mut<'w>(&self, world: &'w mut PhysicsWorld) -> &'w mut Multibody {
        world
            .multibody_joints
            .get_mut(self.root)
            .map(|(mb, _)| mb)
            .expect("the robot's multibody exists")
    }

    /// Position and velocity of one joint.
    pub fn read(&self, slot: JointSlot, world: &PhysicsWorld) -> (f64, f64) {
        let mb = self.multibody(world);
        let Some(link) = mb.link(slot.link) else {
            return (0.0, 0.0);
        };
        let q = link.joint().coords()[slot.axis as usize];
        // The link's offset in the generalized vectors is read each time: rapier renumbers
        // them when the root changes from free to fixed on the first update.
        let v = mb.joint_velocity(link);
        (q as f64, v.get(0).copied().unwrap_or(0.0) as f64)
    }

    /// Sets a joint's motor: a force-based PD towards `target` (position and velocity),
    /// saturating at `max_force` (N or Nm).
    pub fn drive(
        &self,
        slot: JointSlot,
        world: &mut PhysicsWorld,
        target: (f64, f64),
        gains: (f64, f64),
        max_force: f64,
    ) {
        let mb = self.multibody_mut(world);
        if let Some(link) = mb.link_mut(slot.link) {
            let data = &mut link.joint.data;
            data.set_motor_model(slot.axis, MotorModel::ForceBased);
            data.set_motor(
                slot.axis,
                target.0 as Real,
                target.1 as Real,
                gains.0 as Real,
                gains.1 as Real,
            );
            data.set_motor_max_force(slot.axis, max_force as Real);
        }
    }

    /// Keeps rapier's limit constraint only on the joints within `LIMIT_WATCH` of a limit.
    ///
    /// Why: rapier builds a limit constraint for every limited axis every step, with an LU
    /// solve against the multibody's mass matrix, even though its impulse is bounded to zero
    /// while the joint is inside its range (and the motor's velocity clamp to the limits only
    /// bites within `speed * dt` of one). Dropping it away from the limits leaves the
    /// dynamics as they were and takes nine of the eighteen joint constraints off the solver.
    pub fn watch_limits(&self, world: &mut PhysicsWorld) {
        let mb = self.multibody_mut(world);
        for slot in self.joints.values() {
            let Some(link) = mb.link_mut(slot.link) else {
                continue;
            };
            let axis = slot.axis as usize;
            let q = link.joint().coords()[axis];
            let data = &mut link.joint.data;
            let limits = data.limits[axis];
            let near = q < limits.min + LIMIT_WATCH || q > limits.max - LIMIT_WATCH;
            let mask = JointAxesMask::from(slot.axis);
            if !slot.limited {
                continue;
            }
            if near {
                data.limit_axes.insert(mask);
            } else {
                data.limit_axes.remove(mask);
            }
        }
    }

    /// Puts the joints at `q` at rest, as a teleport (before an episode starts).
    pub fn set_positions(&self, world: &mut PhysicsWorld, q: &[(JointSlot, f64)]) {
        let current: Vec<f64> = q.iter().map(|(s, _)| self.read(*s, world).0).collect();
        let mb = self.multibody_mut(world);
        let mut disp = vec![Real::default(); mb.ndofs()];
        for ((slot, target), now) in q.iter().zip(current) {
            if let Some(i) = mb.link(slot.link).map(|l| l.assembly_id())
                && i < disp.len()
            {
                disp[i] = (target - now) as Real;
            }
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        let PhysicsWorld {
            bodies,
            multibody_joints,
            ..
        } = world;
        if let Some((mb, _)) = multibody_joints.get_mut(self.root) {
            mb.forward_kinematics(bodies, false);
            mb.update_rigid_bodies(bodies, false);
        }
    }

    /// The body that carries a URDF link (itself, or the one it was lumped into).
    pub fn body_of(&self, name: &str) -> Option<RigidBodyHandle> {
        self.frames.get(name).map(|(h, _)| *h)
    }

    /// The pose of any URDF link's frame in the world frame, lumped links included.
    pub fn link_pose(&self, name: &str, world: &PhysicsWorld) -> Result<Pose, RobotBodyError> {
        let (h, offset) = self
            .frames
            .get(name)
            .ok_or_else(|| RobotBodyError::MissingLink(name.to_string()))?;
        Ok(world
            .bodies
            .get(*h)
            .map(|b| *b.position() * *offset)
            .unwrap_or_default())
    }
}
