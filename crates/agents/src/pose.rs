//! The pose type that the robot, the hand model and the physics share: a rigid transform in
//! f64, as our kinematics computes it. It lives below all three so that none of them needs
//! another to name a pose; the physics converts it to its own f32 type at one boundary
//! (`tandem_twin::world::convert`).

use k::nalgebra as na;

/// A pose: translation and rotation, in metres and the table frame unless said otherwise.
pub type Pose = na::Isometry3<f64>;

/// x, y, z and yaw (rad) about z, as the task file writes block poses.
pub fn pose_from_xyz_yaw(p: [f64; 4]) -> Pose {
    Pose::from_parts(
        na::Translation3::new(p[0], p[1], p[2]),
        na::UnitQuaternion::from_euler_angles(0.0, 0.0, p[3]),
    )
}
