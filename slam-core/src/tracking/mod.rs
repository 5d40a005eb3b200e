//! Tracking: frames in, camera poses out.
//!
//! [`Tracker`] is the state machine ([`tracker`]); it borrows every buffer from a
//! [`TrackerResources`] the caller owns ([`resources`]) and is configured by a
//! [`TrackerConfig`] ([`config`]). An ordinary frame runs six stages, in this order, each a
//! function over the frame's [`CorrespondenceSet`] ([`correspondence`]): the points tracked
//! from the keyframe, each with its keyframe pixel, its current pixel, its 3-D point and its
//! status.
//!
//! 1. [`predict`]: the constant-velocity motion model projects each 3-D point to where the
//!    flow starts looking ([`predict::predict`]).
//! 2. [`flow`]: pyramidal Lucas-Kanade from the previous frame, forward-backward checked
//!    ([`flow::track_flow`]).
//! 3. [`cull`]: orientation culling against the keyframe's angles
//!    ([`cull::cull_by_orientation`]).
//! 4. [`dynamic`]: dynamic-point rejection, by an optional external prior, triangle voting and
//!    grid-guided RANSAC on the fundamental matrix with an epipolar filter.
//! 5. [`gate`]: the optional RANSAC homography or fundamental matrix ([`gate::gate`]).
//! 6. [`pose`]: PnP RANSAC seeded by the prediction, then refinement ([`pose::solve_pose`]).
//!
//! Around them: [`keyframe`] keeps the recent keyframes, decides when a new one is needed and
//! makes it; [`relocalise`] recovers a lost track; [`output`] is what each frame reports;
//! [`embedded`] is the firmware-sized profile.

pub mod config;
pub mod correspondence;
pub mod cull;
pub mod dynamic;
pub mod embedded;
pub mod flow;
pub mod gate;
pub mod keyframe;
pub mod monocular;
pub mod output;
pub mod plausibility;
pub mod pose;
pub mod predict;
pub mod reference;
pub mod relocalise;
pub mod resources;
pub mod tracker;

pub use config::{GeometricGate, TrackerConfig};
pub use correspondence::CorrespondenceSet;
pub use dynamic::{DynamicPrior, DynamicRejectionConfig, Fate, MaskPrior, NoPrior, PointFate};
pub use keyframe::{Keyframe, KeyframePolicy, MapPoint};
pub use monocular::{InitialisationWait, MonocularConfig};
pub use output::{FrameOutput, StageCounts, StageTimes, TrackingState};
pub use plausibility::{Implausible, PlausibilityConfig, PoseCheck};
pub use resources::{tracker_pixel_bytes, TrackerResources};
pub use tracker::Tracker;
