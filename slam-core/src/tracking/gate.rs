//! Stage 4 of an ordinary frame, the geometric gate: a RANSAC homography or fundamental
//! matrix between the points' keyframe pixels and their pixels now drops the points that
//! disagree with the dominant motion (mismatches the flow let through).

use crate::geometry::fundamental::ransac_fundamental;
use crate::geometry::ransac_homography;
use crate::tracking::config::GeometricGate;
use crate::tracking::correspondence::CorrespondenceSet;

/// Keeps the points that agree with the model `gate` fits; returns how many are left. When no
/// model can be fitted (too few points, degenerate motion) every point passes.
pub fn gate<const N: usize>(gate: &GeometricGate, set: &mut CorrespondenceSet<N>) -> usize {
    let (c, status) = set.columns_mut();
    let fitted = match gate {
        GeometricGate::Off => false,
        GeometricGate::Homography(h) => matches!(
            ransac_homography(c.keyframe_px, c.current_px, h, status),
            Ok(Some(_))
        ),
        GeometricGate::Fundamental(f) => matches!(
            ransac_fundamental(c.keyframe_px, c.current_px, f, status),
            Ok(Some(_))
        ),
    };
    if !fitted {
        status.fill(true);
    }
    set.retain_passed()
}
