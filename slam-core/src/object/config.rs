//! Every parameter of the object tracker, each with its default and unit.

use crate::config::{LkConfig, PyramidConfig};
use crate::geometry::RansacConfig;
use crate::object::corners::CornerConfig;
use crate::object::repurify::RepurifyConfig;
use crate::Error;

/// Every parameter of the object tracker. Start from [`ObjectConfig::new`] and change
/// fields.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct ObjectConfig {
    /// Frame width, pixels.
    pub width: usize,
    /// Frame height, pixels.
    pub height: usize,
    /// Image pyramid. Default 4 levels at 0.6.
    pub pyramid: PyramidConfig,
    /// Lucas-Kanade. Default [`LkConfig::default`] (21x21 window, forward-backward 1 px).
    pub lk: LkConfig,
    /// Margin added to the box on every side before corners are searched in it, pixels.
    /// Default 20 (the study's). At least 0.
    pub margin_px: f32,
    /// Corner detection. Default [`CornerConfig::default`] (50 corners, 5x5 Shi-Tomasi).
    pub corners: CornerConfig,
    /// Re-purification after flow; `None` keeps flow's positions. Default
    /// `Some(RepurifyConfig::default())` (11x11 window).
    pub repurify: Option<RepurifyConfig>,
    /// RANSAC of the box's similarity transform. Default threshold 2 px, 100 samples, 0.99
    /// confidence, seed 1.
    pub ransac: RansacConfig,
    /// Fewest corners (tracked, then RANSAC inliers) to go on tracking; fewer means the
    /// object is lost. Default 6; at least 2.
    pub min_corners: usize,
    /// Largest RMS transfer error of the similarity's inliers, pixels; more means the object
    /// is lost. Default 1.5.
    pub max_residual_px: f32,
    /// Largest change of the box's scale in one frame (factor, either way); more means the
    /// object is lost. Default 1.25.
    pub max_scale_step: f32,
    /// Corners are replenished when fewer than this fraction of `corners.max_corners` are
    /// left. Default 0.7.
    pub replenish_below: f32,
    /// ... but only when at least this fraction of the corners tracked into the frame were
    /// inliers of its similarity (a frame with many outliers is likely an occlusion, whose
    /// corners belong to the occluder). Default 0.8.
    pub replenish_min_inlier_ratio: f32,
}

impl ObjectConfig {
    /// The defaults for `width x height` frames.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            pyramid: PyramidConfig::default(),
            lk: LkConfig::default(),
            margin_px: 20.0,
            corners: CornerConfig::default(),
            repurify: Some(RepurifyConfig::default()),
            ransac: RansacConfig {
                threshold_px: 2.0,
                max_iterations: 100,
                ..RansacConfig::default()
            },
            min_corners: 6,
            max_residual_px: 1.5,
            max_scale_step: 1.25,
            replenish_below: 0.7,
            replenish_min_inlier_ratio: 0.8,
        }
    }

    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<(), Error> {
        self.corners.validate()?;
        if let Some(r) = &self.repurify {
            r.validate()?;
        }
        if self.lk.window_radius == 0 || self.lk.window_radius > crate::config::MAX_LK_WINDOW_RADIUS
        {
            return Err(Error::BadParameter(
                "object lk.window_radius must be in 1..=10",
            ));
        }
        if !(self.margin_px >= 0.0) || !self.margin_px.is_finite() {
            return Err(Error::BadParameter("object margin_px must be >= 0"));
        }
        if !(self.ransac.threshold_px > 0.0) || !self.ransac.threshold_px.is_finite() {
            return Err(Error::BadParameter(
                "object ransac.threshold_px must be > 0",
            ));
        }
        if self.min_corners < 2 {
            return Err(Error::BadParameter("object min_corners must be >= 2"));
        }
        if !(self.max_residual_px > 0.0) {
            return Err(Error::BadParameter("object max_residual_px must be > 0"));
        }
        if !(self.max_scale_step >= 1.0) || !self.max_scale_step.is_finite() {
            return Err(Error::BadParameter("object max_scale_step must be >= 1"));
        }
        if !(0.0..=1.0).contains(&self.replenish_below)
            || !(0.0..=1.0).contains(&self.replenish_min_inlier_ratio)
        {
            return Err(Error::BadParameter(
                "object replenish_below and replenish_min_inlier_ratio must be in [0, 1]",
            ));
        }
        Ok(())
    }
}
