//! Relocalisation (ORB-SLAM's `Relocalization`): when tracking is lost, the frame's keypoints
//! are described and matched against each recent keyframe's points (Hamming distance with a
//! ratio test), and PnP without a prior on each keyframe's matches gives the pose; the
//! keyframe with the most inliers wins. A lost frame never gets a made-up pose.

use heapless::Vec;

use crate::features::brief::{describe_keypoint, Descriptor};
use crate::features::matcher::{best_match, MatchConfig};
use crate::features::Keypoint;
use crate::geometry::camera::PinholeCamera;
use crate::geometry::pnp::PnpConfig;
use crate::geometry::se3::Pose;
use crate::geometry::Point2;
use crate::image::{FrameAccess, Pyramid};
use crate::tracking::correspondence::CorrespondenceSet;
use crate::tracking::keyframe::{Keyframe, Keyframes};
use crate::tracking::pose::{pose_accepted, solve_pose};

/// A described keypoint of the frame being relocalised: its descriptor and level-0 pixel.
pub type FrameDescriptor = (Descriptor, Point2);

/// Describes `keypoints` on `pyramid` into `out` (cleared first), skipping those whose
/// pattern does not fit; keypoints beyond `out`'s capacity `N` are left out.
pub fn describe_frame<F: FrameAccess, const N: usize>(
    keypoints: &[Keypoint],
    pyramid: &Pyramid<'_, F>,
    out: &mut Vec<FrameDescriptor, N>,
) {
    out.clear();
    for k in keypoints.iter().take(N) {
        if let Some(d) = describe_keypoint(pyramid, k) {
            // At most N keypoints are taken, so this fits.
            let _ = out.push((d, Point2::new(k.x, k.y)));
        }
    }
}

/// Fills `set` (cleared first) with the matches of `descriptors` among `keyframe`'s points:
/// for each descriptor, its best match by Hamming distance under `matching`'s threshold and
/// ratio test, as a correspondence from the keyframe point to the descriptor's pixel. A match
/// to a point found moving is dropped.
pub fn match_keyframe<const N: usize>(
    descriptors: &[FrameDescriptor],
    keyframe: &Keyframe<N>,
    matching: &MatchConfig,
    set: &mut CorrespondenceSet<N>,
) {
    set.clear();
    for (d, pixel) in descriptors {
        let candidates = keyframe.points.iter().map(|mp| &mp.descriptor);
        let Some(j) = best_match(d, candidates, matching) else {
            continue;
        };
        let (Some(mp), Ok(landmark)) = (keyframe.points.get(j), u16::try_from(j)) else {
            continue;
        };
        if mp.moving {
            continue;
        }
        // At most one match per descriptor, and the set holds N: a full set ends the matching.
        if !set.push(landmark, mp.pixel, *pixel, mp.world) {
            break;
        }
    }
}

/// The result of a relocalisation attempt.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Relocalisation {
    /// The pose found (`camera_from_world`), if any keyframe gave an accepted one.
    pub camera_from_world: Option<Pose>,
    /// Inliers of the best accepted pose, 0 when none.
    pub inliers: usize,
}

/// What relocalisation needs besides the frame's descriptors and the keyframes.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RelocaliseParams<'a> {
    /// The camera.
    pub camera: &'a PinholeCamera,
    /// Descriptor matching.
    pub matching: &'a MatchConfig,
    /// PnP (solved without a prior).
    pub pnp: &'a PnpConfig,
    /// Fewest inliers of an accepted pose.
    pub min_inliers: usize,
}

/// Matches `descriptors` against every keyframe in `keyframes` and solves PnP on each one's
/// matches, using `set` as scratch (left empty: a keyframe made from the relocalised frame
/// supplies the points to track next). Returns the pose with the most inliers.
pub fn relocalise<const N: usize, const K: usize>(
    descriptors: &[FrameDescriptor],
    keyframes: &Keyframes<N, K>,
    params: &RelocaliseParams<'_>,
    set: &mut CorrespondenceSet<N>,
) -> Relocalisation {
    let mut best = Relocalisation {
        camera_from_world: None,
        inliers: 0,
    };
    for kf in keyframes.iter() {
        match_keyframe(descriptors, kf, params.matching, set);
        if let Some(r) = solve_pose(set, params.camera, None, params.pnp) {
            if pose_accepted(&r, params.min_inliers) && r.inliers > best.inliers {
                best = Relocalisation {
                    camera_from_world: Some(r.camera_from_world),
                    inliers: r.inliers,
                };
            }
        }
    }
    set.clear();
    best
}
