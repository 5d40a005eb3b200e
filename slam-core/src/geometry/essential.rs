//! The essential matrix of a calibrated camera pair and the relative pose it holds.
//!
//! `E = K^T F K` for the fundamental matrix `F` of two views taken with the same intrinsics
//! `K`. Its SVD `E = U diag(1, 1, 0) V^T` gives four motions, `R = U W V^T` or `U W^T V^T`
//! with `t = +-u_3` (Hartley and Zisserman, Result 9.19); the right one is the one that puts
//! the points in front of both cameras. [`recover_pose`] triangulates every inlier with each
//! of the four ([`triangulate`]) and takes the one with the most points that pass, as
//! OpenCV's `recoverPose` and ORB-SLAM's `ReconstructF` do. A point counts for a motion when
//! it is consistent with it (in front of both cameras, reprojected within the threshold),
//! whatever its parallax; the points it marks as good also have the smallest parallax. The
//! translation has unit length: two views fix the motion only up to scale.

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::geometry::camera::PinholeCamera;
use crate::geometry::fundamental::Fundamental;
use crate::geometry::se3::Pose;
use crate::geometry::triangulate::{triangulate, TriangulationConfig, TriangulationFailure};
use crate::geometry::Point2;

/// The essential matrix `K^T F K` of `f` for two views with the intrinsics of `camera`.
pub fn essential_from_fundamental(f: &Fundamental, camera: &PinholeCamera) -> Matrix3<f32> {
    let k = Matrix3::new(
        camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0,
    );
    k.transpose() * f.0 * k
}

/// The four motions `b_from_a` an essential matrix allows (unit translation), or `None` when
/// its SVD fails.
pub fn decompose_essential(e: &Matrix3<f32>) -> Option<[Pose; 4]> {
    let svd = e.svd(true, true);
    let (mut u, mut vt) = (svd.u?, svd.v_t?);
    // Proper rotations: flipping the sign of U or V^T changes E only by its sign.
    if u.determinant() < 0.0 {
        u = -u;
    }
    if vt.determinant() < 0.0 {
        vt = -vt;
    }
    let w = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let r1 = Rotation3::from_matrix_unchecked(u * w * vt);
    let r2 = Rotation3::from_matrix_unchecked(u * w.transpose() * vt);
    let t: Vector3<f32> = u.column(2).into_owned();
    let t = t.try_normalize(1e-12)?;
    Some([
        Pose::new(r1, t).renormalised(),
        Pose::new(r1, -t).renormalised(),
        Pose::new(r2, t).renormalised(),
        Pose::new(r2, -t).renormalised(),
    ])
}

/// The motion recovered from an essential matrix, and how well the points support it.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RecoveredPose {
    /// The second camera's pose in the first camera's frame, as `camera_from_world` with the
    /// first camera as the world (unit translation).
    pub b_from_a: Pose,
    /// Points consistent with it (every check but the parallax).
    pub consistent: usize,
    /// The same count for the next-best of the four motions.
    pub second_best: usize,
    /// Points that also have the smallest parallax (those marked good).
    pub good: usize,
}

/// Chooses among the four motions of `e` the one with which the most inlier correspondences
/// `a[i] -> b[i]` (pixels; `inliers[i]`) are consistent ([`triangulate`] passes or fails only
/// for low parallax), and marks in `good` (cleared first) those that triangulate with every
/// check of `cfg`. `None` when `e` does not decompose, no motion has a consistent point, or
/// the slices differ in length.
pub fn recover_pose(
    e: &Matrix3<f32>,
    camera: &PinholeCamera,
    a: &[Point2],
    b: &[Point2],
    inliers: &[bool],
    cfg: &TriangulationConfig,
    good: &mut [bool],
) -> Option<RecoveredPose> {
    let n = a.len();
    if b.len() != n || inliers.len() != n || good.len() != n {
        return None;
    }
    let candidates = decompose_essential(e)?;
    // (consistent, good) of a motion, marking the good points in `mark`.
    let count = |m: &Pose, mut mark: Option<&mut [bool]>| {
        let (mut consistent, mut good) = (0, 0);
        for (i, ((pa, pb), &inlier)) in a.iter().zip(b).zip(inliers).enumerate() {
            let t = inlier
                .then(|| triangulate(camera, &Pose::IDENTITY, pa.to_f32(), m, pb.to_f32(), cfg));
            let (c, g) = match t {
                Some(Ok(_)) => (true, true),
                Some(Err(TriangulationFailure::LowParallax)) => (true, false),
                _ => (false, false),
            };
            if let Some(flag) = mark.as_deref_mut().and_then(|g| g.get_mut(i)) {
                *flag = g;
            }
            consistent += usize::from(c);
            good += usize::from(g);
        }
        (consistent, good)
    };
    let mut counts = [0usize; 4];
    for (c, m) in counts.iter_mut().zip(candidates.iter()) {
        *c = count(m, None).0;
    }
    let (best, &best_count) = counts.iter().enumerate().max_by_key(|(_, &c)| c)?;
    if best_count == 0 {
        return None;
    }
    let second_best = counts
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != best)
        .map(|(_, &c)| c)
        .max()
        .unwrap_or(0);
    let b_from_a = *candidates.get(best)?;
    let (_, good_count) = count(&b_from_a, Some(good));
    Some(RecoveredPose {
        b_from_a,
        consistent: best_count,
        second_best,
        good: good_count,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::fundamental::fit_eight_point;
    use crate::geometry::random::XorShift32;

    #[test]
    fn the_motion_comes_back_from_exact_correspondences() {
        let camera = PinholeCamera::new(500.0, 500.0, 320.0, 240.0);
        let truth = Pose::exp(&[0.3, -0.02, 0.1, 0.01, 0.06, -0.02]);
        let mut rng = XorShift32::new(7);
        let (mut a, mut b) = (
            heapless::Vec::<Point2, 64>::new(),
            heapless::Vec::<Point2, 64>::new(),
        );
        while !a.is_full() {
            let r = |rng: &mut XorShift32| rng.below(10_000) as f32 / 10_000.0;
            let w = [
                r(&mut rng) * 4.0 - 2.0,
                r(&mut rng) * 3.0 - 1.5,
                2.0 + r(&mut rng) * 4.0,
            ];
            let (Some(pa), Some(pb)) =
                (camera.project(w), camera.project(truth.transform_array(w)))
            else {
                continue;
            };
            if pa.iter().chain(&pb).all(|v| (0.0..480.0).contains(v)) {
                let _ = a.push(Point2::from_f32(pa[0], pa[1]));
                let _ = b.push(Point2::from_f32(pb[0], pb[1]));
            }
        }
        let f = fit_eight_point(&a, &b, |_| true).expect("64 exact correspondences fit F");
        let e = essential_from_fundamental(&f, &camera);
        let inliers = [true; 64];
        let mut good = [false; 64];
        let cfg = TriangulationConfig::default();
        let r = recover_pose(&e, &camera, &a, &b, &inliers, &cfg, &mut good)
            .expect("the true motion puts the points in front of both cameras");
        assert!(r.good >= 60 && r.consistent >= r.good, "{r:?}");
        assert!(r.second_best < r.consistent / 2, "{r:?}");
        let t = truth.translation.normalize();
        assert!((r.b_from_a.translation - t).norm() < 0.02, "{r:?}");
        let dr = (r.b_from_a.rotation.inverse() * truth.rotation).matrix() - Matrix3::identity();
        assert!(dr.norm() < 0.2f32.to_radians(), "{}", dr.norm());
        // The unit translation's scale is the only difference.
        assert_eq!(good.iter().filter(|&&g| g).count(), r.good);
    }

    #[test]
    fn a_degenerate_matrix_gives_no_motion() {
        let camera = PinholeCamera::new(500.0, 500.0, 320.0, 240.0);
        let e = Matrix3::zeros();
        let p = [Point2::from_f32(1.0, 2.0)];
        let mut good = [false];
        let cfg = TriangulationConfig::default();
        assert!(recover_pose(&e, &camera, &p, &p, &[true], &cfg, &mut good).is_none());
    }
}
