//! Re-purification (the Nantong study's step 4): after optical flow predicts a corner, the
//! pixel with the highest Shi-Tomasi response in an `N x N` window around the prediction
//! becomes the corner. Flow alone drifts a little every frame; snapping to the response's
//! maximum ties the corner to the image structure again.
//!
//! The response is [`crate::features::shi_tomasi`]'s: central-difference gradients, their
//! products summed over a `(2h + 1)^2` window, the smaller eigenvalue of that tensor. Here
//! the products are computed once over the search area (`N + 2h` pixels a side) into
//! summed-area tables, so each of the `N^2` candidate windows costs four lookups per sum
//! instead of `(2h + 1)^2` products. All of it is integer arithmetic.
//!
//! Ties (equal responses) go to the candidate nearest the prediction, then to the first in
//! row-major order, so the result does not depend on the scan.

use fixed::types::I16F16;

use crate::config::MAX_SHI_TOMASI_HALF_WINDOW;
use crate::features::shi_tomasi::{min_eigenvalue, min_eigenvalue_of};
use crate::geometry::Point2;
use crate::image::ImageView;
use crate::Error;

/// Largest re-purification window side, pixels.
pub const MAX_REPURIFY_WINDOW: usize = 21;

/// Side of the largest summed-area table: the window plus the response window on each side.
const MAX_AREA: usize = MAX_REPURIFY_WINDOW + 2 * MAX_SHI_TOMASI_HALF_WINDOW;
/// Entries of a summed-area table (one leading row and column of zeros).
const TABLE: usize = (MAX_AREA + 1) * (MAX_AREA + 1);

/// Re-purification parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct RepurifyConfig {
    /// Window side `N`, pixels: odd, `1..=MAX_REPURIFY_WINDOW`. Default 11 (the study's
    /// 11x11). 1 leaves every corner where flow put it (rounded to the pixel).
    pub window: usize,
    /// Half-size `h` of the Shi-Tomasi response window (`2h + 1` square), `1..=7`. Default 2
    /// (5x5).
    pub half_window: usize,
    /// How the whole-pixel maximum is refined to a fraction of a pixel. Default
    /// [`Refine::Parabola`] ([`Refine::GradientLines`] follows a lone junction more closely,
    /// but on the `block` preset's textured faces it moved corners between neighbouring
    /// structures: 83.6% of frame-1 corners within 1 px against 94.9% with the parabola).
    pub refine: Refine,
}

/// Refinement of the response's whole-pixel maximum.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Refine {
    /// None: the whole pixel.
    Whole,
    /// On each axis, the vertex of the parabola through the responses at the maximum and its
    /// two neighbours (when both are in the window), at most half a pixel away.
    Parabola,
    /// The corner of the image structure itself, not the response's maximum: the point
    /// nearest to every gradient line of a `(2 * GRADIENT_LINES_RADIUS + 1)^2` window
    /// (Forstner's corner, as OpenCV's `cornerSubPix` computes it), found from the
    /// prediction, not from the window's response maximum. It minimises
    /// `sum (g_i . (q - p_i))^2` over the window's pixels `p_i` with gradients `g_i`. The
    /// junction of a printed pattern is a point of the surface, which a change of view moves
    /// with the surface; the response's maximum is not (on the `block` preset it lies about
    /// 1.9 px from the junction, in a direction that turns and stretches with the view).
    ///
    /// Gradients are Scharr's (central differences turn a slanted edge's gradient by a few
    /// degrees, which moved the point by 0.25 px median on rotated views); the 3x3 pixels
    /// around the window's centre, where the gradients of the edges mix, are left out
    /// (`cornerSubPix`'s zero zone); the window moves to the pixel nearest the solution
    /// until it settles ([`GRADIENT_LINES_ITERATIONS`]). The corner is `None` (lost) when the
    /// solution moves more than half the re-purification window from the prediction, does
    /// not settle, or when the gradient lines do not meet in a point: their RMS distance from
    /// it (gradient-weighted) above [`GRADIENT_LINES_MAX_SPREAD_PX`], a window that holds more
    /// than one structure.
    GradientLines,
}

/// Half-size of the window of [`Refine::GradientLines`], pixels (a 7x7 window).
pub const GRADIENT_LINES_RADIUS: i64 = 3;

/// Iterations of [`Refine::GradientLines`]: the window moves to the pixel nearest the last
/// solution, until the solution is within half a pixel of the window's centre, or within a
/// quarter pixel of the last window's (a point near a pixel's edge).
pub const GRADIENT_LINES_ITERATIONS: usize = 6;

/// Largest RMS distance of [`Refine::GradientLines`]' gradient lines from their point, pixels.
/// A junction of sharp edges imaged with a one-pixel blur gives about 0.55 (the lines of a
/// blurred edge's pixels lie up to a pixel from its centre line); windows that hold a second
/// edge or junction (a foreshortened face's cells, a few pixels wide) give 1.2 to 2.5.
pub const GRADIENT_LINES_MAX_SPREAD_PX: f32 = 0.8;

/// Forstner's corner by [`gradient_lines`], iterated from `(x, y)` (Q16 pixels; see
/// [`Refine::GradientLines`]): the corner in Q16, at most `reach` whole pixels from `(x, y)`
/// on each axis.
fn gradient_lines_iterated(img: &ImageView<'_>, x: i64, y: i64, reach: i64) -> Option<(i64, i64)> {
    let (mut cx, mut cy) = ((x + (1 << 15)) >> 16, (y + (1 << 15)) >> 16);
    let mut last: Option<(i64, i64)> = None;
    for _ in 0..GRADIENT_LINES_ITERATIONS {
        let (ox, oy) = gradient_lines(img, cx, cy)?;
        let (qx, qy) = ((cx << 16) + ox, (cy << 16) + oy);
        if (qx - x).abs() > reach << 16 || (qy - y).abs() > reach << 16 {
            return None;
        }
        if ox.abs() <= 1 << 15 && oy.abs() <= 1 << 15 {
            return Some((qx, qy));
        }
        // A point near a pixel's edge: the windows of the pixels either side agree within a
        // quarter pixel (and the iteration would go back and forth between them).
        if let Some((lx, ly)) = last {
            if (qx - lx).abs() <= 1 << 14 && (qy - ly).abs() <= 1 << 14 {
                return Some(((qx + lx) >> 1, (qy + ly) >> 1));
            }
        }
        last = Some((qx, qy));
        (cx, cy) = ((qx + (1 << 15)) >> 16, (qy + (1 << 15)) >> 16);
    }
    None
}

/// Forstner's corner in the window centred on the whole pixel `(x, y)`: its offset from it in
/// Q16 pixels (at most the window's radius plus one on each axis), or `None` (window outside
/// the image, degenerate gradients, too far, or lines that do not meet: see
/// [`Refine::GradientLines`]).
fn gradient_lines(img: &ImageView<'_>, x: i64, y: i64) -> Option<(i64, i64)> {
    const SIDE: usize = 2 * GRADIENT_LINES_RADIUS as usize + 1;
    let r = GRADIENT_LINES_RADIUS;
    let (w, h) = (
        i64::try_from(img.width()).ok()?,
        i64::try_from(img.height()).ok()?,
    );
    if x - r < 1 || y - r < 1 || x + r + 1 >= w || y + r + 1 >= h {
        return None;
    }
    // Scharr gradients of the window (|g| < 16 * 255 < 2^12), zero in the zero zone.
    let mut grads = [[(0i64, 0i64); SIDE]; SIDE];
    let (mut a, mut b, mut c, mut bx, mut by) = (0i64, 0i64, 0i64, 0i64, 0i64);
    for (j, dy) in (-r..=r).enumerate() {
        let yy = usize::try_from(y + dy).ok()?;
        let up = img.row(yy - 1)?;
        let mid = img.row(yy)?;
        let down = img.row(yy + 1)?;
        for (i, dx) in (-r..=r).enumerate() {
            if dx.abs() <= 1 && dy.abs() <= 1 {
                continue;
            }
            let xx = usize::try_from(x + dx).ok()?;
            let px = |row: &[u8], k: usize| row.get(k).map(|&v| i64::from(v));
            let gx = 3 * (px(up, xx + 1)? - px(up, xx - 1)?)
                + 10 * (px(mid, xx + 1)? - px(mid, xx - 1)?)
                + 3 * (px(down, xx + 1)? - px(down, xx - 1)?);
            let gy = 3 * (px(down, xx - 1)? - px(up, xx - 1)?)
                + 10 * (px(down, xx)? - px(up, xx)?)
                + 3 * (px(down, xx + 1)? - px(up, xx + 1)?);
            if let Some(g) = grads.get_mut(j).and_then(|row| row.get_mut(i)) {
                *g = (gx, gy);
            }
            let (gxx, gxy, gyy) = (gx * gx, gx * gy, gy * gy);
            a += gxx;
            b += gxy;
            c += gyy;
            bx += gxx * dx + gxy * dy;
            by += gxy * dx + gyy * dy;
        }
    }
    // |a|, |c| < 2^30, |bx|, |by| < 2^32: the products fit i128.
    let det = i128::from(a) * i128::from(c) - i128::from(b) * i128::from(b);
    if det <= 0 {
        return None;
    }
    let nx = (i128::from(c) * i128::from(bx) - i128::from(b) * i128::from(by)) << 16;
    let ny = (i128::from(a) * i128::from(by) - i128::from(b) * i128::from(bx)) << 16;
    let (ox, oy) = (nx / det, ny / det);
    let lim = (r + 1) << 16;
    if ox.abs() > i128::from(lim) || oy.abs() > i128::from(lim) {
        return None;
    }
    // The lines' spread: sum (g . (q - p))^2 against spread^2 sum |g|^2 (Q16 distances).
    let mut res = 0i128;
    for (j, dy) in (-r..=r).enumerate() {
        for (i, dx) in (-r..=r).enumerate() {
            let &(gx, gy) = grads.get(j).and_then(|row| row.get(i))?;
            let d = i128::from(gx) * (ox - i128::from(dx << 16))
                + i128::from(gy) * (oy - i128::from(dy << 16));
            res += d * d;
        }
    }
    let spread = i128::from((GRADIENT_LINES_MAX_SPREAD_PX * 65_536.0) as i64);
    if res > spread * spread * i128::from(a + c) {
        return None;
    }
    Some((i64::try_from(ox).ok()?, i64::try_from(oy).ok()?))
}

impl Default for RepurifyConfig {
    fn default() -> Self {
        Self {
            window: 11,
            half_window: 2,
            refine: Refine::Parabola,
        }
    }
}

impl RepurifyConfig {
    /// Checks both fields against their documented ranges.
    pub fn validate(&self) -> Result<(), Error> {
        if self.window == 0 || self.window.is_multiple_of(2) || self.window > MAX_REPURIFY_WINDOW {
            return Err(Error::BadParameter(
                "repurify.window must be odd and in 1..=21",
            ));
        }
        if self.half_window == 0 || self.half_window > MAX_SHI_TOMASI_HALF_WINDOW {
            return Err(Error::BadParameter("repurify.half_window must be in 1..=7"));
        }
        Ok(())
    }
}

/// A re-purified corner: its pixel and response.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Repurified {
    /// The pixel with the highest response (integer coordinates), moved by the sub-pixel
    /// refinement when it is enabled.
    pub position: Point2,
    /// Its Shi-Tomasi response (grey levels squared, times 4, summed over the window).
    pub response: u32,
}

/// Rounds a Q16 coordinate to the nearest pixel (half up).
fn round_q16(v: I16F16) -> i64 {
    (i64::from(v.to_bits()) + 32_768) >> 16
}

/// The pixel of highest Shi-Tomasi response in the `cfg.window` square centred on the pixel
/// nearest `p` (see the module documentation). Candidates whose response window does not fit
/// in the image are skipped; `None` when none fits or `cfg` is out of range.
pub fn repurify(img: &ImageView<'_>, p: Point2, cfg: &RepurifyConfig) -> Option<Repurified> {
    cfg.validate().ok()?;
    let n = i64::try_from(cfg.window).ok()?;
    let h = i64::try_from(cfg.half_window).ok()?;
    let r = n / 2;
    if cfg.refine == Refine::GradientLines {
        let (px, py) = (i64::from(p.x.to_bits()), i64::from(p.y.to_bits()));
        let (qx, qy) = gradient_lines_iterated(img, px, py, r.max(1))?;
        let position = Point2::new(
            I16F16::from_bits(i32::try_from(qx).ok()?),
            I16F16::from_bits(i32::try_from(qy).ok()?),
        );
        let (wx, wy) = (
            usize::try_from(round_q16(position.x)).ok()?,
            usize::try_from(round_q16(position.y)).ok()?,
        );
        let response = min_eigenvalue(img, wx, wy, cfg.half_window)?;
        return Some(Repurified { position, response });
    }
    let (cx, cy) = (round_q16(p.x), round_q16(p.y));
    let (w, hh) = (
        i64::try_from(img.width()).ok()?,
        i64::try_from(img.height()).ok()?,
    );
    // Candidate pixels whose response window and its gradient neighbours fit: h + 1 from the
    // border.
    let lo_x = (cx - r).max(h + 1);
    let hi_x = (cx + r).min(w - h - 2);
    let lo_y = (cy - r).max(h + 1);
    let hi_y = (cy + r).min(hh - h - 2);
    if lo_x > hi_x || lo_y > hi_y {
        return None;
    }
    // The area of gradient products: candidates +- h.
    let (ax0, ay0) = (lo_x - h, lo_y - h);
    let aw = usize::try_from(hi_x + h - ax0 + 1).ok()?;
    let ah = usize::try_from(hi_y + h - ay0 + 1).ok()?;
    if aw > MAX_AREA || ah > MAX_AREA {
        return None;
    }
    let stride = aw + 1;
    let mut saa = [0i32; TABLE];
    let mut sab = [0i32; TABLE];
    let mut sbb = [0i32; TABLE];
    let ax0u = usize::try_from(ax0).ok()?;
    let ay0u = usize::try_from(ay0).ok()?;
    for j in 0..ah {
        let y = ay0u + j;
        let up = img.row(y - 1)?.get(ax0u..ax0u + aw)?;
        let mid = img.row(y)?.get(ax0u - 1..ax0u + aw + 1)?;
        let down = img.row(y + 1)?.get(ax0u..ax0u + aw)?;
        let (mut ra, mut rb, mut rc) = (0i32, 0i32, 0i32);
        let base = (j + 1) * stride;
        for (i, ((&u, &d), lr)) in up.iter().zip(down).zip(mid.windows(3)).enumerate() {
            let gx = i32::from(lr[2]) - i32::from(lr[0]);
            let gy = i32::from(d) - i32::from(u);
            ra += gx * gx;
            rb += gx * gy;
            rc += gy * gy;
            let k = base + i + 1;
            // k - stride >= 1: rows of the table start at 0.
            *saa.get_mut(k)? = saa.get(k - stride)? + ra;
            *sab.get_mut(k)? = sab.get(k - stride)? + rb;
            *sbb.get_mut(k)? = sbb.get(k - stride)? + rc;
        }
    }
    // Sum over table cells [x0, x1) x [y0, y1) (area coordinates, +1 for the zero border).
    let side = usize::try_from(2 * h + 1).ok()?;
    let sum = |t: &[i32; TABLE], x0: usize, y0: usize| -> Option<i32> {
        let (x1, y1) = (x0 + side, y0 + side);
        Some(
            t.get(y1 * stride + x1)? - t.get(y0 * stride + x1)? - t.get(y1 * stride + x0)?
                + t.get(y0 * stride + x0)?,
        )
    };
    let mut best: Option<(u32, i64, i64, i64)> = None; // (response, -dist2, y, x)
    let mut responses = [0u32; MAX_REPURIFY_WINDOW * MAX_REPURIFY_WINDOW];
    let cols = usize::try_from(hi_x - lo_x + 1).ok()?;
    for y in lo_y..=hi_y {
        for x in lo_x..=hi_x {
            // The window of (x, y) starts at area column x - h - ax0 = x - lo_x.
            let (i0, j0) = (
                usize::try_from(x - lo_x).ok()?,
                usize::try_from(y - lo_y).ok()?,
            );
            let a = sum(&saa, i0, j0)?;
            let b = sum(&sab, i0, j0)?;
            let c = sum(&sbb, i0, j0)?;
            let resp = min_eigenvalue_of(a, b, c);
            if let Some(r) = responses.get_mut(j0 * cols + i0) {
                *r = resp;
            }
            let d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
            let better = match best {
                None => true,
                Some((br, bd, _, _)) => resp > br || (resp == br && -d2 > bd),
            };
            if better {
                best = Some((resp, -d2, y, x));
            }
        }
    }
    let (response, _, y, x) = best?;
    let resp_at = |xx: i64, yy: i64| -> Option<i64> {
        if xx < lo_x || xx > hi_x || yy < lo_y || yy > hi_y {
            return None;
        }
        let i = usize::try_from(xx - lo_x).ok()?;
        let j = usize::try_from(yy - lo_y).ok()?;
        responses.get(j * cols + i).map(|&r| i64::from(r))
    };
    let r0 = i64::from(response);
    // Parabola vertex offset in Q16, within +-0.5 px.
    let vertex = |lo: Option<i64>, hi: Option<i64>| -> i64 {
        let (Some(l), Some(h)) = (lo, hi) else {
            return 0;
        };
        let den = 2 * (l + h - 2 * r0);
        if den >= 0 {
            return 0;
        }
        (((l - h) << 16) / den).clamp(-32_768, 32_768)
    };
    let parabola = || {
        (
            vertex(resp_at(x - 1, y), resp_at(x + 1, y)),
            vertex(resp_at(x, y - 1), resp_at(x, y + 1)),
        )
    };
    let (ox, oy) = match cfg.refine {
        Refine::Whole => (0, 0),
        Refine::Parabola => parabola(),
        // Handled above, from the prediction.
        Refine::GradientLines => (0, 0),
    };
    let fx = I16F16::from_bits(i32::try_from((x << 16).checked_add(ox)?).ok()?);
    let fy = I16F16::from_bits(i32::try_from((y << 16).checked_add(oy)?).ok()?);
    Some(Repurified {
        position: Point2::new(fx, fy),
        response,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dark image with a bright rectangle whose top-left corner is at `(cx, cy)`, plus a
    /// faint deterministic texture.
    fn corner_image(w: usize, h: usize, cx: usize, cy: usize) -> Vec<u8> {
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let t = ((x * 7 + y * 13) % 5) as u8;
                if x >= cx && y >= cy && x < cx + 20 && y < cy + 20 {
                    180 + t
                } else {
                    40 + t
                }
            })
            .collect()
    }

    /// Against a brute-force scan of `min_eigenvalue` over the window.
    #[test]
    fn matches_brute_force() {
        let (w, h) = (64, 48);
        let img = corner_image(w, h, 30, 20);
        let v = ImageView::packed(&img, w, h).unwrap();
        for &(px, py) in &[(27.3f32, 18.6f32), (33.0, 23.0), (5.0, 5.0), (60.0, 44.0)] {
            for half in 1..=3 {
                let cfg = RepurifyConfig {
                    window: 11,
                    half_window: half,
                    refine: Refine::Whole,
                };
                let got = repurify(&v, Point2::from_f32(px, py), &cfg);
                let (cx, cy) = ((px + 0.5).floor() as i64, (py + 0.5).floor() as i64);
                let mut best: Option<(u32, i64, i64, i64)> = None;
                for y in cy - 5..=cy + 5 {
                    for x in cx - 5..=cx + 5 {
                        if x < 0 || y < 0 {
                            continue;
                        }
                        let Some(r) = min_eigenvalue(&v, x as usize, y as usize, half) else {
                            continue;
                        };
                        let d2 = (x - cx).pow(2) + (y - cy).pow(2);
                        if best.is_none_or(|(br, bd, _, _)| r > br || (r == br && -d2 > bd)) {
                            best = Some((r, -d2, y, x));
                        }
                    }
                }
                let want = best.map(|(r, _, y, x)| (x as f32, y as f32, r));
                let got = got.map(|g| {
                    let [x, y] = g.position.to_f32();
                    (x, y, g.response)
                });
                assert_eq!(got, want, "point ({px}, {py}) half {half}");
            }
        }
    }

    /// A prediction anywhere within 5 px of the corner snaps to the same pixel, next to it.
    #[test]
    fn predictions_near_a_corner_snap_to_it() {
        let (w, h) = (64, 48);
        let img = corner_image(w, h, 30, 20);
        let v = ImageView::packed(&img, w, h).unwrap();
        let cfg = RepurifyConfig::default();
        let snap = repurify(&v, Point2::from_f32(30.0, 20.0), &cfg).unwrap();
        let [sx, sy] = snap.position.to_f32();
        // The geometric corner is between pixels 29 and 30; the response peaks just inside.
        assert!(
            (sx - 29.5).abs() <= 2.0 && (sy - 19.5).abs() <= 2.0,
            "{sx} {sy}"
        );
        for dy in -3..=3 {
            for dx in -3..=3 {
                let p = Point2::from_f32(sx + dx as f32 * 0.9, sy + dy as f32 * 0.9);
                let got = repurify(&v, p, &cfg).unwrap();
                assert_eq!(got.position, snap.position, "offset {dx} {dy}");
            }
        }
        // A window of 1 keeps the rounded prediction.
        let one = RepurifyConfig {
            window: 1,
            half_window: 2,
            refine: Refine::Parabola,
        };
        let got = repurify(&v, Point2::from_f32(40.4, 30.6), &one).unwrap();
        assert_eq!(got.position.to_f32(), [40.0, 31.0]);
    }

    /// An X-junction of a rotated checker at a sub-pixel position, rendered with 8x8
    /// supersampling: the gradient-line refinement finds it within a quarter pixel (the
    /// response maximum alone is more than a pixel off), wherever the prediction starts in the
    /// window.
    #[test]
    fn gradient_lines_find_a_subpixel_junction() {
        let (w, h) = (48, 40);
        for &(jx, jy, angle) in &[
            (20.3f32, 17.8f32, 0.3f32),
            (24.71, 19.12, -0.7),
            (22.5, 20.5, 1.1),
        ] {
            let (s, c) = angle.sin_cos();
            let img: Vec<u8> = (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f32, (i / w) as f32);
                    let mut acc = 0.0f32;
                    for k in 0..64 {
                        let (sx, sy) = (
                            x - 0.4375 + 0.125 * (k % 8) as f32,
                            y - 0.4375 + 0.125 * (k / 8) as f32,
                        );
                        let (u, v) = (
                            c * (sx - jx) + s * (sy - jy),
                            -s * (sx - jx) + c * (sy - jy),
                        );
                        // Four quadrants of different levels, as on the block's faces.
                        acc += match (u >= 0.0, v >= 0.0) {
                            (true, true) => 200.0,
                            (false, true) => 60.0,
                            (true, false) => 110.0,
                            (false, false) => 170.0,
                        };
                    }
                    (acc / 64.0).round() as u8
                })
                .collect();
            let v = ImageView::packed(&img, w, h).unwrap();
            for &(px, py) in &[(jx, jy), (jx + 3.0, jy - 2.0), (jx - 2.5, jy + 3.5)] {
                let cfg = RepurifyConfig {
                    refine: Refine::GradientLines,
                    ..RepurifyConfig::default()
                };
                let got = repurify(&v, Point2::from_f32(px, py), &cfg).unwrap();
                let [gx, gy] = got.position.to_f32();
                assert!(
                    (gx - jx).abs() < 0.25 && (gy - jy).abs() < 0.25,
                    "junction ({jx}, {jy}) from ({px}, {py}): ({gx}, {gy})"
                );
            }
        }
    }

    #[test]
    fn out_of_image_and_bad_config() {
        let img = vec![0u8; 32 * 32];
        let v = ImageView::packed(&img, 32, 32).unwrap();
        let far = Point2::from_f32(-100.0, 10.0);
        assert_eq!(repurify(&v, far, &RepurifyConfig::default()), None);
        let even = RepurifyConfig {
            window: 10,
            ..RepurifyConfig::default()
        };
        assert!(even.validate().is_err());
        assert_eq!(repurify(&v, Point2::from_f32(16.0, 16.0), &even), None);
        let big = RepurifyConfig {
            half_window: 8,
            ..RepurifyConfig::default()
        };
        assert!(big.validate().is_err());
    }
}
