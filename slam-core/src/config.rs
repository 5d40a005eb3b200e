//! The capacities and parameters of the lower layers (image, features, flow, map), each with
//! its default and unit; the tracker's own parameters are
//! [`crate::tracking::TrackerConfig`], which gathers these.
//!
//! Capacities are `const`s so that buffer sizes are visible in types and in
//! `memory-layout.md`; parameters are fields of small `Copy` structs whose `Default` is the
//! documented default.

use fixed::types::{I16F16, U16F16};

/// Largest accepted image side in pixels. It keeps every size product (`stride * height`,
/// pyramid totals) far from overflowing a 32-bit `usize`.
pub const MAX_IMAGE_DIM: usize = 4096;

/// Largest number of pyramid levels (level 0 included).
pub const MAX_PYRAMID_LEVELS: usize = 8;

/// Smallest accepted pyramid scale (ratio of a level's side to the previous one's).
pub const MIN_PYRAMID_SCALE: U16F16 = U16F16::from_bits(19_661); // 0.3 in Q16, rounded
/// Largest accepted pyramid scale.
pub const MAX_PYRAMID_SCALE: U16F16 = U16F16::from_bits(58_982); // 0.9 in Q16, rounded
/// Default pyramid scale, 0.6 (rounded to Q16: 39322 / 65536 = 0.600006).
pub const DEFAULT_PYRAMID_SCALE: U16F16 = U16F16::from_bits(39_322);
/// Default number of pyramid levels.
pub const DEFAULT_PYRAMID_LEVELS: usize = 4;

/// Largest intensity-centroid patch radius in pixels of a level.
pub const MAX_ORIENTATION_RADIUS: usize = 31;

/// Largest Shi-Tomasi window half-size in pixels (the window is `2 * half + 1` wide).
pub const MAX_SHI_TOMASI_HALF_WINDOW: usize = 7;

/// Capacity of the candidate buffer the extractor fills from all levels before spreading.
/// When more corners are found, the weakest are dropped and counted.
pub const MAX_CANDIDATES: usize = 4096;

/// Largest Lucas-Kanade window radius in pixels (the window is `2 * radius + 1` wide).
pub const MAX_LK_WINDOW_RADIUS: usize = 10;

/// Whether the target has 128-bit integer vectors (SSE2 on x86-64, NEON on AArch64), which the
/// row kernels of the pyramid, FAST and Lucas-Kanade are shaped for; on scalar cores (Cortex-M)
/// they take shapes with less work per lane.
pub const VECTOR_TARGET: bool = cfg!(any(target_arch = "x86_64", target_arch = "aarch64"));

/// Pyramidal Lucas-Kanade parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LkConfig {
    /// Window radius in pixels of each level; the window is `2r + 1` square. Default 10
    /// (21x21, OpenCV's default `winSize`); at most [`MAX_LK_WINDOW_RADIUS`].
    pub window_radius: usize,
    /// Gauss-Newton iterations per level at most. Default 30 (OpenCV's criteria).
    pub max_iterations: u32,
    /// Stop iterating when the update is shorter than this, in pixels of the level.
    /// Default 0.01 (OpenCV's criteria).
    pub epsilon_px: I16F16,
    /// The same stopping rule on the levels above 0, in pixels of the level. There the estimate
    /// only has to land where the next finer level converges, not at its final precision.
    /// Default 0.01, as `epsilon_px` (OpenCV stops every level alike); the embedded profile
    /// takes 0.08 (`docs/decisions.md`).
    pub coarse_epsilon_px: I16F16,
    /// Reject a point whose window gradient matrix has a smaller eigenvalue, per window pixel,
    /// below this, in (grey levels per pixel)^2. Default 0.1, the same test as OpenCV's
    /// `minEigThreshold = 1e-4` in its units.
    pub min_eigen_per_px: I16F16,
    /// Forward-backward check: track the result back to the first frame and reject the point
    /// when it lands farther than this from where it started, in level-0 pixels. Default 1.0;
    /// 0 disables the check.
    pub forward_backward_px: I16F16,
}

impl Default for LkConfig {
    fn default() -> Self {
        Self {
            window_radius: 10,
            max_iterations: 30,
            epsilon_px: I16F16::from_bits(655),         // 0.01
            coarse_epsilon_px: I16F16::from_bits(655),  // 0.01
            min_eigen_per_px: I16F16::from_bits(6_554), // 0.1
            forward_backward_px: I16F16::ONE,
        }
    }
}

/// Image pyramid parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PyramidConfig {
    /// Number of levels including level 0. Default 4; allowed `1..=MAX_PYRAMID_LEVELS`.
    pub levels: usize,
    /// Side ratio between consecutive levels. Default 0.6; allowed `[0.3, 0.9]`.
    pub scale: U16F16,
}

impl Default for PyramidConfig {
    fn default() -> Self {
        Self {
            levels: DEFAULT_PYRAMID_LEVELS,
            scale: DEFAULT_PYRAMID_SCALE,
        }
    }
}

/// FAST-9 detector parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FastConfig {
    /// Intensity threshold `t` in grey levels: a circle pixel is brighter when `I > p + t` and
    /// darker when `I < p - t`, as in OpenCV. Default 20 (ORB-SLAM's initial threshold).
    pub threshold: u8,
    /// Pixels skipped on every side; corners are searched in `[border, side - border)`.
    /// Default 3, the smallest value for which the radius-3 circle stays inside (OpenCV's).
    pub border_px: usize,
    /// Apply 3x3 non-maximum suppression on the score. Default true.
    pub nonmax_suppression: bool,
}

impl Default for FastConfig {
    fn default() -> Self {
        Self {
            threshold: 20,
            border_px: 3,
            nonmax_suppression: true,
        }
    }
}

/// How the extractor ranks corners inside a grid cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum CornerRanking {
    /// The FAST score (cheap). Default.
    FastScore,
    /// The Shi-Tomasi minimum eigenvalue over [`ExtractorConfig::shi_tomasi_half_window`].
    ShiTomasi,
}

/// Keypoint extraction parameters (FAST on every level, orientation, grid spread and cap).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ExtractorConfig {
    /// FAST parameters, applied on every level. The border is raised to
    /// `orientation_radius_px + 1` when smaller, so that every patch fits.
    pub fast: FastConfig,
    /// Maximum number of keypoints kept per frame (all levels). Default 500.
    pub max_features: usize,
    /// Grid cell side in pixels of the level the corner was found on. Default 32.
    pub cell_size_px: usize,
    /// Intensity-centroid patch radius in pixels of each level (the same on every level, so
    /// `radius / scale^l` level-0 pixels on level `l`). Default 15, ORB's 31-pixel patch.
    pub orientation_radius_px: usize,
    /// Corner ranking inside a cell. Default [`CornerRanking::FastScore`].
    pub ranking: CornerRanking,
    /// Shi-Tomasi window half-size in pixels. Default 3 (a 7x7 window).
    pub shi_tomasi_half_window: usize,
}

impl Default for ExtractorConfig {
    fn default() -> Self {
        Self {
            fast: FastConfig::default(),
            max_features: 500,
            cell_size_px: 32,
            orientation_radius_px: 15,
            ranking: CornerRanking::FastScore,
            shi_tomasi_half_window: 3,
        }
    }
}

/// Depth of the occupancy octree: 16 levels below the root, OctoMap's fixed depth, so a key is
/// three `u16` and the tree spans `2^16` cells a side (3,277 m at 5 cm).
pub const OCTREE_DEPTH: u8 = 16;

/// Longest ray the octree's integer DDA walks, in cells (`2^14`, 819 m at 5 cm). It keeps the
/// DDA's cross-multiplied distances inside 64 bits; longer rays are cut to this length.
pub const MAX_RAY_CELLS: u32 = 1 << 14;

/// Smallest octree cell side, metres ([`OctreeConfig::resolution_m`]).
pub const MIN_OCTREE_RESOLUTION_M: f32 = 0.001;
/// Largest octree cell side, metres ([`OctreeConfig::resolution_m`]).
pub const MAX_OCTREE_RESOLUTION_M: f32 = 10.0;

/// Occupancy octree parameters, OctoMap's defaults. Probabilities are turned into log-odds
/// `ln(p / (1 - p))` stored in [`fixed::types::I4F12`] (range [-8, 8), step 1/4096).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct OctreeConfig {
    /// Side of the smallest cell, metres. Default 0.05; allowed
    /// [`MIN_OCTREE_RESOLUTION_M`] to [`MAX_OCTREE_RESOLUTION_M`] (`[0.001, 10]`).
    pub resolution_m: f32,
    /// Probability a hit (the end cell of a ray) stands for. Default 0.7 (log-odds 0.847);
    /// allowed `(0.5, 1)`.
    pub prob_hit: f32,
    /// Probability a miss (a cell a ray passes through) stands for. Default 0.4 (log-odds
    /// -0.405); allowed `(0, 0.5)`.
    pub prob_miss: f32,
    /// Lower clamp of a cell's occupancy probability. Default 0.1192 (log-odds -2, OctoMap's
    /// `clamping_thres_min`); allowed `(0, occupancy_threshold)`.
    pub clamp_min: f32,
    /// Upper clamp of a cell's occupancy probability. Default 0.971 (log-odds 3.5, OctoMap's
    /// `clamping_thres_max`); allowed `(occupancy_threshold, 1)`.
    pub clamp_max: f32,
    /// A cell whose probability is at least this is occupied, below it free. Default 0.5.
    pub occupancy_threshold: f32,
    /// Rays longer than this are cut here and only clear space (no occupied end cell), metres.
    /// Default 8 (beyond a Kinect-class sensor's range); at most
    /// `MAX_RAY_CELLS * resolution_m`.
    pub max_range_m: f32,
}

impl Default for OctreeConfig {
    fn default() -> Self {
        Self {
            resolution_m: 0.05,
            prob_hit: 0.7,
            prob_miss: 0.4,
            clamp_min: 0.1192,
            clamp_max: 0.971,
            occupancy_threshold: 0.5,
            max_range_m: 8.0,
        }
    }
}
