//! Stage 5 of an ordinary frame, the pose: PnP with RANSAC between the points' world positions
//! and their pixels now, seeded by the motion model's prediction, then robust refinement
//! ([`crate::geometry::pnp`]). Relocalisation solves the same way, without a prior.

use crate::geometry::camera::PinholeCamera;
use crate::geometry::pnp::{solve_pnp_ransac, PnpConfig, PnpResult};
use crate::geometry::se3::Pose;
use crate::tracking::correspondence::CorrespondenceSet;

/// Solves `camera_from_world` from the set, scoring `prior` first when given, and marks the
/// inliers in the set's status. The set itself is left whole: the caller keeps the inliers
/// ([`CorrespondenceSet::retain_passed`]) when it accepts the pose ([`pose_accepted`]).
/// `None` when PnP finds no pose.
pub fn solve_pose<const N: usize>(
    set: &mut CorrespondenceSet<N>,
    camera: &PinholeCamera,
    prior: Option<Pose>,
    pnp: &PnpConfig,
) -> Option<PnpResult> {
    let (c, status) = set.columns_mut();
    solve_pnp_ransac(c.world, c.current_px, camera, prior, pnp, status)
        .ok()
        .flatten()
}

/// Whether a PnP result is a pose to report: at least `min_inliers` inliers, and finite.
pub fn pose_accepted(r: &PnpResult, min_inliers: usize) -> bool {
    r.inliers >= min_inliers && r.camera_from_world.is_finite()
}
