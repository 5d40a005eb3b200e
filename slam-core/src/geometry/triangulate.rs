//! Two-view triangulation of a point seen from two known camera poses, with the checks a
//! monocular map needs before it trusts the point (ORB-SLAM's `CreateNewMapPoints`): enough
//! parallax between the two rays, in front of both cameras, and a small reprojection error in
//! both images.
//!
//! The point is the midpoint of the shortest segment between the two viewing rays: with ray
//! origins `o_a`, `o_b` and unit directions `d_a`, `d_b` (world frame), the ray parameters
//! `s`, `t` solve the 2x2 normal equations of `min |o_a + s d_a - o_b - t d_b|^2`. It is
//! undefined when the rays are parallel (the determinant `1 - (d_a . d_b)^2` vanishes).
//!
//! The checks run in ORB-SLAM's order (`CheckRT`): in front of both cameras, unless the rays
//! are within [`NEAR_INFINITE_COS`] of parallel (a point that far away can land behind a
//! camera by noise alone); then the reprojection in both images; then the parallax. So a
//! [`TriangulationFailure::LowParallax`] point is consistent with the two poses, only too far
//! away for its depth to be known.
// `!(a < b)` is meant: a NaN must fail every check.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{ComplexField, Vector3};

use crate::geometry::camera::PinholeCamera;
use crate::geometry::se3::Pose;

/// Rays nearer to parallel than this cosine (0.36 degrees apart) see a point so far away
/// that its side of the cameras is not checked. ORB-SLAM's `0.99998`.
pub const NEAR_INFINITE_COS: f32 = 0.99998;

/// What a triangulated point must satisfy.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TriangulationConfig {
    /// Smallest angle between the two viewing rays, degrees. Default 1.0 (ORB-SLAM's
    /// initialisation needs 1 degree: below it the depth is mostly noise).
    pub min_parallax_deg: f32,
    /// Largest reprojection error in either image, pixels. Default 2.0 (about 2 sigma of the
    /// flow's error on real frames).
    pub max_reprojection_px: f32,
}

impl Default for TriangulationConfig {
    fn default() -> Self {
        Self {
            min_parallax_deg: 1.0,
            max_reprojection_px: 2.0,
        }
    }
}

impl TriangulationConfig {
    /// The cosine of the smallest parallax: rays whose directions' dot product is above it
    /// are too nearly parallel.
    pub fn max_parallax_cos(&self) -> f32 {
        ComplexField::cos(self.min_parallax_deg.to_radians())
    }
}

/// Why a pair of observations gave no point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TriangulationFailure {
    /// The observations agree with the poses, but the rays are nearer to parallel than the
    /// smallest parallax (or exactly parallel): the depth is unknown.
    LowParallax,
    /// The point is behind (or at) one of the cameras.
    Behind,
    /// Its reprojection in one image is farther than allowed.
    Reprojection,
}

/// A triangulated point.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Triangulated {
    /// World position.
    pub world: [f32; 3],
    /// Cosine of the angle between the two viewing rays at the point.
    pub parallax_cos: f32,
    /// Depth (camera `z`) in the second camera.
    pub depth_b: f32,
}

/// Triangulates the point seen at `pixel_a` by the camera at `camera_from_world_a` and at
/// `pixel_b` by the one at `camera_from_world_b`, and checks it against `cfg`.
pub fn triangulate(
    camera: &PinholeCamera,
    camera_from_world_a: &Pose,
    pixel_a: [f32; 2],
    camera_from_world_b: &Pose,
    pixel_b: [f32; 2],
    cfg: &TriangulationConfig,
) -> Result<Triangulated, TriangulationFailure> {
    let wa = camera_from_world_a.inverse();
    let wb = camera_from_world_b.inverse();
    let da = wa.rotation * Vector3::from(camera.bearing(pixel_a));
    let db = wb.rotation * Vector3::from(camera.bearing(pixel_b));
    let (oa, ob) = (wa.translation, wb.translation);
    let c = da.dot(&db);
    if !(c < 1.0 - 1e-9) {
        return Err(TriangulationFailure::LowParallax);
    }
    // min |oa + s da - ob - t db|^2: [1 -c; c -1] [s t]^T = [-(oa-ob).da, -(oa-ob).db].
    let w = oa - ob;
    let (p, q) = (w.dot(&da), w.dot(&db));
    let det = c * c - 1.0;
    let s = (p - c * q) / det;
    let t = (c * p - q) / det;
    let world = (oa + da * s + ob + db * t) * 0.5;
    let xa = camera_from_world_a.transform(&world);
    let xb = camera_from_world_b.transform(&world);
    // The parallax at the point (the rays from the two centres), as ORB-SLAM measures it.
    let (ra, rb) = (world - oa, world - ob);
    let parallax_cos = ra.dot(&rb) / (ra.norm() * rb.norm());
    let in_front = xa.z > 0.0 && xb.z > 0.0;
    if parallax_cos < NEAR_INFINITE_COS && !in_front {
        return Err(TriangulationFailure::Behind);
    }
    // A near-infinite point behind a camera is checked as a point at infinity: each image
    // must see it along the other camera's ray.
    let pixel_of = |cfw: &Pose, x: Vector3<f32>, other_ray: Vector3<f32>| {
        let p = if x.z > 0.0 {
            x
        } else {
            cfw.rotation * other_ray
        };
        camera.project(p.into())
    };
    let ua = pixel_of(camera_from_world_a, xa, db);
    let ub = pixel_of(camera_from_world_b, xb, da);
    let (Some(ua), Some(ub)) = (ua, ub) else {
        return Err(TriangulationFailure::Behind);
    };
    let err = |u: [f32; 2], m: [f32; 2]| {
        let (dx, dy) = (u[0] - m[0], u[1] - m[1]);
        dx * dx + dy * dy
    };
    let max2 = cfg.max_reprojection_px * cfg.max_reprojection_px;
    if !(err(ua, pixel_a) <= max2 && err(ub, pixel_b) <= max2) {
        return Err(TriangulationFailure::Reprojection);
    }
    if !(parallax_cos < cfg.max_parallax_cos()) {
        return Err(TriangulationFailure::LowParallax);
    }
    Ok(Triangulated {
        world: world.into(),
        parallax_cos,
        depth_b: xb.z,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Vector3};

    fn cam() -> PinholeCamera {
        PinholeCamera::new(500.0, 500.0, 320.0, 240.0)
    }

    /// A camera at `centre` (world), yawed by `yaw` radians, as camera_from_world.
    fn camera_at(centre: [f32; 3], yaw: f32) -> Pose {
        let world_from_camera = Pose::new(
            Rotation3::from_axis_angle(&Vector3::y_axis(), yaw),
            Vector3::from(centre),
        );
        world_from_camera.inverse()
    }

    fn pixel(c: &PinholeCamera, cfw: &Pose, w: [f32; 3]) -> [f32; 2] {
        c.project(cfw.transform_array(w)).unwrap_or([f32::NAN; 2])
    }

    #[test]
    fn exact_observations_give_the_point_back() {
        let c = cam();
        let a = camera_at([0.0, 0.0, 0.0], 0.0);
        let b = camera_at([0.3, -0.05, 0.1], 0.05);
        let cfg = TriangulationConfig::default();
        for w in [[0.2, 0.1, 2.0], [-0.5, 0.3, 4.0], [0.0, 0.0, 1.0]] {
            let t = triangulate(&c, &a, pixel(&c, &a, w), &b, pixel(&c, &b, w), &cfg);
            let t = t.expect("a point 1-4 m away with a 0.3 m baseline triangulates");
            for (x, y) in t.world.iter().zip(w) {
                assert!((x - y).abs() < 1e-4 * w[2] * w[2], "{:?} vs {w:?}", t.world);
            }
            assert!((t.depth_b - b.transform_array(w)[2]).abs() < 1e-4 * w[2] * w[2]);
        }
    }

    #[test]
    fn parallel_rays_behind_points_and_bad_matches_are_refused() {
        let c = cam();
        let cfg = TriangulationConfig::default();
        let a = camera_at([0.0, 0.0, 0.0], 0.0);
        // 1 cm baseline, 5 m away: 0.11 degrees of parallax.
        let b = camera_at([0.01, 0.0, 0.0], 0.0);
        let w = [0.0, 0.0, 5.0];
        let r = triangulate(&c, &a, pixel(&c, &a, w), &b, pixel(&c, &b, w), &cfg);
        assert_eq!(r, Err(TriangulationFailure::LowParallax));
        // Rays that meet behind both cameras.
        let b = camera_at([0.5, 0.0, 0.0], 0.0);
        let r = triangulate(&c, &a, [300.0, 240.0], &b, [340.0, 240.0], &cfg);
        assert_eq!(r, Err(TriangulationFailure::Behind));
        // A match 10 px off its epipolar line (vertical offset with a sideways baseline).
        let w = [0.1, 0.0, 2.0];
        let mut pb = pixel(&c, &b, w);
        pb[1] += 10.0;
        let r = triangulate(&c, &a, pixel(&c, &a, w), &b, pb, &cfg);
        assert_eq!(r, Err(TriangulationFailure::Reprojection));
    }
}
