//! The firmware-sized back end, beside the firmware-sized tracker of
//! [`crate::tracking::embedded`]: a keyframe map of [`EMBEDDED_MAP_KEYFRAMES`] keyframes,
//! [`EMBEDDED_MAP_LANDMARKS`] landmarks and [`EMBEDDED_MAP_OBSERVATIONS`] observations, and the
//! scratch of a local bundle adjustment of [`EMBEDDED_BA_POSES`] poses,
//! [`EMBEDDED_BA_LANDMARKS`] landmarks and [`EMBEDDED_BA_OBSERVATIONS`] observations, all in one
//! [`EmbeddedBackendResources`] (all zero bytes: a `static` of it is `.bss`). The back-end
//! firmware (`examples/firmware-m7`, binary `backend-m7`) and its host reference
//! (`examples/backend_firmware_reference.rs`) both build their back end from these, so the two
//! run exactly the same configuration; the `[backend.*]` budgets of `budgets.toml` and the
//! firmware back-end section of `memory-layout.md` are for it. `docs/decisions.md` says how
//! the capacities were chosen.
//!
//! No loop closer: a firmware that wants one adds a [`crate::backend::LoopCloser`] of its own.

use crate::backend::{Backend, BackendConfig, BackendMode, BackendScratch};
use crate::map::keyframe_map::{KeyframeMap, KeyframeRecord, Landmark, MapObservation};
use crate::tracking::embedded::EMBEDDED_MAX_POINTS;
use crate::Error;

/// Keyframes the firmware's map holds; the next keyframe retires the oldest. 16: with 8, the
/// bundle adjustment's window and fixed keyframes alone, the fixed keyframes were retired too
/// soon and the refined trajectory drifted (`docs/decisions.md`).
pub const EMBEDDED_MAP_KEYFRAMES: usize = 16;
/// Landmark slots of the firmware's map (about 100 per keyframe: half of a keyframe's points
/// find a landmark of the map or are seen once).
pub const EMBEDDED_MAP_LANDMARKS: usize = 1536;
/// Observations the firmware's map holds: [`EMBEDDED_MAP_KEYFRAMES`] keyframes of
/// [`EMBEDDED_MAX_POINTS`] points.
pub const EMBEDDED_MAP_OBSERVATIONS: usize = EMBEDDED_MAP_KEYFRAMES * EMBEDDED_MAX_POINTS;
/// Poses of the firmware's local bundle adjustment (the window of 3 and up to 5 fixed).
pub const EMBEDDED_BA_POSES: usize = 8;
/// Landmarks of the firmware's local bundle adjustment.
pub const EMBEDDED_BA_LANDMARKS: usize = 256;
/// Observations of the firmware's local bundle adjustment.
pub const EMBEDDED_BA_OBSERVATIONS: usize = 1600;

/// The firmware back end's scratch, for the embedded tracker's keyframes of
/// [`EMBEDDED_MAX_POINTS`] points.
pub type EmbeddedBackendScratch = BackendScratch<
    EMBEDDED_MAX_POINTS,
    EMBEDDED_BA_POSES,
    EMBEDDED_BA_LANDMARKS,
    EMBEDDED_BA_OBSERVATIONS,
>;

/// The firmware back end, over an [`EmbeddedBackendResources`].
pub type EmbeddedBackend<'s> = Backend<
    's,
    EMBEDDED_MAX_POINTS,
    EMBEDDED_BA_POSES,
    EMBEDDED_BA_LANDMARKS,
    EMBEDDED_BA_OBSERVATIONS,
>;

/// Bytes of the firmware's keyframe map (its three slices).
pub const EMBEDDED_MAP_BYTES: usize = EMBEDDED_MAP_KEYFRAMES
    * core::mem::size_of::<KeyframeRecord>()
    + EMBEDDED_MAP_LANDMARKS * core::mem::size_of::<Landmark>()
    + EMBEDDED_MAP_OBSERVATIONS * core::mem::size_of::<MapObservation>();

/// Every buffer of the firmware back end: the keyframe map's storage and the back end's
/// scratch, made by the `const fn` [`EmbeddedBackendResources::new`] so that it can be a
/// `static` (of all zero bytes: `.bss`).
pub struct EmbeddedBackendResources {
    keyframes: [KeyframeRecord; EMBEDDED_MAP_KEYFRAMES],
    landmarks: [Landmark; EMBEDDED_MAP_LANDMARKS],
    observations: [MapObservation; EMBEDDED_MAP_OBSERVATIONS],
    scratch: EmbeddedBackendScratch,
}

impl core::fmt::Debug for EmbeddedBackendResources {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("EmbeddedBackendResources")
            .field("keyframes", &EMBEDDED_MAP_KEYFRAMES)
            .field("landmarks", &EMBEDDED_MAP_LANDMARKS)
            .field("observations", &EMBEDDED_MAP_OBSERVATIONS)
            .field("scratch", &self.scratch)
            .finish()
    }
}

impl Default for EmbeddedBackendResources {
    fn default() -> Self {
        Self::new()
    }
}

impl EmbeddedBackendResources {
    /// Empty resources, all zero bytes.
    pub const fn new() -> Self {
        Self {
            keyframes: [KeyframeRecord::ZEROED; EMBEDDED_MAP_KEYFRAMES],
            landmarks: [Landmark::ZEROED; EMBEDDED_MAP_LANDMARKS],
            observations: [MapObservation::ZEROED; EMBEDDED_MAP_OBSERVATIONS],
            scratch: EmbeddedBackendScratch::new(),
        }
    }

    /// A back end over these resources with configuration `cfg` (its map empty).
    pub fn backend(&mut self, cfg: BackendConfig) -> Result<EmbeddedBackend<'_>, Error> {
        let map = KeyframeMap::new(
            &mut self.keyframes,
            &mut self.landmarks,
            &mut self.observations,
        )?;
        Backend::new(cfg, map, &mut self.scratch)
    }
}

/// The firmware back end's configuration: the defaults of [`BackendConfig`] (association of
/// the 10 newest keyframes' landmarks, a window of 3 keyframes with up to 10 fixed, of which
/// [`EMBEDDED_BA_POSES`] leaves 5, 5 Levenberg-Marquardt iterations, Huber weights, the 5 mm
/// depth term) in [`BackendMode::LocalBundleAdjustment`].
pub fn embedded_backend_config() -> BackendConfig {
    BackendConfig {
        mode: BackendMode::LocalBundleAdjustment,
        ..BackendConfig::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::boxed::Box;

    #[test]
    fn the_profile_is_consistent() {
        let cfg = embedded_backend_config();
        assert_eq!(cfg.mode, BackendMode::LocalBundleAdjustment);
        assert!(cfg.bundle.validate().is_ok());
        assert!(cfg.window.keyframes <= EMBEDDED_BA_POSES);
        assert!(cfg.window.keyframes <= EMBEDDED_MAP_KEYFRAMES);
        let mut res = Box::new(EmbeddedBackendResources::new());
        let backend = res.backend(cfg).expect("the embedded capacities are valid");
        let map = backend.map();
        assert!(map.is_empty());
        assert_eq!(map.keyframe_capacity(), EMBEDDED_MAP_KEYFRAMES);
        assert_eq!(map.landmark_capacity(), EMBEDDED_MAP_LANDMARKS);
        assert_eq!(map.observation_capacity(), EMBEDDED_MAP_OBSERVATIONS);
        assert_eq!(map.landmark_count(), 0);
    }
}
