//! The firmware-sized object tracker: one object of at most 50 corners in 320x240 frames read
//! in place, with the defaults of [`ObjectConfig`] and the template re-detector. The object firmware
//! (`examples/firmware-m7`, binary `object-m7`) and its host reference
//! (`examples/object_firmware_reference.rs`) both build their tracker from these, so the two
//! run exactly the same configuration; the `[object.*]` budgets of `budgets.toml` and the
//! object section of `memory-layout.md` are for it.

use crate::config::{PyramidConfig, DEFAULT_PYRAMID_LEVELS, DEFAULT_PYRAMID_SCALE};
use crate::image::InPlace;
use crate::object::config::ObjectConfig;
use crate::object::redetect::TemplateRedetector;
use crate::object::tracker::{object_pixel_bytes_in_place, ObjectResources, ObjectTracker};

/// Frame width, pixels.
pub const OBJECT_EMBEDDED_WIDTH: usize = 320;
/// Frame height, pixels.
pub const OBJECT_EMBEDDED_HEIGHT: usize = 240;
/// Most corners of the object: `N` of [`ObjectTracker`], and the configuration's
/// `corners.max_corners` (the default, 50).
pub const OBJECT_EMBEDDED_CORNERS: usize = 50;
/// Objects: `M` of [`ObjectTracker`].
pub const OBJECT_EMBEDDED_OBJECTS: usize = 1;

/// The pyramid: the default 4 levels at scale 0.6 (what [`ObjectConfig::new`] takes).
pub const OBJECT_EMBEDDED_PYRAMID: PyramidConfig = PyramidConfig {
    levels: DEFAULT_PYRAMID_LEVELS,
    scale: DEFAULT_PYRAMID_SCALE,
};

/// Bytes of pixel storage: two pyramids without level 0 (the tracker reads each frame in
/// place, as level 0 of its pyramid), [`object_pixel_bytes_in_place`].
pub const OBJECT_EMBEDDED_PIXEL_BYTES: usize = object_pixel_bytes_in_place(
    OBJECT_EMBEDDED_WIDTH,
    OBJECT_EMBEDDED_HEIGHT,
    &OBJECT_EMBEDDED_PYRAMID,
);

/// Every buffer of the firmware-sized object tracker, made by the `const fn`
/// [`ObjectResources::new`] so that it can be a `static`.
pub type EmbeddedObjectResources = ObjectResources<
    OBJECT_EMBEDDED_CORNERS,
    OBJECT_EMBEDDED_OBJECTS,
    [u8; OBJECT_EMBEDDED_PIXEL_BYTES],
>;

/// The firmware-sized object tracker type: it reads frames in place.
pub type EmbeddedObjectTracker<'r> =
    ObjectTracker<'r, OBJECT_EMBEDDED_CORNERS, OBJECT_EMBEDDED_OBJECTS, InPlace>;

/// Its re-detector: the template re-detector of one object, with its defaults (what
/// `slam track-object` uses without `--boxes`).
pub type EmbeddedObjectRedetector = TemplateRedetector<OBJECT_EMBEDDED_OBJECTS>;

/// The configuration: [`ObjectConfig::new`] for 320x240 (50 corners, 11x11
/// re-purification, 20 px margin: `slam track-object`'s defaults).
pub fn embedded_object_config() -> ObjectConfig {
    ObjectConfig::new(OBJECT_EMBEDDED_WIDTH, OBJECT_EMBEDDED_HEIGHT)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_profile_is_consistent() {
        let cfg = embedded_object_config();
        assert_eq!(cfg.pyramid, OBJECT_EMBEDDED_PYRAMID);
        assert_eq!(cfg.corners.max_corners, OBJECT_EMBEDDED_CORNERS);
        assert!(cfg.validate().is_ok());
        // Two pyramids of 27648 + 9890 + 3588 pixels (level 0, 76800, is the frame) and a
        // 640-byte row each.
        assert_eq!(
            OBJECT_EMBEDDED_PIXEL_BYTES,
            2 * (27_648 + 9_890 + 3_588 + 640)
        );
        assert_eq!(
            OBJECT_EMBEDDED_PIXEL_BYTES + 2 * 76_800,
            crate::object::object_pixel_bytes(320, 240, &cfg.pyramid)
        );
        let mut res = Box::new(EmbeddedObjectResources::new());
        assert!(EmbeddedObjectTracker::new(&mut res, cfg).is_ok());
    }
}
