//! The object's 6-DoF pose relative to the camera, by PnP from its tracked corners.
//!
//! A corner's position on the object (the object's model point, metres, in the object's own
//! frame) comes from one of two sources when the corner is found:
//!
//! - depth: the corner's pixel unprojected at its measured depth, through the object's pose
//!   at that frame (the first frame's camera frame, when the object frame is defined as it);
//! - a known box model: the corner's viewing ray intersected with the box (a cuboid of given
//!   size centred on the object frame's origin), seen at a known pose.
//!
//! Each frame, [`object_pose`] solves PnP RANSAC ([`crate::geometry::pnp::solve_pnp_ransac`])
//! between the model points and the corners' pixels: `camera_from_object`, with its inlier
//! count.

use nalgebra::Vector3;

use crate::geometry::camera::PinholeCamera;
use crate::geometry::pnp::{solve_pnp_ransac, PnpConfig, PnpResult};
use crate::geometry::se3::Pose;
use crate::geometry::Point2;
use crate::Error;

/// The model point of a corner seen at `pixel` with depth `depth_m` (metres, along the
/// optical axis), for an object at `camera_from_object`: `object_from_camera *
/// unproject(pixel, depth)`. `None` for a depth that is not positive and finite.
pub fn model_point_from_depth(
    camera: &PinholeCamera,
    camera_from_object: &Pose,
    pixel: Point2,
    depth_m: f32,
) -> Option<[f32; 3]> {
    if !(depth_m > 0.0) || !depth_m.is_finite() {
        return None;
    }
    let p = camera.unproject(pixel.to_f32(), depth_m);
    Some(camera_from_object.inverse().transform_array(p))
}

/// The model point of a corner seen at `pixel` on a cuboid of `size` (metres, full sides
/// along the object's x, y, z) centred on the object's origin, seen at `camera_from_object`:
/// the nearest intersection of the pixel's viewing ray with the cuboid (slab method). `None`
/// when the ray misses it or the size is not positive.
pub fn model_point_on_cuboid(
    camera: &PinholeCamera,
    camera_from_object: &Pose,
    size: [f32; 3],
    pixel: Point2,
) -> Option<[f32; 3]> {
    if !size.iter().all(|s| *s > 0.0 && s.is_finite()) {
        return None;
    }
    let object_from_camera = camera_from_object.inverse();
    // The ray from the camera centre in object coordinates.
    let origin = object_from_camera.translation;
    let b = camera.bearing(pixel.to_f32());
    let dir = object_from_camera.rotation * Vector3::new(b[0], b[1], b[2]);
    let (mut t0, mut t1) = (0.0f32, f32::INFINITY);
    for k in 0..3 {
        let half = size[k] / 2.0;
        let (o, d) = (origin[k], dir[k]);
        if d.abs() < 1e-12 {
            if o < -half || o > half {
                return None;
            }
            continue;
        }
        let (a, c) = ((-half - o) / d, (half - o) / d);
        let (near, far) = if a < c { (a, c) } else { (c, a) };
        t0 = t0.max(near);
        t1 = t1.min(far);
        if t0 > t1 {
            return None;
        }
    }
    if !(t0 > 0.0) || !t0.is_finite() {
        return None;
    }
    let p = origin + dir * t0;
    Some([p[0], p[1], p[2]])
}

/// The object's pose: PnP RANSAC from the model points `model[i]` seen at `pixels[i]`
/// (undistorted), with `prior` (the last pose) scored first. `inliers[i]` marks the inliers.
/// `Ok(None)` when no pose has [`PnpConfig::min_inliers`] inliers; errors as
/// [`solve_pnp_ransac`]'s.
pub fn object_pose(
    model: &[[f32; 3]],
    pixels: &[Point2],
    camera: &PinholeCamera,
    prior: Option<Pose>,
    cfg: &PnpConfig,
    inliers: &mut [bool],
) -> Result<Option<PnpResult>, Error> {
    solve_pnp_ransac(model, pixels, camera, prior, cfg, inliers)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::se3::Pose;

    fn camera() -> PinholeCamera {
        PinholeCamera::new(500.0, 500.0, 320.0, 240.0)
    }

    fn truth() -> Pose {
        Pose::exp(&[0.05, -0.1, 1.2, 0.2, 0.4, -0.15])
    }

    #[test]
    fn cuboid_points_project_back_to_their_pixels() {
        // An object 1.2 m in front, rotated; rays through pixels near its image.
        let pose = Pose::new(
            crate::geometry::se3::exp_so3(&Vector3::new(0.3, 0.5, 0.1)),
            Vector3::new(0.0, 0.0, 1.2),
        );
        let size = [0.3, 0.2, 0.15];
        let cam = camera();
        let mut hits = 0;
        for y in (200..280).step_by(8) {
            for x in (280..360).step_by(8) {
                let px = Point2::from_f32(x as f32, y as f32);
                let Some(m) = model_point_on_cuboid(&cam, &pose, size, px) else {
                    continue;
                };
                hits += 1;
                // On the surface: one coordinate at +-half.
                let on_face = (0..3).any(|k| (m[k].abs() - size[k] / 2.0).abs() < 1e-4);
                assert!(on_face, "{m:?}");
                let back = cam.project(pose.transform_array(m)).unwrap();
                assert!((back[0] - x as f32).abs() < 1e-2 && (back[1] - y as f32).abs() < 1e-2);
            }
        }
        assert!(hits > 20, "{hits} rays hit the box");
        // A ray away from it misses.
        assert_eq!(
            model_point_on_cuboid(&cam, &pose, size, Point2::from_f32(5.0, 5.0)),
            None
        );
        assert_eq!(
            model_point_on_cuboid(&cam, &pose, [0.0, 1.0, 1.0], Point2::from_f32(320.0, 240.0)),
            None
        );
    }

    #[test]
    fn pnp_recovers_the_object_pose_from_depth_points() {
        let cam = camera();
        let start = Pose::exp(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        let mut model = Vec::new();
        // Model points: pixels of the first view unprojected at the block's depth (a tilted
        // plane plus a step, so the points are not coplanar).
        for j in 0..6 {
            for i in 0..6 {
                let px = Point2::from_f32(250.0 + 25.0 * i as f32, 180.0 + 22.0 * j as f32);
                let depth = 1.0 + 0.002 * i as f32 + if j > 2 { 0.05 } else { 0.0 };
                model.push(model_point_from_depth(&cam, &start, px, depth).unwrap());
            }
        }
        assert_eq!(
            model_point_from_depth(&cam, &start, Point2::default(), 0.0),
            None
        );
        let pose = truth();
        let mut pixels: Vec<Point2> = model
            .iter()
            .map(|m| {
                let p = cam.project(pose.transform_array(*m)).unwrap();
                Point2::from_f32(p[0], p[1])
            })
            .collect();
        // Three gross outliers.
        for p in pixels.iter_mut().take(3) {
            *p = Point2::from_f32(p.to_f32()[0] + 40.0, p.to_f32()[1]);
        }
        let mut inl = vec![false; model.len()];
        let r = object_pose(&model, &pixels, &cam, None, &PnpConfig::default(), &mut inl)
            .unwrap()
            .unwrap();
        assert_eq!(r.inliers, model.len() - 3);
        assert!(!inl[0] && !inl[1] && !inl[2]);
        let err = r.camera_from_object_error(&pose);
        assert!(err.0 < 1e-3 && err.1 < 0.05, "{err:?}");
    }

    trait PoseErr {
        fn camera_from_object_error(&self, truth: &Pose) -> (f32, f32);
    }

    impl PoseErr for PnpResult {
        /// (translation error m, rotation error deg)
        fn camera_from_object_error(&self, truth: &Pose) -> (f32, f32) {
            let d = self.camera_from_world.inverse().compose(truth);
            (d.translation.norm(), d.angle().to_degrees())
        }
    }
}
