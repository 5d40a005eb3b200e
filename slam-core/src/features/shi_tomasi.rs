//! The Shi-Tomasi score: the smaller eigenvalue of the structure tensor over a square window,
//! computed in integers.
//!
//! Gradients are central differences, `gx = I(x+1, y) - I(x-1, y)` and
//! `gy = I(x, y+1) - I(x, y-1)` (twice the derivative, in grey levels). Over the window of
//! half-size `h` (side `2h + 1`) the sums `a = sum gx^2`, `b = sum gx gy`, `c = sum gy^2` give
//! `lambda_min = ((a + c) - sqrt((a - c)^2 + 4 b^2)) / 2`, with an integer square root rounded
//! down. The result is in grey levels squared (times 4, from the central differences), summed
//! over the window. It ranks corners and refines tracked positions after optical flow.

use crate::config::MAX_SHI_TOMASI_HALF_WINDOW;
use crate::image::ImageView;

/// The structure tensor sums `(a, b, c) = (sum gx^2, sum gx gy, sum gy^2)` over the window of
/// half-size `half` centred on `(x, y)`, or `None` when the window and its gradient
/// neighbours do not fit in the image or `half` exceeds [`MAX_SHI_TOMASI_HALF_WINDOW`].
pub fn structure_tensor(
    img: &ImageView<'_>,
    x: usize,
    y: usize,
    half: usize,
) -> Option<(i32, i32, i32)> {
    if half > MAX_SHI_TOMASI_HALF_WINDOW
        || x < half + 1
        || y < half + 1
        || x + half + 1 >= img.width()
        || y + half + 1 >= img.height()
    {
        return None;
    }
    let (x0, x1) = (x - half, x + half + 1);
    let (mut a, mut b, mut c) = (0i32, 0i32, 0i32);
    for yy in y - half..=y + half {
        let up = img.row(yy - 1)?.get(x0..x1)?;
        let mid = img.row(yy)?.get(x0 - 1..x1 + 1)?;
        let down = img.row(yy + 1)?.get(x0..x1)?;
        let left = mid.get(..x1 - x0)?;
        let right = mid.get(2..)?;
        for (((&u, &d), &l), &r) in up.iter().zip(down).zip(left).zip(right) {
            let gx = i32::from(r) - i32::from(l);
            let gy = i32::from(d) - i32::from(u);
            a += gx * gx;
            b += gx * gy;
            c += gy * gy;
        }
    }
    Some((a, b, c))
}

/// The smaller eigenvalue of a structure tensor `[[a, b], [b, c]]` (integer, rounded down).
pub fn min_eigenvalue_of(a: i32, b: i32, c: i32) -> u32 {
    let (a, b, c) = (i64::from(a), i64::from(b), i64::from(c));
    let d = (a - c) * (a - c) + 4 * b * b; // < 2^62 for the bounded windows
    let root = d.unsigned_abs().isqrt();
    let twice = (a + c) - i64::try_from(root).unwrap_or(i64::MAX);
    u32::try_from((twice / 2).max(0)).unwrap_or(u32::MAX)
}

/// The Shi-Tomasi score at `(x, y)` over a window of half-size `half`, or `None` when the
/// window does not fit.
pub fn min_eigenvalue(img: &ImageView<'_>, x: usize, y: usize, half: usize) -> Option<u32> {
    let (a, b, c) = structure_tensor(img, x, y, half)?;
    Some(min_eigenvalue_of(a, b, c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analytic_cases() {
        // A vertical edge has one zero eigenvalue; a corner has two large ones.
        let (w, h) = (20, 20);
        let edge: Vec<u8> = (0..w * h)
            .map(|i| if i % w < 10 { 0 } else { 200 })
            .collect();
        let v = ImageView::packed(&edge, w, h).unwrap();
        assert_eq!(min_eigenvalue(&v, 10, 10, 3), Some(0));
        let corner: Vec<u8> = (0..w * h)
            .map(|i| if i % w < 10 && i / w < 10 { 200 } else { 0 })
            .collect();
        let v = ImageView::packed(&corner, w, h).unwrap();
        assert!(min_eigenvalue(&v, 10, 10, 3).unwrap() > 10_000);
        let flat = vec![77u8; w * h];
        let v = ImageView::packed(&flat, w, h).unwrap();
        assert_eq!(min_eigenvalue(&v, 10, 10, 3), Some(0));
        assert_eq!(min_eigenvalue(&v, 3, 10, 3), None);
    }

    #[test]
    fn eigenvalue_matches_float() {
        for &(a, b, c) in &[(100, 30, 50), (5000, -4000, 6000), (1, 0, 1), (9, 12, 16)] {
            let (af, bf, cf) = (a as f64, b as f64, c as f64);
            let l = ((af + cf) - ((af - cf).powi(2) + 4.0 * bf * bf).sqrt()) / 2.0;
            let got = min_eigenvalue_of(a, b, c) as f64;
            assert!((got - l).abs() <= 1.0, "{a} {b} {c}: {got} vs {l}");
        }
    }
}
