//! Lumping fixed joints: every link hung on a fixed joint is merged into its parent (mass,
//! centre of mass, inertia and collision shapes), so the physics sees one rigid body per moving
//! part.
//!
//! Why: rapier's multibody rebuilds its mass matrix every substep with a handful of small dense
//! products per link, whether the link moves or not. The Panda's flange, hand and TCP frames
//! are three such links; lumping them takes a quarter of the multibody's cost away without
//! changing the dynamics (a fixed joint is a rigid weld either way). The merged links stay
//! addressable by name through [`Lumped::frames`].

use std::collections::HashMap;

use k::nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use urdf_rs::{JointType, Robot};

/// A URDF with its fixed joints lumped, and where every original link went.
#[derive(Clone, Debug)]
pub struct Lumped {
    pub robot: Robot,
    /// Original link name → (the kept link that carries it, its pose in that link's frame).
    pub frames: HashMap<String, (String, Isometry3<f64>)>,
}

pub fn urdf_pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
    )
}

fn to_urdf_pose(p: &Isometry3<f64>) -> urdf_rs::Pose {
    let (r, pitch, y) = p.rotation.euler_angles();
    let t = p.translation.vector;
    urdf_rs::Pose {
        xyz: urdf_rs::Vec3([t.x, t.y, t.z]),
        rpy: urdf_rs::Vec3([r, pitch, y]),
    }
}

fn inertia_matrix(i: &urdf_rs::Inertia) -> Matrix3<f64> {
    Matrix3::new(
        i.ixx, i.ixy, i.ixz, //
        i.ixy, i.iyy, i.iyz, //
        i.ixz, i.iyz, i.izz,
    )
}

/// Mass, centre of mass and inertia about it, all in one frame.
struct MassProps {
    mass: f64,
    com: Point3<f64>,
    inertia: Matrix3<f64>,
}

impl MassProps {
    /// A link's inertial, expressed in the frame where the link sits at `link_in_frame`.
    fn of(inertial: &urdf_rs::Inertial, link_in_frame: &Isometry3<f64>) -> Self {
        let origin = link_in_frame * urdf_pose(&inertial.origin);
        let r = origin.rotation.to_rotation_matrix();
        MassProps {
            mass: inertial.mass.value,
            com: Point3::from(origin.translation.vector),
            inertia: r.matrix() * inertia_matrix(&inertial.inertia) * r.matrix().transpose(),
        }
    }

    /// The two bodies welded together (parallel-axis theorem).
    fn join(&self, other: &MassProps) -> MassProps {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return MassProps {
                mass: 0.0,
                com: self.com,
                inertia: self.inertia + other.inertia,
            };
        }
        let com =
            Point3::from((self.com.coords * self.mass + other.com.coords * other.mass) / mass);
        let shift = |p: &MassProps| {
            let d: Vector3<f64> = p.com - com;
            p.inertia + (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * p.mass
        };
        MassProps {
            mass,
            com,
            inertia: shift(self) + shift(other),
        }
    }

    fn to_urdf(&self) -> urdf_rs::Inertial {
        let i = &self.inertia;
        urdf_rs::Inertial {
            origin: urdf_rs::Pose {
                xyz: urdf_rs::Vec3([self.com.x, self.com.y, self.com.z]),
                rpy: urdf_rs::Vec3([0.0; 3]),
            },
            mass: urdf_rs::Mass { value: self.mass },
            inertia: urdf_rs::Inertia {
                ixx: i[(0, 0)],
                ixy: i[(0, 1)],
                ixz: i[(0, 2)],
                iyy: i[(1, 1)],
                iyz: i[(1, 2)],
                izz: i[(2, 2)],
            },
        }
    }
}

/// Merges every fixed-joint child into its parent until no fixed joint is left.
pub fn lump_fixed_joints(robot: &Robot) -> Lumped {
    let mut robot = robot.clone();
    let mut frames: HashMap<String, (String, Isometry3<f64>)> = robot
        .links
        .iter()
        .map(|l| (l.name.clone(), (l.name.clone(), Isometry3::identity())))
        .collect();
    while let Some(j) = robot
        .joints
        .iter()
        .position(|j| j.joint_type == JointType::Fixed)
    {
        let joint = robot.joints.remove(j);
        let parent = joint.parent.link.clone();
        let child = joint.child.link.clone();
        let weld = urdf_pose(&joint.origin);
        let (Some(pi), Some(ci)) = (
            robot.links.iter().position(|l| l.name == parent),
            robot.links.iter().position(|l| l.name == child),
        ) else {
            // A joint naming a missing link: the URDF loaders report it; leave it alone.
            continue;
        };
        let child_link = robot.links.remove(ci);
        let pi = if ci < pi { pi - 1 } else { pi };
        let parent_link = &mut robot.links[pi];
        let merged = MassProps::of(&parent_link.inertial, &Isometry3::identity())
            .join(&MassProps::of(&child_link.inertial, &weld));
        parent_link.inertial = merged.to_urdf();
        for mut c in child_link.collision {
            c.origin = to_urdf_pose(&(weld * urdf_pose(&c.origin)));
            parent_link.collision.push(c);
        }
        for mut v in child_link.visual {
            v.origin = to_urdf_pose(&(weld * urdf_pose(&v.origin)));
            parent_link.visual.push(v);
        }
        for other in robot.joints.iter_mut() {
            if other.parent.link == child {
                other.parent.link = parent.clone();
                other.origin = to_urdf_pose(&(weld * urdf_pose(&other.origin)));
            }
        }
        for (owner, offset) in frames.values_mut() {
            if *owner == child {
                *owner = parent.clone();
                *offset = weld * *offset;
            }
        }
    }
    Lumped { robot, frames }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_agents::robot::kinematics::RobotModel;

    #[test]
    fn lumping_keeps_mass_and_the_moving_joints() {
        let model = RobotModel::panda();
        let lumped = lump_fixed_joints(&model.robot);
        let mass = |r: &Robot| r.links.iter().map(|l| l.inertial.mass.value).sum::<f64>();
        assert!((mass(&lumped.robot) - mass(&model.robot)).abs() < 1e-12);
        assert!(
            lumped
                .robot
                .joints
                .iter()
                .all(|j| j.joint_type != JointType::Fixed)
        );
        let moving = |r: &Robot| {
            r.joints
                .iter()
                .filter(|j| j.joint_type != JointType::Fixed)
                .count()
        };
        assert_eq!(moving(&lumped.robot), moving(&model.robot));
        let (owner, offset) = &lumped.frames[tandem_agents::robot::panda::HAND_LINK];
        assert_eq!(owner, "panda_link7");
        // The hand sits 0.107 m along link 7's z, turned −45° about it.
        assert!((offset.translation.vector.z - 0.107).abs() < 1e-12);
    }

    #[test]
    fn welding_two_point_masses_uses_the_parallel_axis_theorem() {
        let a = MassProps {
            mass: 1.0,
            com: Point3::new(-0.5, 0.0, 0.0),
            inertia: Matrix3::zeros(),
        };
        let b = MassProps {
            mass: 1.0,
            com: Point3::new(0.5, 0.0, 0.0),
            inertia: Matrix3::zeros(),
        };
        let w = a.join(&b);
        assert_eq!(w.com, Point3::origin());
        // Two 1 kg points 0.5 m from the axis: I = 2 · 1 · 0.25 about y and z, 0 about x.
        assert!((w.inertia[(1, 1)] - 0.5).abs() < 1e-12);
        assert!((w.inertia[(2, 2)] - 0.5).abs() < 1e-12);
        assert!(w.inertia[(0, 0)].abs() < 1e-12);
    }
}
