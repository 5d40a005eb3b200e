//! Every parameter of the tracker, each with its default and unit.

use crate::config::{ExtractorConfig, LkConfig, PyramidConfig};
use crate::features::matcher::MatchConfig;
use crate::geometry::pnp::PnpConfig;
use crate::geometry::RansacConfig;
use crate::tracking::cull::DEFAULT_MAX_ANGLE_CHANGE_DEG;
use crate::tracking::dynamic::DynamicRejectionConfig;
use crate::tracking::keyframe::KeyframePolicy;
use crate::tracking::monocular::MonocularConfig;
use crate::tracking::plausibility::PlausibilityConfig;

/// The optional geometric gate between flow and pose, fitted between the points' keyframe
/// pixels and their pixels now.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum GeometricGate {
    /// No gate.
    Off,
    /// RANSAC homography (transfer error threshold).
    Homography(RansacConfig),
    /// RANSAC fundamental matrix (Sampson distance threshold).
    Fundamental(RansacConfig),
}

impl GeometricGate {
    /// The RANSAC homography gate with an 8 px threshold: loose, since a homography fits a 3-D
    /// scene under translation only approximately.
    pub fn homography_default() -> Self {
        GeometricGate::Homography(RansacConfig {
            threshold_px: 8.0,
            ..RansacConfig::default()
        })
    }
}

/// Every parameter of the tracker, each with its default. Start from
/// [`TrackerConfig::new`] (or [`Default`], for 640x480 frames) and change fields.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct TrackerConfig {
    /// Frame width in pixels. Default 640.
    pub width: usize,
    /// Frame height in pixels. Default 480.
    pub height: usize,
    /// Image pyramid (default 4 levels at 0.6).
    pub pyramid: PyramidConfig,
    /// Keyframe keypoints (default: up to 500, 32-pixel cells).
    pub extractor: ExtractorConfig,
    /// Lucas-Kanade (default 21x21 window, 30 iterations, 0.01 px, forward-backward 1 px).
    pub lk: LkConfig,
    /// Orientation culling: the largest change of a point's intensity-centroid angle since
    /// its keyframe, degrees, wrapped at +-180. Default 60 (the first seed study's rule).
    pub max_angle_change_deg: f32,
    /// Dynamic-point rejection between orientation culling and the gate (default
    /// [`DynamicRejectionConfig::default`]: on).
    pub dynamic: DynamicRejectionConfig,
    /// Geometric gate (default: [`GeometricGate::homography_default`], the RANSAC homography
    /// with an 8 px threshold, loose, since a homography fits a 3-D scene under translation
    /// only approximately; see `docs/decisions.md`).
    pub gate: GeometricGate,
    /// PnP RANSAC and refinement (default [`PnpConfig::default`]).
    pub pnp: PnpConfig,
    /// Fewest PnP inliers to keep tracking, and fewest keypoints with depth to make a
    /// keyframe. Default 15.
    pub min_inliers: usize,
    /// The keyframe rule (default a = b = 0.5, threshold 0.1, 75% tracked).
    pub keyframe: KeyframePolicy,
    /// Depth accepted for keyframe points, metres. Default 0.1 to 8.0.
    pub depth_range_m: (f32, f32),
    /// Relocalisation: descriptor matching (default: Hamming distance at most 64 of 256, ratio
    /// 0.8 to the second nearest).
    pub matching: MatchConfig,
    /// The plausibility check of every pose before it is reported (default
    /// [`PlausibilityConfig::default`]: enforced, at most 0.25 m and 30 degrees per frame).
    pub plausibility: PlausibilityConfig,
    /// Monocular tracking: points positioned by triangulation, any depth ignored (default
    /// [`MonocularConfig::default`]: off).
    pub monocular: MonocularConfig,
}

impl TrackerConfig {
    /// The defaults for `width x height` frames.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            pyramid: PyramidConfig::default(),
            extractor: ExtractorConfig::default(),
            lk: LkConfig::default(),
            max_angle_change_deg: DEFAULT_MAX_ANGLE_CHANGE_DEG,
            dynamic: DynamicRejectionConfig::default(),
            gate: GeometricGate::homography_default(),
            pnp: PnpConfig::default(),
            min_inliers: 15,
            keyframe: KeyframePolicy::default(),
            depth_range_m: (0.1, 8.0),
            matching: MatchConfig::default(),
            plausibility: PlausibilityConfig::default(),
            monocular: MonocularConfig::default(),
        }
    }
}

impl Default for TrackerConfig {
    /// The defaults for 640x480 frames.
    fn default() -> Self {
        Self::new(640, 480)
    }
}
