//! Stage 0 of a frame without a motion model, the reference prior (ORB-SLAM's
//! `TrackReferenceKeyFrame`): the first frame after initialisation or relocalisation has no
//! measured velocity, so "no motion" is only a guess, and a fast first motion over a repeated
//! texture lets the flow lock one period off, rigidly and consistently (a checkerboard poster
//! moving 35 px between the first two frames did this in `corridor-fast` seed 3). Instead, the
//! frame's keypoints are described and matched to the reference keyframe's points, and PnP on
//! the matches, without a prior, gives the pose the flow starts from. The ratio test of the
//! matching drops the ambiguous matches of a repeated texture.

use crate::features::KeypointBuffer;
use crate::geometry::camera::PinholeCamera;
use crate::geometry::se3::Pose;
use crate::image::{FrameAccess, Pyramid};
use crate::tracking::config::TrackerConfig;
use crate::tracking::correspondence::CorrespondenceSet;
use crate::tracking::keyframe::{track_keyframe_points, Keyframe};
use crate::tracking::pose::{pose_accepted, solve_pose};
use crate::tracking::relocalise::{describe_frame, match_keyframe, FrameDescriptor};
use heapless::Vec;

/// The pose (`camera_from_world`) of the frame on `pyramid`, whose `keypoints` were detected,
/// from descriptor matches to the points of `keyframe`, the frame before it; `None` when too
/// few matches give an accepted pose (the caller then starts from "no motion").
/// `descriptors` is scratch for the frame's descriptors; `set` is used for the matches and
/// left, whatever the outcome, on every point of `keyframe` at its keyframe pixel, as the
/// keyframe started it.
pub fn reference_prior<F: FrameAccess, const N: usize>(
    keypoints: &KeypointBuffer<N>,
    pyramid: &Pyramid<'_, F>,
    keyframe: &Keyframe<N>,
    camera: &PinholeCamera,
    cfg: &TrackerConfig,
    descriptors: &mut Vec<FrameDescriptor, N>,
    set: &mut CorrespondenceSet<N>,
) -> Option<Pose> {
    describe_frame(keypoints, pyramid, descriptors);
    match_keyframe(descriptors, keyframe, &cfg.matching, set);
    let result = solve_pose(set, camera, None, &cfg.pnp);
    track_keyframe_points(keyframe, set);
    result
        .filter(|r| pose_accepted(r, cfg.min_inliers))
        .map(|r| r.camera_from_world)
}
