//! Shi-Tomasi corners inside an object's box, capped and spread.
//!
//! The box (with its margin) is searched on the finest pyramid level at which it is at most
//! [`MAX_DETECT_SIDE`] pixels a side, so that a large box costs no more than a small one.
//! Every pixel of the box gets the Shi-Tomasi response
//! ([`crate::features::shi_tomasi::min_eigenvalue`]); local maxima of a 3x3 neighbourhood
//! (kept in three rolling rows) go into a [`CandidateBuffer`], which keeps the strongest. The
//! candidates below `quality` times the strongest are dropped (OpenCV's `qualityLevel`); the
//! rest are spread over a grid of about `max_corners` cells
//! ([`CandidateBuffer::spread`]) and taken in that order. A corner found on a coarser level is
//! re-purified on level 0 ([`super::repurify`]). A corner is kept only when it is the
//! response's maximum of its own re-purification window (so that re-purification leaves it
//! where it is in the next frame), and when it is at least `min_distance_px` from every corner
//! kept before and from the `existing` ones (replenishment adds corners without duplicating).

use fixed::types::I16F16;

use crate::config::MAX_PYRAMID_LEVELS;
use crate::features::grid::{Candidate, CandidateBuffer};
use crate::features::shi_tomasi::min_eigenvalue_of;
use crate::geometry::Point2;
use crate::image::{FrameAccess, ImageView, Pyramid};
use crate::object::detector::PixelRect;
use crate::object::repurify::{repurify, Refine, RepurifyConfig};
use crate::Error;

/// Largest side, pixels of its level, of the area searched for corners (it bounds the rows
/// of responses kept for the non-maximum suppression).
pub const MAX_DETECT_SIDE: usize = 320;

/// Largest Shi-Tomasi half-window of corner detection ([`CornerConfig::half_window`]).
pub const MAX_CORNER_HALF_WINDOW: usize = 3;

/// Rows of gradient products kept: one response window.
const RING: usize = 2 * MAX_CORNER_HALF_WINDOW + 1;
/// Columns of gradient products of a row: the area and the window each side.
const SPAN: usize = MAX_DETECT_SIDE + 2 * MAX_CORNER_HALF_WINDOW;

/// The scratch of corner detection (about 30 KB): the gradient products of one response
/// window of rows, their column sums and three rows of responses. Responses cost a constant
/// number of operations a pixel: each new row's products are added to the column sums and
/// the oldest row's taken away, then a window slides along the column sums.
#[derive(Debug)]
pub struct CornerScratch {
    products: [[[i32; 3]; SPAN]; RING],
    columns: [[i32; 3]; SPAN],
    rows: [[u32; MAX_DETECT_SIDE]; 3],
    /// First image column of the products.
    x_first: usize,
    /// Responses a row.
    width: usize,
    /// Half-window.
    half: usize,
    /// Next image row of products to add.
    next_y: usize,
    /// Rows of responses produced so far.
    produced: usize,
}

impl Default for CornerScratch {
    fn default() -> Self {
        Self::new()
    }
}

impl CornerScratch {
    /// Empty scratch (usable in a `static`).
    pub const fn new() -> Self {
        Self {
            products: [[[0; 3]; SPAN]; RING],
            columns: [[0; 3]; SPAN],
            rows: [[0; MAX_DETECT_SIDE]; 3],
            x_first: 0,
            width: 0,
            half: 0,
            next_y: 0,
            produced: 0,
        }
    }

    /// Gradient products of image row `y` into ring slot `slot` (columns `x_first..` for
    /// `width + 2h`), added to the column sums after the slot's old row is taken away.
    fn load_row(&mut self, img: &ImageView<'_>, y: usize, slot: usize) {
        let span = self.width + 2 * self.half;
        let x0 = self.x_first;
        let Some(ring) = self.products.get_mut(slot) else {
            return;
        };
        let rows = (
            y.checked_sub(1).and_then(|yy| img.row(yy)),
            img.row(y),
            img.row(y + 1),
        );
        let (Some(up), Some(mid), Some(down)) = rows else {
            return;
        };
        let (Some(up), Some(mid), Some(down)) = (
            up.get(x0..x0 + span),
            x0.checked_sub(1).and_then(|a| mid.get(a..x0 + span + 1)),
            down.get(x0..x0 + span),
        ) else {
            return;
        };
        for ((((p, col), &u), &d), lr) in ring
            .iter_mut()
            .zip(self.columns.iter_mut())
            .zip(up)
            .zip(down)
            .zip(mid.windows(3))
        {
            let gx = i32::from(lr[2]) - i32::from(lr[0]);
            let gy = i32::from(d) - i32::from(u);
            let new = [gx * gx, gx * gy, gy * gy];
            for ((c, o), n) in col.iter_mut().zip(p.iter()).zip(new) {
                *c += n - *o;
            }
            *p = new;
        }
    }

    /// Prepares responses of `width` pixels from column `x0` of `img`, first row `y0`, with
    /// half-window `h` (the caller keeps `h + 1` pixels of image around them).
    fn begin(&mut self, img: &ImageView<'_>, x0: usize, width: usize, y0: usize, h: usize) {
        self.half = h.min(MAX_CORNER_HALF_WINDOW);
        self.width = width.min(MAX_DETECT_SIDE);
        self.x_first = x0.saturating_sub(self.half);
        self.produced = 0;
        for r in self.products.iter_mut() {
            r.fill([0; 3]);
        }
        self.columns.fill([0; 3]);
        // Rows y0 - h .. y0 + h - 1: the window of row y0 but its last row.
        let first = y0.saturating_sub(self.half);
        for (k, y) in (first..y0 + self.half).enumerate() {
            self.load_row(img, y, k % (2 * self.half + 1));
        }
        self.next_y = y0 + self.half;
    }

    /// The next row of responses into `rows[out]`.
    fn next_row(&mut self, img: &ImageView<'_>, out: usize) {
        let side = 2 * self.half + 1;
        let y = self.next_y;
        // Row y takes the slot of the row leaving the window (begin() filled slots
        // 0..2h - 1).
        let slot = (self.produced + 2 * self.half) % side;
        self.load_row(img, y, slot);
        self.next_y += 1;
        self.produced += 1;
        let width = self.width;
        let Some(row) = self.rows.get_mut(out) else {
            return;
        };
        // Slide a window of `side` column sums.
        let (mut a, mut b, mut c) = (0i32, 0i32, 0i32);
        for col in self.columns.iter().take(side - 1) {
            a += col[0];
            b += col[1];
            c += col[2];
        }
        let entering = self.columns.iter().skip(side - 1);
        let leaving = self.columns.iter();
        for ((r, e), l) in row.iter_mut().take(width).zip(entering).zip(leaving) {
            a += e[0];
            b += e[1];
            c += e[2];
            // lambda_min <= min(a, c): skip the square root where it cannot matter.
            *r = if a.min(c) <= 0 {
                0
            } else {
                min_eigenvalue_of(a, b, c)
            };
            a -= l[0];
            b -= l[1];
            c -= l[2];
        }
    }
}

/// Corner detection parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct CornerConfig {
    /// Most corners an object keeps. Default 50 (at most the tracker's capacity).
    pub max_corners: usize,
    /// Shi-Tomasi window half-size, pixels (`2h + 1` square), `1..=MAX_CORNER_HALF_WINDOW`
    /// (3). Default 2 (5x5).
    pub half_window: usize,
    /// Candidates weaker than this fraction of the strongest are dropped. Default 0.01
    /// (OpenCV's `goodFeaturesToTrack` `qualityLevel`); in `[0, 1]`.
    pub quality: f32,
    /// Smallest distance between two corners, level-0 pixels. Default 5.
    pub min_distance_px: f32,
    /// Smallest response accepted at all (grey levels squared, times 4, summed over the
    /// window), so that a flat box yields no corners. Default 2000.
    pub min_response: u32,
}

impl Default for CornerConfig {
    fn default() -> Self {
        Self {
            max_corners: 50,
            half_window: 2,
            quality: 0.01,
            min_distance_px: 5.0,
            min_response: 2000,
        }
    }
}

impl CornerConfig {
    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<(), Error> {
        if self.half_window == 0 || self.half_window > crate::config::MAX_SHI_TOMASI_HALF_WINDOW {
            return Err(Error::BadParameter("corners.half_window must be in 1..=7"));
        }
        if !(self.quality >= 0.0 && self.quality <= 1.0) {
            return Err(Error::BadParameter("corners.quality must be in [0, 1]"));
        }
        if !(self.min_distance_px >= 0.0) || !self.min_distance_px.is_finite() {
            return Err(Error::BadParameter("corners.min_distance_px must be >= 0"));
        }
        Ok(())
    }
}

/// The level on which an area of `w x h` level-0 pixels is at most [`MAX_DETECT_SIDE`] a
/// side (the coarsest level when none is).
fn detection_level<F: FrameAccess>(pyr: &Pyramid<'_, F>, w: usize, h: usize) -> usize {
    let side = w.max(h);
    let mut level = 0;
    for l in 0..pyr.levels() {
        level = l;
        let (Some(lw), Some(l0)) = (pyr.level_size(l), pyr.level_size(0)) else {
            break;
        };
        // side * lw / l0: the area's side on level l.
        let on_level = side.saturating_mul(lw.0) / l0.0.max(1);
        if on_level <= MAX_DETECT_SIDE {
            break;
        }
    }
    level
}

/// Finds up to `max` corners in `region` (level-0 pixels) of `pyr` and appends them to
/// `out` (see the module documentation), using `candidates` as scratch. Returns how many were
/// appended. `existing` are corners already tracked, which new ones keep `min_distance_px`
/// from. `repurify_cfg` is the re-purification of the tracker. `junctions` gets one flag a
/// corner appended: whether it is a junction of [`Refine::GradientLines`] (with that
/// refinement, the junctions are taken first; a corner that is none is placed by the
/// response's parabola, and is tracked that way).
#[allow(clippy::too_many_arguments)]
pub fn detect_corners<F: FrameAccess, const C: usize, const N: usize>(
    pyr: &Pyramid<'_, F>,
    region: PixelRect,
    cfg: &CornerConfig,
    repurify_cfg: &RepurifyConfig,
    max: usize,
    existing: &[Point2],
    candidates: &mut CandidateBuffer<C>,
    scratch: &mut CornerScratch,
    out: &mut heapless::Vec<Point2, N>,
    junctions: &mut heapless::Vec<bool, N>,
) -> Result<usize, Error> {
    cfg.validate()?;
    repurify_cfg.validate()?;
    candidates.clear();
    let Some(base) = pyr.level(0) else {
        return Ok(0);
    };
    if region.x1 > base.width() || region.y1 > base.height() || region.width() == 0 {
        return Err(Error::BadParameter(
            "detect_corners: region outside the image",
        ));
    }
    let level = detection_level(pyr, region.width(), region.height());
    let Some(img) = pyr.level(level) else {
        return Ok(0);
    };
    let level_u8 = u8::try_from(level).unwrap_or(u8::MAX);
    // The region on the level: corners of the level-0 rectangle mapped, then clamped.
    let to_level = |x: usize, y: usize| -> (usize, usize) {
        let px = I16F16::checked_from_num(x).unwrap_or(I16F16::MAX);
        let py = I16F16::checked_from_num(y).unwrap_or(I16F16::MAX);
        pyr.level_pixel(level, px, py).unwrap_or((0, 0))
    };
    let (lx0, ly0) = to_level(region.x0, region.y0);
    let (lx1, ly1) = to_level(region.x1, region.y1);
    let hw = cfg.half_window;
    // Responses need h + 1 pixels of image around them.
    let x0 = lx0.max(hw + 1);
    let y0 = ly0.max(hw + 1);
    let x1 = lx1.min(img.width().saturating_sub(hw + 1));
    let y1 = ly1.min(img.height().saturating_sub(hw + 1));
    if x0 + 2 >= x1 || y0 + 2 >= y1 {
        return Ok(0);
    }
    let width = (x1 - x0).min(MAX_DETECT_SIDE);
    scratch.begin(&img, x0, width, y0, hw);
    scratch.next_row(&img, 0);
    scratch.next_row(&img, 1);
    let mut top = 0u32;
    for y in y0 + 1..y1 - 1 {
        let k = y - y0;
        scratch.next_row(&img, (k + 1) % 3);
        let (ia, ib, ic) = ((k + 2) % 3, k % 3, (k + 1) % 3);
        let rows = &scratch.rows;
        let (Some(up), Some(mid), Some(down)) = (rows.get(ia), rows.get(ib), rows.get(ic)) else {
            break;
        };
        let (up, mid, down) = (
            up.get(..width).unwrap_or(&[]),
            mid.get(..width).unwrap_or(&[]),
            down.get(..width).unwrap_or(&[]),
        );
        for (i, ((u, m), d)) in up
            .windows(3)
            .zip(mid.windows(3))
            .zip(down.windows(3))
            .enumerate()
        {
            let v = m[1];
            if v < cfg.min_response {
                continue;
            }
            // Strictly greater than the earlier neighbours, at least the later ones, so that
            // a plateau yields one corner.
            let earlier = [u[0], u[1], u[2], m[0]];
            let later = [m[2], d[0], d[1], d[2]];
            if earlier.iter().all(|&e| v > e) && later.iter().all(|&l| v >= l) {
                top = top.max(v);
                let (Ok(cx), Ok(cy)) = (u16::try_from(x0 + i + 1), u16::try_from(y)) else {
                    continue;
                };
                candidates.push(Candidate::new(cx, cy, level_u8, 0, v));
            }
        }
    }
    // The quality floor; the fraction's rounding is immaterial.
    let floor = (top as f32 * cfg.quality) as u32;
    // About max cells over the area.
    let area = width * (y1 - y0);
    let cell = (area / max.max(1)).isqrt().max(4);
    let mut sizes = [(0usize, 0usize); MAX_PYRAMID_LEVELS];
    for (l, s) in sizes.iter_mut().enumerate() {
        *s = pyr.level_size(l).unwrap_or((0, 0));
    }
    candidates.spread(cell, &sizes, C);
    let min_d2 = cfg.min_distance_px * cfg.min_distance_px;
    let base_len = out.len();
    let mut added = 0;
    // With the junction refinement, the corners that are junctions first, then (when room is
    // left) the others, placed by the response's parabola.
    let passes = if repurify_cfg.refine == Refine::GradientLines {
        2
    } else {
        1
    };
    let fallback = RepurifyConfig {
        refine: Refine::Parabola,
        ..*repurify_cfg
    };
    for pass in 0..passes {
        for c in candidates.as_slice() {
            if added >= max || out.is_full() {
                break;
            }
            if c.rank < floor {
                continue;
            }
            let (px, py) = pyr.to_level0(level, usize::from(c.x), usize::from(c.y));
            let p = Point2::new(px, py);
            // Re-purified on level 0: the corner must be its own window's maximum there.
            let whole = RepurifyConfig {
                refine: Refine::Whole,
                ..*repurify_cfg
            };
            let Some(snap) = repurify(&base, p, &whole) else {
                continue;
            };
            let q = snap.position;
            if level == 0 && q != p {
                continue;
            }
            if let Some(again) = repurify(&base, q, &whole) {
                if again.position != q {
                    continue;
                }
            }
            if snap.response < cfg.min_response {
                continue;
            }
            // Where re-purification will put it (with its sub-pixel refinement).
            let placed = repurify(&base, q, repurify_cfg).map(|r| r.position);
            let (q, junction) = match (pass, placed) {
                (0, Some(q)) => (q, repurify_cfg.refine == Refine::GradientLines),
                (0, None) | (_, Some(_)) => continue,
                (_, None) => match repurify(&base, q, &fallback) {
                    Some(r) => (r.position, false),
                    None => continue,
                },
            };
            let close = |e: &Point2| e.distance_sq(&q) < min_d2;
            let kept = out.get(base_len..).unwrap_or(&[]);
            if existing.iter().any(close) || kept.iter().any(close) {
                continue;
            }
            if out.push(q).is_err() || junctions.push(junction).is_err() {
                break;
            }
            added += 1;
        }
    }
    Ok(added)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::PyramidConfig;
    use crate::image::ImageView;
    use crate::object::detector::ObjectBox;

    /// Dark background with bright 6x6 squares on a 16-pixel lattice inside `[40, 200) x
    /// [30, 150)`: the squares' corners are the image's only corners.
    fn squares(w: usize, h: usize) -> Vec<u8> {
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let inside = (40..200).contains(&x) && (30..150).contains(&y);
                if inside && (x - 40) % 16 < 6 && (y - 30) % 16 < 6 {
                    200
                } else {
                    30
                }
            })
            .collect()
    }

    #[test]
    fn corners_are_inside_spread_and_apart() {
        let (w, h) = (240, 180);
        let img = squares(w, h);
        let v = ImageView::packed(&img, w, h).unwrap();
        let mut storage =
            vec![0u8; Pyramid::<crate::Copied>::storage_bytes(w, h, &PyramidConfig::default())];
        let pyr = Pyramid::build(&v, &PyramidConfig::default(), &mut storage).unwrap();
        let region = ObjectBox::new(60.0, 50.0, 100.0, 80.0)
            .pixels_inside(w, h)
            .unwrap();
        let mut cand = CandidateBuffer::<512>::new();
        let mut out = heapless::Vec::<Point2, 64>::new();
        let cfg = CornerConfig::default();
        let n = detect_corners(
            &pyr,
            region,
            &cfg,
            &RepurifyConfig::default(),
            30,
            &[],
            &mut cand,
            &mut CornerScratch::new(),
            &mut out,
            &mut heapless::Vec::new(),
        )
        .unwrap();
        assert_eq!(n, out.len());
        assert!(n >= 20, "found {n}");
        for (i, p) in out.iter().enumerate() {
            let [x, y] = p.to_f32();
            assert!(
                (60.0..160.0).contains(&x) && (50.0..130.0).contains(&y),
                "{x} {y}"
            );
            // Every corner is next to a square corner: x - 40 mod 16 near 0 or 6.
            let near = |v: f32, o: f32| {
                let m = (v - o).rem_euclid(16.0);
                m <= 1.5 || (m - 5.5).abs() <= 1.5 || m >= 14.5
            };
            assert!(
                near(x, 40.0) && near(y, 30.0),
                "({x}, {y}) is no square corner"
            );
            for q in &out[..i] {
                assert!(p.distance_sq(q) >= 25.0);
            }
        }
        // Spread: both halves of the box have corners.
        let left = out.iter().filter(|p| p.to_f32()[0] < 110.0).count();
        assert!(
            left >= n / 4 && n - left >= n / 4,
            "{left} of {n} on the left"
        );
        // Replenishment keeps away from the existing corners.
        let existing: Vec<Point2> = out.iter().copied().collect();
        let mut more = heapless::Vec::<Point2, 64>::new();
        detect_corners(
            &pyr,
            region,
            &cfg,
            &RepurifyConfig::default(),
            30,
            &existing,
            &mut cand,
            &mut CornerScratch::new(),
            &mut more,
            &mut heapless::Vec::new(),
        )
        .unwrap();
        for p in &more {
            assert!(existing.iter().all(|e| e.distance_sq(p) >= 25.0));
        }
    }

    /// Against `shi_tomasi::min_eigenvalue` at every pixel (brute force).
    #[test]
    fn sliding_responses_match_brute_force() {
        let (w, h) = (90, 60);
        let img: Vec<u8> = (0..w * h)
            .map(|i| ((i * 7919 + (i / w) * 31) % 251) as u8)
            .collect();
        let v = ImageView::packed(&img, w, h).unwrap();
        for half in 1..=3 {
            let mut s = Box::new(CornerScratch::new());
            let (x0, y0, width) = (half + 3, half + 2, 70);
            s.begin(&v, x0, width, y0, half);
            for k in 0..40 {
                s.next_row(&v, k % 3);
                for i in 0..width {
                    let want =
                        crate::features::shi_tomasi::min_eigenvalue(&v, x0 + i, y0 + k, half);
                    assert_eq!(
                        Some(s.rows[k % 3][i]),
                        want,
                        "half {half} ({}, {})",
                        x0 + i,
                        y0 + k
                    );
                }
            }
        }
    }

    #[test]
    fn a_flat_box_has_no_corners() {
        let (w, h) = (120, 90);
        let img = vec![90u8; w * h];
        let v = ImageView::packed(&img, w, h).unwrap();
        let mut storage =
            vec![0u8; Pyramid::<crate::Copied>::storage_bytes(w, h, &PyramidConfig::default())];
        let pyr = Pyramid::build(&v, &PyramidConfig::default(), &mut storage).unwrap();
        let region = PixelRect {
            x0: 10,
            y0: 10,
            x1: 100,
            y1: 80,
        };
        let mut cand = CandidateBuffer::<64>::new();
        let mut out = heapless::Vec::<Point2, 8>::new();
        let n = detect_corners(
            &pyr,
            region,
            &CornerConfig::default(),
            &RepurifyConfig::default(),
            8,
            &[],
            &mut cand,
            &mut CornerScratch::new(),
            &mut out,
            &mut heapless::Vec::new(),
        )
        .unwrap();
        assert_eq!(n, 0);
        let outside = PixelRect {
            x0: 10,
            y0: 10,
            x1: 200,
            y1: 80,
        };
        assert!(detect_corners(
            &pyr,
            outside,
            &CornerConfig::default(),
            &RepurifyConfig::default(),
            8,
            &[],
            &mut cand,
            &mut CornerScratch::new(),
            &mut out,
            &mut heapless::Vec::new(),
        )
        .is_err());
    }
}
