//! A 2-D point in pixel coordinates, in fixed point.

use fixed::types::I16F16;

/// A point in pixel coordinates (pixel centres at integers), `I16F16`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Point2 {
    /// Column.
    pub x: I16F16,
    /// Row.
    pub y: I16F16,
}

impl Point2 {
    /// A point from its coordinates.
    pub const fn new(x: I16F16, y: I16F16) -> Self {
        Self { x, y }
    }

    /// A point from `f32` coordinates (saturating; NaN becomes 0).
    pub fn from_f32(x: f32, y: f32) -> Self {
        let cvt = |v: f32| {
            I16F16::checked_from_num(v).unwrap_or(if v > 0.0 {
                I16F16::MAX
            } else if v < 0.0 {
                I16F16::MIN
            } else {
                I16F16::ZERO
            })
        };
        Self {
            x: cvt(x),
            y: cvt(y),
        }
    }

    /// Squared distance to `other` in pixels squared, as `f32`.
    pub fn distance_sq(&self, other: &Point2) -> f32 {
        let dx = (self.x.to_bits() as f32 - other.x.to_bits() as f32) / 65536.0;
        let dy = (self.y.to_bits() as f32 - other.y.to_bits() as f32) / 65536.0;
        dx * dx + dy * dy
    }
}
