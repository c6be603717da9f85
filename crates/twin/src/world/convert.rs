//! The one boundary between the two linear-algebra worlds: `k` (and our kinematics) use
//! nalgebra 0.30 in f64; rapier 0.36 uses glam in f32. Everything crosses here, as plain
//! numbers, so no other module needs to know both.

use k::nalgebra as na;
use rapier3d::glamx::{Quat, Vec3};
use rapier3d::math::Pose as PhysicsPose;

pub use tandem_agents::pose::{Pose, pose_from_xyz_yaw};

pub fn vec_to_physics(v: [f64; 3]) -> Vec3 {
    Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32)
}

pub fn vec_from_physics(v: Vec3) -> [f64; 3] {
    [v.x as f64, v.y as f64, v.z as f64]
}

pub fn pose_to_physics(p: &Pose) -> PhysicsPose {
    let t = p.translation.vector;
    let q = p.rotation.quaternion().coords; // x, y, z, w
    PhysicsPose::from_parts(
        Vec3::new(t.x as f32, t.y as f32, t.z as f32),
        Quat::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32).normalize(),
    )
}

pub fn pose_from_physics(p: &PhysicsPose) -> Pose {
    let t = p.translation;
    let q = p.rotation;
    Pose::from_parts(
        na::Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        na::UnitQuaternion::from_quaternion(na::Quaternion::new(
            q.w as f64, q.x as f64, q.y as f64, q.z as f64,
        )),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_survive_the_round_trip_to_f32_precision() {
        let p = Pose::from_parts(
            na::Translation3::new(0.3, -0.2, 0.45),
            na::UnitQuaternion::from_euler_angles(0.3, -1.1, 2.5),
        );
        let back = pose_from_physics(&pose_to_physics(&p));
        assert!((back.translation.vector - p.translation.vector).norm() < 1e-6);
        assert!(back.rotation.angle_to(&p.rotation) < 1e-6);
        let v = [0.1, 0.2, -0.3];
        let w = vec_from_physics(vec_to_physics(v));
        assert!(v.iter().zip(w).all(|(a, b)| (a - b).abs() < 1e-7));
    }
}
