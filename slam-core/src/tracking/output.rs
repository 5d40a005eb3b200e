//! What the tracker says about a frame: its state, the pose, and the counts and times of each
//! stage.

use crate::geometry::se3::Pose;
use crate::tracking::monocular::InitialisationWait;
use crate::tracking::plausibility::PoseCheck;

/// The tracker's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TrackingState {
    /// No keyframe yet (waiting for a frame with enough depth).
    Initialising,
    /// Tracking from the last keyframe.
    Tracking,
    /// Too few inliers: no pose until relocalised.
    Lost,
    /// This frame was relocalised by descriptor matching; tracking resumes next frame.
    Relocalised,
}

impl TrackingState {
    /// The state's name, as printed in reports and logs.
    pub const fn name(self) -> &'static str {
        match self {
            TrackingState::Initialising => "Initialising",
            TrackingState::Tracking => "Tracking",
            TrackingState::Lost => "Lost",
            TrackingState::Relocalised => "Relocalised",
        }
    }
}

/// Counts after each stage of one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct StageCounts {
    /// Keypoints detected (keyframes, relocalisation and the reference prior only).
    pub detected: usize,
    /// Points given to the flow.
    pub to_track: usize,
    /// Points the flow tracked.
    pub tracked: usize,
    /// Points left after orientation culling.
    pub after_orientation: usize,
    /// Points left after the dynamic prior (as many as after orientation culling when the
    /// dynamic-point rejection is off).
    pub after_prior: usize,
    /// Points left after the triangle voting.
    pub after_voting: usize,
    /// Points left after the epipolar filter.
    pub after_epipolar: usize,
    /// Samples drawn by the RANSAC on the fundamental matrix (0 when it did not run).
    pub fundamental_iterations: u32,
    /// Points left after the geometric gate (homography or fundamental matrix).
    pub after_homography: usize,
    /// PnP inliers.
    pub pnp_inliers: usize,
    /// Monocular: candidate points tracked without a position yet (initialisation or the
    /// newest keyframe's).
    pub candidates: usize,
    /// Monocular: candidates triangulated on this frame.
    pub triangulated: usize,
}

/// Nanoseconds spent in each stage of one frame (from the caller's
/// [`crate::sensor::Clock`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct StageTimes {
    /// Pyramid build.
    pub pyramid_ns: u64,
    /// Optical flow.
    pub flow_ns: u64,
    /// Orientation culling and the geometric gate.
    pub cull_ns: u64,
    /// Dynamic-point rejection: the prior and the triangle voting.
    pub voting_ns: u64,
    /// Dynamic-point rejection: the grid-guided RANSAC on the fundamental matrix and the
    /// epipolar filter.
    pub ransac_ns: u64,
    /// PnP.
    pub pnp_ns: u64,
    /// Keyframe creation, relocalisation, or the reference prior of a frame without a measured
    /// velocity (detection, descriptors, matching).
    pub keyframe_ns: u64,
}

/// What the tracker says about one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FrameOutput {
    /// The state after this frame.
    pub state: TrackingState,
    /// The camera pose in the world (camera to world), `None` when lost or initialising.
    pub world_from_camera: Option<Pose>,
    /// Counts after each stage.
    pub counts: StageCounts,
    /// Time of each stage.
    pub times: StageTimes,
    /// Whether this frame became a keyframe.
    pub keyframe: bool,
    /// The plausibility check of the tracked pose (all zero when the frame was not tracked
    /// by flow and PnP: initialisation, relocalisation, or a failure before the check).
    pub check: PoseCheck,
    /// Monocular, while initialising: why no map was made on this frame (`None` otherwise).
    pub initialisation: Option<InitialisationWait>,
}
