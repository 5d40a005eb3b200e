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
use crate::features::shi_tomasi::min_eigenvalue_of;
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
    /// Refine the maximum to a fraction of a pixel: on each axis, the vertex of the parabola
    /// through the responses at the maximum and its two neighbours (when both are in the
    /// window), at most half a pixel away. Default true: a whole-pixel maximum is up to half a
    /// pixel from the structure's true position on each axis.
    pub subpixel: bool,
}

impl Default for RepurifyConfig {
    fn default() -> Self {
        Self {
            window: 11,
            half_window: 2,
            subpixel: true,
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
    let (ox, oy) = if cfg.subpixel {
        (
            vertex(resp_at(x - 1, y), resp_at(x + 1, y)),
            vertex(resp_at(x, y - 1), resp_at(x, y + 1)),
        )
    } else {
        (0, 0)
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
    use crate::features::shi_tomasi::min_eigenvalue;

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
                    subpixel: false,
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
            subpixel: true,
        };
        let got = repurify(&v, Point2::from_f32(40.4, 30.6), &one).unwrap();
        assert_eq!(got.position.to_f32(), [40.0, 31.0]);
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
