//! Poses between the core and the host: the core's [`Pose`] (an `f32` rotation matrix and
//! translation) and the host's `Isometry3<f64>` (trajectories, evaluation, mapping).

use nalgebra::{Isometry3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};
use slam_core::geometry::se3::Pose;

/// The core's pose as a host one: the rotation through a unit quaternion, widened to `f64`.
pub fn isometry_from_pose(p: &Pose) -> Isometry3<f64> {
    let q = UnitQuaternion::from_rotation_matrix(&p.rotation);
    let q = UnitQuaternion::from_quaternion(Quaternion::new(
        f64::from(q.w),
        f64::from(q.i),
        f64::from(q.j),
        f64::from(q.k),
    ));
    let t = p.translation;
    Isometry3::from_parts(
        Translation3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z)),
        q,
    )
}

/// A host pose as the core's: the rotation matrix and translation narrowed to `f32`.
pub fn pose_from_isometry(p: &Isometry3<f64>) -> Pose {
    let r = p.rotation.to_rotation_matrix();
    let m = r.matrix().map(|v| v as f32);
    let t = p.translation.vector.map(|v| v as f32);
    Pose::new(
        Rotation3::from_matrix_unchecked(m),
        Vector3::new(t.x, t.y, t.z),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_keeps_the_pose_to_f32_precision() {
        let iso = Isometry3::from_parts(
            Translation3::new(1.5, -0.25, 3.0),
            UnitQuaternion::from_euler_angles(0.3, -1.2, 2.5),
        );
        let back = isometry_from_pose(&pose_from_isometry(&iso));
        assert!((back.translation.vector - iso.translation.vector).norm() < 1e-6);
        assert!(back.rotation.angle_to(&iso.rotation) < 1e-6);
    }
}
