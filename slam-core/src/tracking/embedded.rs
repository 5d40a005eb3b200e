//! The firmware-sized tracker: 320x240 frames read in place, at most 200 points per keyframe,
//! two keyframes kept for relocalisation and 1024 extractor candidates. The Cortex-M7 firmware
//! (`examples/firmware-m7`) and its host reference (`examples/firmware_reference.rs`) both
//! build their tracker from these, so the two run exactly the same configuration; the budgets
//! in `budgets.toml` and the firmware section of `memory-layout.md` are for it.

use crate::config::{
    ExtractorConfig, LkConfig, PyramidConfig, DEFAULT_PYRAMID_LEVELS, DEFAULT_PYRAMID_SCALE,
};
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

/// The pyramid of the embedded tracker: the default 4 levels at scale 0.6.
pub const EMBEDDED_PYRAMID: PyramidConfig = PyramidConfig {
    levels: DEFAULT_PYRAMID_LEVELS,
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
/// with the feature cap at [`EMBEDDED_MAX_POINTS`], the LK window radius at
/// [`EMBEDDED_LK_WINDOW_RADIUS`] and the default pyramid.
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
        assert_eq!(cfg.pyramid, PyramidConfig::default());
        assert_eq!(cfg.extractor.max_features, EMBEDDED_MAX_POINTS);
        assert_eq!(cfg.lk.window_radius, EMBEDDED_LK_WINDOW_RADIUS);
        assert_eq!((cfg.width, cfg.height), (EMBEDDED_WIDTH, EMBEDDED_HEIGHT));
        let copying = tracker_pixel_bytes::<Copied>(320, 240, &cfg.pyramid);
        assert_eq!(EMBEDDED_PIXEL_BYTES + 2 * 320 * 240, copying);
    }
}
