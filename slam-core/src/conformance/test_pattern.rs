//! A deterministic synthetic test image, the same on every target: a smooth background with
//! overlapping rectangles, discs and triangles of random grey levels plus light pixel noise.
//! Firmware and host render it from the same seed to compare their results bit for bit, and
//! benchmarks use it when no recorded frame is available.

use crate::geometry::random::XorShift32;
use crate::image::ImageViewMut;

/// Renders the test pattern for `seed` into `img`.
pub fn render(img: &mut ImageViewMut<'_>, seed: u32) {
    let (w, h) = (img.width(), img.height());
    let wi = i64::try_from(w).unwrap_or(i64::MAX).max(1);
    let hi = i64::try_from(h).unwrap_or(i64::MAX).max(1);
    // Background: a gentle diagonal ramp from 60 to 140.
    for (y, row) in img.rows_mut().enumerate() {
        for (x, p) in row.iter_mut().enumerate() {
            let v = 60 + (80 * (x as i64 * hi + y as i64 * wi)) / (2 * wi * hi);
            *p = v.clamp(0, 255) as u8;
        }
    }
    let mut rng = XorShift32::new(seed);
    let wu = u32::try_from(w).unwrap_or(u32::MAX);
    let hu = u32::try_from(h).unwrap_or(u32::MAX);
    let shapes = 12 + (w * h / 4000).min(200);
    for _ in 0..shapes {
        let kind = rng.below(3);
        let cx = i64::from(rng.below(wu));
        let cy = i64::from(rng.below(hu));
        let size = i64::from(4 + rng.below((wu.min(hu) / 8).max(2)));
        let grey = rng.below(256) as u8;
        let ax = i64::from(rng.below(9)) - 4;
        let ay = i64::from(rng.below(9)) - 4;
        let y0 = (cy - size).max(0);
        let y1 = (cy + size).min(hi - 1);
        let x0 = (cx - size).max(0);
        let x1 = (cx + size).min(wi - 1);
        for y in y0..=y1 {
            let Some(row) = img.row_mut(y as usize) else {
                continue;
            };
            for x in x0..=x1 {
                let (dx, dy) = (x - cx, y - cy);
                let inside = match kind {
                    0 => dx.abs() <= size && (dy * 2).abs() <= size + ax.abs() * 2,
                    1 => dx * dx + dy * dy <= size * size,
                    // A triangle: below the diagonal of the square, sheared by (ax, ay).
                    _ => dy * (4 + ay.abs()) >= dx * (4 + ax.abs()) - size,
                };
                if inside {
                    if let Some(p) = row.get_mut(x as usize) {
                        *p = grey;
                    }
                }
            }
        }
    }
    // Light noise: +-2 grey levels, so that flat areas are not perfectly flat.
    for row in img.rows_mut() {
        for p in row.iter_mut() {
            let n = (rng.next_u32() >> 29) as i16 - 3; // -3..=4
            let n = n.clamp(-2, 2);
            *p = (i16::from(*p) + n).clamp(0, 255) as u8;
        }
    }
}
