//! The smoke run that firmware and host both execute to prove they compute the same thing:
//! render the built-in 320x240 test pattern, build the default pyramid, extract keypoints
//! with the default configuration, and checksum them with
//! [`crate::conformance::keypoint_checksum`].
//!
//! Each stage is a separate function so that firmware can time them one by one.

use crate::config::{
    ExtractorConfig, PyramidConfig, DEFAULT_PYRAMID_LEVELS, DEFAULT_PYRAMID_SCALE,
};
use crate::conformance::{keypoint_checksum, test_pattern};
use crate::features::extractor::extractor_scratch_bytes;
use crate::features::{Extractor, KeypointBuffer};
use crate::image::{pyramid_storage_bytes, ImageView, ImageViewMut, Pyramid};
use crate::Error;

/// Width of the smoke image.
pub const SMOKE_WIDTH: usize = 320;
/// Height of the smoke image.
pub const SMOKE_HEIGHT: usize = 240;
/// Seed of the smoke image's test pattern.
pub const SMOKE_SEED: u32 = 2026;
/// Bytes of the smoke image.
pub const SMOKE_IMAGE_BYTES: usize = SMOKE_WIDTH * SMOKE_HEIGHT;
/// Bytes of the smoke pyramid (default levels and scale).
pub const SMOKE_PYRAMID_BYTES: usize = pyramid_storage_bytes(
    SMOKE_WIDTH,
    SMOKE_HEIGHT,
    DEFAULT_PYRAMID_LEVELS,
    DEFAULT_PYRAMID_SCALE,
);
/// Bytes of extractor scratch for the smoke image.
pub const SMOKE_SCRATCH_BYTES: usize = extractor_scratch_bytes(SMOKE_WIDTH);
/// Keypoint capacity of the smoke run (the default `max_features`).
pub const SMOKE_MAX_KEYPOINTS: usize = 500;
/// Candidate capacity of the smoke run's extractor.
pub const SMOKE_CANDIDATES: usize = 2048;

/// What the smoke run prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SmokeResult {
    /// Keypoints kept.
    pub keypoints: usize,
    /// [`keypoint_checksum`] of the kept keypoints.
    pub checksum: u32,
}

/// Stage 1: renders the smoke image into `image` (at least [`SMOKE_IMAGE_BYTES`]).
pub fn render_image(image: &mut [u8]) -> Result<(), Error> {
    let mut view = ImageViewMut::packed(image, SMOKE_WIDTH, SMOKE_HEIGHT)?;
    test_pattern::render(&mut view, SMOKE_SEED);
    Ok(())
}

/// Stage 2: builds the default pyramid of the smoke image into `storage`.
pub fn build_pyramid<'s>(image: &[u8], storage: &'s mut [u8]) -> Result<Pyramid<'s>, Error> {
    let view = ImageView::packed(image, SMOKE_WIDTH, SMOKE_HEIGHT)?;
    Pyramid::build(&view, &PyramidConfig::default(), storage)
}

/// Stage 3: extracts keypoints with the default configuration and checksums them.
pub fn detect(
    pyramid: &Pyramid<'_>,
    extractor: &mut Extractor<SMOKE_CANDIDATES>,
    scratch: &mut [u8],
    out: &mut KeypointBuffer<SMOKE_MAX_KEYPOINTS>,
) -> Result<SmokeResult, Error> {
    let cfg = ExtractorConfig {
        max_features: SMOKE_MAX_KEYPOINTS,
        ..ExtractorConfig::default()
    };
    extractor.extract(pyramid, &cfg, scratch, out)?;
    Ok(SmokeResult {
        keypoints: out.len(),
        checksum: keypoint_checksum(out),
    })
}

/// All three stages in one call.
pub fn run_smoke(
    image: &mut [u8],
    pyramid_storage: &mut [u8],
    extractor: &mut Extractor<SMOKE_CANDIDATES>,
    scratch: &mut [u8],
    out: &mut KeypointBuffer<SMOKE_MAX_KEYPOINTS>,
) -> Result<SmokeResult, Error> {
    render_image(image)?;
    let pyramid = build_pyramid(image, pyramid_storage)?;
    detect(&pyramid, extractor, scratch, out)
}
