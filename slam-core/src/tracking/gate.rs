//! Stage 4 of an ordinary frame, the geometric gate: a RANSAC homography or fundamental
//! matrix between the points' keyframe pixels and their pixels now drops the points that
//! disagree with the dominant motion (mismatches the flow let through).

use crate::geometry::fundamental::ransac_fundamental;
use crate::geometry::ransac_homography;
use crate::tracking::config::GeometricGate;
use crate::tracking::correspondence::CorrespondenceSet;

/// Keeps the points that agree with the model `gate` fits; returns how many are left. When no
/// model can be fitted (too few points, degenerate motion), or the model keeps fewer than half
/// the points (a minority plane, not the dominant motion), every point passes.
pub fn gate<const N: usize>(gate: &GeometricGate, set: &mut CorrespondenceSet<N>) -> usize {
    let (c, status) = set.columns_mut();
    let n = c.keyframe_px.len();
    let inliers = match gate {
        GeometricGate::Off => None,
        GeometricGate::Homography(h) => ransac_homography(c.keyframe_px, c.current_px, h, status)
            .ok()
            .flatten()
            .map(|(_, k)| k),
        GeometricGate::Fundamental(f) => ransac_fundamental(c.keyframe_px, c.current_px, f, status)
            .ok()
            .flatten()
            .map(|(_, k)| k),
    };
    let fitted = inliers.is_some_and(|k| k * 2 >= n);
    if !fitted {
        status.fill(true);
    }
    set.retain_passed()
}
