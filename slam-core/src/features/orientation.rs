//! Intensity-centroid orientation, as in ORB (Rosin; Rublee et al.).
//!
//! Over the disc of radius `r` around the keypoint (pixels with `u^2 + v^2 <= r^2`, `u` to the
//! right and `v` down), the moments `m10 = sum u * I` and `m01 = sum v * I` are accumulated in
//! integers. The angle is `atan2(m01, m10)` from micromath, in radians in `(-pi, pi]`,
//! measured from the +x axis towards +y (clockwise on screen, since rows grow downwards).
//!
//! The radius is given in pixels of the level the keypoint was found on; the extractor uses
//! the same radius (default 15, ORB's 31-pixel patch) on every level, which is `r / s^l`
//! pixels of level 0 on level `l`.

use fixed::types::I4F12;
use micromath::F32Ext;

use crate::config::MAX_ORIENTATION_RADIUS;
use crate::image::ImageView;

/// Half-widths of the disc rows: `umax[v]` is the largest `u` with `u^2 + v^2 <= r^2`.
fn disc_half_widths(r: usize) -> [usize; MAX_ORIENTATION_RADIUS + 1] {
    let mut umax = [0usize; MAX_ORIENTATION_RADIUS + 1];
    let r2 = r * r;
    for (v, u) in umax.iter_mut().enumerate().take(r + 1) {
        *u = (r2 - v * v).isqrt();
    }
    umax
}

/// The moments `(m10, m01)` of the disc of radius `radius` centred on `(x, y)`, or `None` when
/// the disc does not fit in the image or the radius exceeds [`MAX_ORIENTATION_RADIUS`].
pub fn moments(img: &ImageView<'_>, x: usize, y: usize, radius: usize) -> Option<(i32, i32)> {
    if radius > MAX_ORIENTATION_RADIUS
        || x < radius
        || y < radius
        || x + radius >= img.width()
        || y + radius >= img.height()
    {
        return None;
    }
    let umax = disc_half_widths(radius);
    let mut m10: i32 = 0;
    let mut m01: i32 = 0;
    for (v, &u) in umax.iter().enumerate().take(radius + 1) {
        // Rows y - v and y + v share the half-width; v = 0 is counted once.
        let below = img.row(y + v)?.get(x - u..=x + u)?;
        let above = img.row(y - v)?.get(x - u..=x + u)?;
        let (mut sum_below, mut sum_above, mut wsum_below, mut wsum_above) =
            (0i32, 0i32, 0i32, 0i32);
        for (i, (&pb, &pa)) in below.iter().zip(above).enumerate() {
            let du = i as i32 - u as i32; // |du| <= 31: lossless
            sum_below += i32::from(pb);
            sum_above += i32::from(pa);
            wsum_below += du * i32::from(pb);
            wsum_above += du * i32::from(pa);
        }
        let vi = v as i32;
        if v == 0 {
            m10 += wsum_below;
        } else {
            m10 += wsum_below + wsum_above;
            m01 += vi * (sum_below - sum_above);
        }
    }
    Some((m10, m01))
}

/// The intensity-centroid angle in radians, or `None` when the disc does not fit.
/// A patch with both moments zero (a flat patch) has angle 0.
pub fn intensity_centroid_angle(
    img: &ImageView<'_>,
    x: usize,
    y: usize,
    radius: usize,
) -> Option<I4F12> {
    let (m10, m01) = moments(img, x, y, radius)?;
    if m10 == 0 && m01 == 0 {
        return Some(I4F12::ZERO);
    }
    // |m| < 2^24, so the conversion to f32 is exact.
    let a = F32Ext::atan2(m01 as f32, m10 as f32);
    Some(I4F12::checked_from_num(a).unwrap_or(I4F12::ZERO))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disc_half_widths_match_orb() {
        let u = disc_half_widths(15);
        assert_eq!(&u[..4], &[15, 14, 14, 14]);
        assert_eq!(u[15], 0);
        for (v, &uv) in u.iter().enumerate().take(16) {
            assert!(uv * uv + v * v <= 225);
            assert!((uv + 1) * (uv + 1) + v * v > 225);
        }
    }

    #[test]
    fn moments_match_brute_force() {
        let (w, h) = (48, 40);
        let img: Vec<u8> = (0..w * h).map(|i| ((i * 7919) % 251) as u8).collect();
        let v = ImageView::packed(&img, w, h).unwrap();
        for r in [3usize, 7, 15] {
            let (x, y) = (20usize, 19usize);
            let (mut m10, mut m01) = (0i64, 0i64);
            for dy in -(r as i64)..=r as i64 {
                for dx in -(r as i64)..=r as i64 {
                    if dx * dx + dy * dy <= (r * r) as i64 {
                        let p = v
                            .get((x as i64 + dx) as usize, (y as i64 + dy) as usize)
                            .unwrap();
                        m10 += dx * p as i64;
                        m01 += dy * p as i64;
                    }
                }
            }
            assert_eq!(
                moments(&v, x, y, r),
                Some((m10 as i32, m01 as i32)),
                "r {r}"
            );
        }
        assert_eq!(moments(&v, 5, 20, 15), None);
        assert_eq!(moments(&v, 20, 20, 40), None);
    }
}
