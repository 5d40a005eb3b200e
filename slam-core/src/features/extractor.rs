//! Keypoint extraction over every pyramid level: FAST-9, grid spread and cap, orientation.
//!
//! For each level `l`, FAST runs on the level image with the configured threshold and a
//! border of `max(fast.border_px, orientation_radius_px + 1)` pixels (plus the Shi-Tomasi
//! window when it ranks), so that every kept corner has a complete orientation patch. Corners
//! go into the extractor's [`CandidateBuffer`] of capacity `C`, are spread over the grid and
//! capped at `max_features` (see [`crate::features::grid`]), and the survivors get their
//! intensity-centroid angle on their own level. Coordinates are then mapped to level-0 pixels
//! with [`crate::image::pyramid::to_level0`].

use crate::config::{CornerRanking, ExtractorConfig, MAX_CANDIDATES, MAX_PYRAMID_LEVELS};
use crate::features::fast::{self, fast_scratch_bytes};
use crate::features::grid::{Candidate, CandidateBuffer};
use crate::features::orientation::intensity_centroid_angle;
use crate::features::shi_tomasi::min_eigenvalue;
use crate::features::{Keypoint, KeypointBuffer};
use crate::image::pyramid::to_level0;
use crate::image::{FrameAccess, Pyramid};
use crate::Error;

/// Counts of one extraction.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ExtractStats {
    /// FAST corners found on all levels (after non-maximum suppression).
    pub detected: usize,
    /// Corners dropped because the candidate buffer was full (the weakest ones).
    pub dropped_buffer_full: usize,
    /// Corners dropped by the per-frame cap after spreading.
    pub dropped_cap: usize,
    /// Keypoints written to the output.
    pub kept: usize,
    /// FAST corners found per level.
    pub detected_per_level: [u32; MAX_PYRAMID_LEVELS],
    /// Keypoints kept per level.
    pub kept_per_level: [u32; MAX_PYRAMID_LEVELS],
}

/// Bytes of scratch [`Extractor::extract`] needs for a pyramid whose level 0 is `width` wide.
pub const fn extractor_scratch_bytes(width: usize) -> usize {
    fast_scratch_bytes(width)
}

/// Extracts oriented keypoints from a pyramid. Holds the candidate buffer of capacity `C`
/// (default [`MAX_CANDIDATES`]); `const fn new` lets it live in a `static`.
#[derive(Debug)]
pub struct Extractor<const C: usize = MAX_CANDIDATES> {
    candidates: CandidateBuffer<C>,
}

impl<const C: usize> Default for Extractor<C> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const C: usize> Extractor<C> {
    /// An extractor with an empty candidate buffer.
    pub const fn new() -> Self {
        Self {
            candidates: CandidateBuffer::new(),
        }
    }

    /// Extracts up to `cfg.max_features` keypoints from every level of `pyramid` into `out`
    /// (cleared first). `scratch` must hold [`extractor_scratch_bytes`] of level 0's width.
    /// Fails when `cfg.max_features` exceeds the capacity `N` of `out`.
    pub fn extract<F: FrameAccess, const N: usize>(
        &mut self,
        pyramid: &Pyramid<'_, F>,
        cfg: &ExtractorConfig,
        scratch: &mut [u8],
        out: &mut KeypointBuffer<N>,
    ) -> Result<ExtractStats, Error> {
        if cfg.max_features > N {
            return Err(Error::BadParameter(
                "max_features exceeds the keypoint buffer capacity",
            ));
        }
        if cfg.orientation_radius_px > crate::config::MAX_ORIENTATION_RADIUS {
            return Err(Error::BadParameter("orientation_radius_px above 31"));
        }
        if cfg.shi_tomasi_half_window > crate::config::MAX_SHI_TOMASI_HALF_WINDOW {
            return Err(Error::BadParameter("shi_tomasi_half_window above 7"));
        }
        out.clear();
        self.candidates.clear();
        let mut stats = ExtractStats::default();
        let mut fast_cfg = cfg.fast;
        let mut border = fast_cfg.border_px.max(cfg.orientation_radius_px + 1);
        if cfg.ranking == CornerRanking::ShiTomasi {
            border = border.max(cfg.shi_tomasi_half_window + 2);
        }
        fast_cfg.border_px = border;
        let mut sizes = [(0usize, 0usize); MAX_PYRAMID_LEVELS];
        for (l, size) in sizes.iter_mut().enumerate().take(pyramid.levels()) {
            let Some(img) = pyramid.level(l) else {
                continue;
            };
            *size = (img.width(), img.height());
            let level = u8::try_from(l).unwrap_or(u8::MAX);
            let candidates = &mut self.candidates;
            let ranking = cfg.ranking;
            let half = cfg.shi_tomasi_half_window;
            let n = fast::detect(&img, &fast_cfg, scratch, |c| {
                let rank = match ranking {
                    CornerRanking::FastScore => u32::from(c.score),
                    CornerRanking::ShiTomasi => {
                        min_eigenvalue(&img, usize::from(c.x), usize::from(c.y), half).unwrap_or(0)
                    }
                };
                candidates.push(Candidate::new(c.x, c.y, level, c.score, rank));
            })?;
            stats.detected += n;
            stats.detected_per_level[l] = u32::try_from(n).unwrap_or(u32::MAX);
        }
        self.candidates
            .spread(cfg.cell_size_px, &sizes, cfg.max_features);
        let spread = self.candidates.stats();
        stats.dropped_buffer_full = spread.dropped_full;
        stats.dropped_cap = spread.dropped_cap;
        let scale = pyramid.scale();
        for c in self.candidates.as_slice() {
            let l = usize::from(c.level);
            let Some(img) = pyramid.level(l) else {
                continue;
            };
            let (x, y) = (usize::from(c.x), usize::from(c.y));
            let Some(angle) = intensity_centroid_angle(&img, x, y, cfg.orientation_radius_px)
            else {
                continue;
            };
            let (x0, y0) = to_level0(scale, l, x, y);
            let kp = Keypoint {
                x: x0,
                y: y0,
                angle,
                level: c.level,
                score: c.score,
            };
            if out.push(kp).is_err() {
                break;
            }
            if let Some(k) = stats.kept_per_level.get_mut(l) {
                *k += 1;
            }
        }
        stats.kept = out.len();
        Ok(stats)
    }
}
