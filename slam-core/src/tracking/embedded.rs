//! The firmware-sized tracker: 320x240 frames read in place, at most 200 points per keyframe,
//! two keyframes kept for relocalisation and 1024 extractor candidates. The Cortex-M7 firmware
//! (`examples/firmware-m7`) and its host reference (`examples/firmware_reference.rs`) both
//! build their tracker from these, so the two run exactly the same configuration; the budgets
//! in `budgets.toml` and the firmware section of `memory-layout.md` are for it.

use crate::config::{ExtractorConfig, LkConfig, PyramidConfig, DEFAULT_PYRAMID_SCALE};
use fixed::types::I16F16;

use crate::image::InPlace;
use crate::tracking::config::TrackerConfig;
use crate::tracking::resources::{tracker_pixel_bytes, TrackerResources};
use crate::tracking::tracker::Tracker;

/// Frame width, pixels.
pub const EMBEDDED_WIDTH: usize = 320;
/// Frame height, pixels.
pub const EMBEDDED_HEIGHT: usize = 240;
/// Points per keyframe (the feature cap): `N` of [`Tracker`].
pub const EMBEDDED_MAX_POINTS: usize = 200;
/// Keyframes kept for relocalisation: `K` of [`Tracker`].
pub const EMBEDDED_KEYFRAMES: usize = 2;
/// Extractor candidates: `C` of [`Tracker`].
pub const EMBEDDED_CANDIDATES: usize = 1024;

/// Lucas-Kanade window radius of the embedded tracker: 3, a 7x7 window (one 8-lane vector per
/// row); `docs/decisions.md` has the measurement that chose it.
pub const EMBEDDED_LK_WINDOW_RADIUS: usize = 3;

/// Pyramid levels of the embedded tracker: 3 (the default is 4). At 320x240 and 30 frames a
/// second the motion model's prediction starts the flow close enough that the fourth level
/// (69x52 pixels) is not needed; `docs/decisions.md` has the measurement.
pub const EMBEDDED_PYRAMID_LEVELS: usize = 3;

/// Gauss-Newton iterations per LK level at most: 10 (the default is OpenCV's 30). At level 0,
/// 13% of the points never reach the 0.01 px step and used all 30 (`docs/decisions.md`).
pub const EMBEDDED_LK_MAX_ITERATIONS: u32 = 10;

/// The LK stopping step above level 0: 0.08 px of the level (the default is 0.01, as at
/// level 0), which halves the iterations there (`docs/decisions.md`).
pub const EMBEDDED_LK_COARSE_EPSILON_PX: I16F16 = I16F16::from_bits(5_243);

/// The pyramid of the embedded tracker: [`EMBEDDED_PYRAMID_LEVELS`] levels at the default
/// scale 0.6.
pub const EMBEDDED_PYRAMID: PyramidConfig = PyramidConfig {
    levels: EMBEDDED_PYRAMID_LEVELS,
    scale: DEFAULT_PYRAMID_SCALE,
};

/// Bytes of pixel storage of the embedded tracker, which reads frames in place: two pyramids
/// without level 0, and the FAST scratch.
pub const EMBEDDED_PIXEL_BYTES: usize =
    tracker_pixel_bytes::<InPlace>(EMBEDDED_WIDTH, EMBEDDED_HEIGHT, &EMBEDDED_PYRAMID);

/// Every buffer of the embedded tracker, made by the `const fn`
/// [`TrackerResources::new`] so that it can be a `static`.
pub type EmbeddedResources = TrackerResources<
    EMBEDDED_MAX_POINTS,
    EMBEDDED_KEYFRAMES,
    EMBEDDED_CANDIDATES,
    [u8; EMBEDDED_PIXEL_BYTES],
>;

/// The embedded tracker type: it reads frames in place.
pub type EmbeddedTracker<'r> =
    Tracker<'r, EMBEDDED_MAX_POINTS, EMBEDDED_KEYFRAMES, EMBEDDED_CANDIDATES, InPlace>;

/// The embedded tracker's configuration: the defaults of [`TrackerConfig`] for 320x240 frames,
/// with the feature cap at [`EMBEDDED_MAX_POINTS`], the LK window radius, iterations and
/// coarse stopping step at [`EMBEDDED_LK_WINDOW_RADIUS`], [`EMBEDDED_LK_MAX_ITERATIONS`] and
/// [`EMBEDDED_LK_COARSE_EPSILON_PX`], and the pyramid [`EMBEDDED_PYRAMID`].
pub fn embedded_config() -> TrackerConfig {
    let defaults = TrackerConfig::new(EMBEDDED_WIDTH, EMBEDDED_HEIGHT);
    TrackerConfig {
        pyramid: EMBEDDED_PYRAMID,
        extractor: ExtractorConfig {
            max_features: EMBEDDED_MAX_POINTS,
            ..defaults.extractor
        },
        lk: LkConfig {
            window_radius: EMBEDDED_LK_WINDOW_RADIUS,
            max_iterations: EMBEDDED_LK_MAX_ITERATIONS,
            coarse_epsilon_px: EMBEDDED_LK_COARSE_EPSILON_PX,
            ..defaults.lk
        },
        ..defaults
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::Copied;

    #[test]
    fn the_profile_is_consistent() {
        let cfg = embedded_config();
        assert_eq!(cfg.pyramid.levels, EMBEDDED_PYRAMID_LEVELS);
        assert_eq!(cfg.pyramid.scale, PyramidConfig::default().scale);
        assert_eq!(cfg.lk.max_iterations, EMBEDDED_LK_MAX_ITERATIONS);
        assert_eq!(cfg.lk.coarse_epsilon_px, EMBEDDED_LK_COARSE_EPSILON_PX);
        assert_eq!(cfg.extractor.max_features, EMBEDDED_MAX_POINTS);
        assert_eq!(cfg.lk.window_radius, EMBEDDED_LK_WINDOW_RADIUS);
        assert_eq!((cfg.width, cfg.height), (EMBEDDED_WIDTH, EMBEDDED_HEIGHT));
        let copying = tracker_pixel_bytes::<Copied>(320, 240, &cfg.pyramid);
        assert_eq!(EMBEDDED_PIXEL_BYTES + 2 * 320 * 240, copying);
    }
}
