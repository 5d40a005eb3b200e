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

    /// The coordinates as `f32` `[x, y]`, rounded to nearest (exact below 256 px; within
    /// `2^-24` relative above), for the floating-point geometry. The same values as
    /// `I16F16::to_num::<f32>`, in two instructions per coordinate on a core with an FPU
    /// (integer to float, then an exact scaling by `2^-16`).
    #[inline]
    pub fn to_f32(&self) -> [f32; 2] {
        // i32 -> f32 rounds once, to nearest even; the power-of-two scaling is exact.
        const SCALE: f32 = 1.0 / 65536.0;
        [
            self.x.to_bits() as f32 * SCALE,
            self.y.to_bits() as f32 * SCALE,
        ]
    }

    /// Squared distance to `other` in pixels squared, as `f32`.
    pub fn distance_sq(&self, other: &Point2) -> f32 {
        let dx = (self.x.to_bits() as f32 - other.x.to_bits() as f32) / 65536.0;
        let dy = (self.y.to_bits() as f32 - other.y.to_bits() as f32) / 65536.0;
        dx * dx + dy * dy
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the `fixed` crate's own conversion, over the whole range in steps that hit every
    /// rounding case (odd low bits above 2^24, ties among them).
    #[test]
    fn to_f32_is_fixeds_rounding() {
        let mut bits: i64 = i64::from(i32::MIN);
        while bits <= i64::from(i32::MAX) {
            let b = i32::try_from(bits).unwrap();
            let p = Point2::new(I16F16::from_bits(b), I16F16::from_bits(b.wrapping_neg()));
            assert_eq!(
                p.to_f32(),
                [p.x.to_num::<f32>(), p.y.to_num::<f32>()],
                "bits {b}"
            );
            bits += 65_537 * 3 + 1;
        }
        for b in [
            0,
            1,
            -1,
            16_777_217,
            16_777_219,
            -16_777_219,
            33_554_434,
            i32::MAX,
        ] {
            let v = I16F16::from_bits(b);
            assert_eq!(Point2::new(v, v).to_f32()[0], v.to_num::<f32>(), "bits {b}");
        }
    }
}
