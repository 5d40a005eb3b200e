//! The optional dynamic prior: a per-pixel probability that a moving object is seen there,
//! from outside the tracker (a person detector's boxes, a segmenter's mask, the synthetic
//! renderer's mask of moving objects).
//!
//! The tracker asks it about each tracked point (where the flow put it) and each keypoint of a
//! new keyframe. A point at or above `DynamicRejectionConfig::prior_threshold` is removed
//! before the voting, and never becomes a keyframe point; below it, the prior is the point's
//! dynamic score when the voting scores it lower. The trait reads whatever storage the caller
//! has; [`MaskPrior`] reads a mask image in place, [`NoPrior`] is the absence of one.

use fixed::types::U0F8;

use crate::geometry::Point2;

/// A per-pixel probability of a moving object.
pub trait DynamicPrior {
    /// The probability that level-0 pixel `(x, y)` sees a moving object (255 bits = certain);
    /// pixels outside the prior's image are static.
    fn probability(&self, x: usize, y: usize) -> U0F8;

    /// The probability at the pixel nearest `p` (points left or above the image are
    /// static).
    fn probability_at(&self, p: &Point2) -> U0F8 {
        let round = |v: fixed::types::I16F16| usize::try_from(v.round().to_num::<i32>()).ok();
        match (round(p.x), round(p.y)) {
            (Some(x), Some(y)) => self.probability(x, y),
            _ => U0F8::ZERO,
        }
    }
}

/// No prior: every pixel is static.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct NoPrior;

impl DynamicPrior for NoPrior {
    fn probability(&self, _x: usize, _y: usize) -> U0F8 {
        U0F8::ZERO
    }
}

/// A mask image, row-major, one byte per pixel, read in place: 0 static, 255 certainly
/// moving, values between are probabilities (the byte as [`U0F8`] bits).
#[derive(Debug, Clone, Copy)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MaskPrior<'a> {
    mask: &'a [u8],
    width: usize,
    height: usize,
}

impl<'a> MaskPrior<'a> {
    /// A prior over `width x height` pixels of `mask`; `None` when `mask` is shorter than
    /// that.
    pub fn new(mask: &'a [u8], width: usize, height: usize) -> Option<Self> {
        let needed = width.checked_mul(height)?;
        (mask.len() >= needed).then_some(Self {
            mask,
            width,
            height,
        })
    }

    /// Width, pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> usize {
        self.height
    }
}

impl DynamicPrior for MaskPrior<'_> {
    fn probability(&self, x: usize, y: usize) -> U0F8 {
        if x >= self.width || y >= self.height {
            return U0F8::ZERO;
        }
        let v = y
            .checked_mul(self.width)
            .and_then(|o| o.checked_add(x))
            .and_then(|i| self.mask.get(i).copied())
            .unwrap_or(0);
        U0F8::from_bits(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fixed::types::I16F16;

    #[test]
    fn a_mask_is_read_where_the_point_rounds_to() {
        let mut m = [0u8; 12];
        m[4 * 2 + 1] = 255; // (1, 2)
        m[3] = 128; // (3, 0)
        let prior = MaskPrior::new(&m, 4, 3).unwrap();
        assert_eq!(prior.probability(1, 2).to_bits(), 255);
        assert_eq!(prior.probability(3, 0).to_bits(), 128);
        assert_eq!(prior.probability(0, 0), U0F8::ZERO);
        assert_eq!(prior.probability(4, 0), U0F8::ZERO);
        assert_eq!(prior.probability(0, 3), U0F8::ZERO);
        let p = Point2::new(I16F16::from_num(1.4), I16F16::from_num(1.6));
        assert_eq!(prior.probability_at(&p).to_bits(), 255);
        let outside = Point2::new(I16F16::from_num(-3), I16F16::from_num(1));
        assert_eq!(prior.probability_at(&outside), U0F8::ZERO);
        assert!(MaskPrior::new(&m, 4, 4).is_none());
        assert_eq!(NoPrior.probability(1, 2), U0F8::ZERO);
    }
}
