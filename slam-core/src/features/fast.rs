//! Integer FAST-9 corners (Rosten and Drummond), with OpenCV's score and 3x3 non-maximum
//! suppression.
//!
//! A pixel `p` is a corner at threshold `t` when 9 contiguous pixels of the 16-pixel circle of
//! radius 3 are all brighter than `p + t` or all darker than `p - t` (strict comparisons, as in
//! OpenCV). Its score is the largest threshold at which it is still a corner: the largest, over
//! the 16 arcs of 9 and both signs, of the smallest absolute difference on the arc, minus one
//! (OpenCV's `cornerScore<16>`). With suppression, a corner is kept only when its score is
//! strictly greater than the scores of its 8 neighbours (0 for non-corners), as in OpenCV.
//!
//! Corners are searched in `[border, width - border) x [border, height - border)`, with
//! `border >= 3`.
//!
//! ## How it runs
//!
//! Row by row, a vectorisable pass over contiguous slices applies the high-speed test to the
//! four compass pixels (any arc of 9 covers two neighbouring compass pixels, so a corner has
//! two neighbouring compass pixels on the same side). Only pixels that pass it get the full
//! 16-pixel test, done on bit masks: the 16 "brighter" bits are doubled to 32 and ANDed with
//! shifted copies of themselves, which leaves a bit set exactly where a run of 9 starts.
//! Scores of three rows are kept in a ring for suppression.

use crate::config::FastConfig;
use crate::image::ImageView;
use crate::Error;

/// The 16 circle offsets `(dx, dy)` in OpenCV's order (clockwise from below on screen).
pub const CIRCLE: [(i8, i8); 16] = [
    (0, 3),
    (1, 3),
    (2, 2),
    (3, 1),
    (3, 0),
    (3, -1),
    (2, -2),
    (1, -3),
    (0, -3),
    (-1, -3),
    (-2, -2),
    (-3, -1),
    (-3, 0),
    (-3, 1),
    (-2, 2),
    (-1, 3),
];

/// A FAST corner in the pixel coordinates of the image it was found in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FastCorner {
    /// Column.
    pub x: u16,
    /// Row.
    pub y: u16,
    /// OpenCV's FAST score: the largest threshold at which the pixel is still a corner.
    pub score: u8,
}

/// Bytes of scratch that [`detect`] needs for an image `width` pixels wide: three rows of
/// scores and one row of candidate flags.
pub const fn fast_scratch_bytes(width: usize) -> usize {
    4 * width
}

/// Whether a 16-bit circle mask holds a cyclic run of at least 9 set bits.
#[inline]
pub fn has_arc9(mask16: u32) -> bool {
    let m = mask16 | (mask16 << 16);
    let a = m & (m >> 1); // runs of 2
    let a = a & (a >> 2); // runs of 4
    let a = a & (a >> 4); // runs of 8
    let a = a & (m >> 8); // runs of 9
    a & 0xFFFF != 0
}

/// OpenCV's FAST-9 score from the 16 circle values and the centre value.
#[inline]
pub fn score_from_circle(center: u8, circle: &[u8; 16]) -> u8 {
    let c = i16::from(center);
    let mut d = [0i16; 32];
    for (k, &p) in circle.iter().enumerate() {
        let v = c - i16::from(p);
        d[k] = v;
        d[k + 16] = v;
    }
    let mut best: i16 = 0;
    for start in 0..16 {
        let arc = &d[start..start + 9];
        let mut lo = i16::MAX; // min of d: darker arc
        let mut hi = i16::MIN; // max of d: brighter arc (as -max)
        for &v in arc {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        best = best.max(lo).max(-hi);
    }
    // best >= 1 for any corner; the score is one less.
    (best - 1).clamp(0, 255) as u8
}

/// Reads the 16 circle pixels around `(x, y)` from the 7 rows `y - 3 ..= y + 3`.
#[inline]
fn circle_at(rows: &[&[u8]; 7], x: usize) -> Option<[u8; 16]> {
    let mut out = [0u8; 16];
    for (o, &(dx, dy)) in out.iter_mut().zip(CIRCLE.iter()) {
        let row = rows.get(usize::try_from(i16::from(dy) + 3).ok()?)?;
        let xi = x.checked_add_signed(isize::from(dx))?;
        *o = *row.get(xi)?;
    }
    Some(out)
}

/// The high-speed test on one row, over contiguous slices (vectorised by LLVM). `flags[i]` is
/// non-zero when pixel `i` might be a corner.
#[inline]
fn compass_test(
    center: &[u8],
    top: &[u8],
    bottom: &[u8],
    left: &[u8],
    right: &[u8],
    t: u8,
    flags: &mut [u8],
) {
    for (((((f, &c), &tp), &bt), &lf), &rt) in flags
        .iter_mut()
        .zip(center)
        .zip(top)
        .zip(bottom)
        .zip(left)
        .zip(right)
    {
        let hi = c.saturating_add(t);
        let lo = c.saturating_sub(t);
        // Non-zero exactly when the pixel is brighter than c + t (darker than c - t).
        let (b0, b4, b8, b12) = (
            bt.saturating_sub(hi),
            rt.saturating_sub(hi),
            tp.saturating_sub(hi),
            lf.saturating_sub(hi),
        );
        let (d0, d4, d8, d12) = (
            lo.saturating_sub(bt),
            lo.saturating_sub(rt),
            lo.saturating_sub(tp),
            lo.saturating_sub(lf),
        );
        // min(a, b) is non-zero exactly when both are: two neighbouring compass pixels.
        *f = b0
            .min(b4)
            .max(b4.min(b8))
            .max(b8.min(b12))
            .max(b12.min(b0))
            .max(d0.min(d4))
            .max(d4.min(d8))
            .max(d8.min(d12))
            .max(d12.min(d0));
    }
}

/// Pixels per block of the exact segment test (one 128-bit vector of `u8`).
const LANES: usize = 16;

/// Row index (0 = `y - 3`) and column offset of each circle pixel, for block loads.
const CIRCLE_ROW: [usize; 16] = [6, 6, 5, 4, 3, 2, 1, 0, 0, 0, 1, 2, 3, 4, 5, 6];
/// Column offset of each circle pixel.
const CIRCLE_DX: [isize; 16] = [0, 1, 2, 3, 3, 3, 2, 1, 0, -1, -2, -3, -3, -3, -2, -1];

/// Segment test and score for the `LANES` pixels starting at column `x`, branch-free over
/// fixed-size arrays so that LLVM vectorises it. Returns, per lane, `score + 1` for a corner
/// and 0 otherwise, or `None` when the block does not fit in the rows.
///
/// For each circle pixel `k` the saturated differences `brighter[k] = p_k - c` and
/// `darker[k] = c - p_k` are formed. A pixel is a bright corner exactly when some arc of 9 has
/// its smallest `brighter` above `t`, so one quantity gives both the test and the score:
/// `best = max over the 16 arcs of min over the arc`, found by doubling windows (minima over
/// 2, 4, 8, then 9 consecutive pixels). The lane is a corner when `best > t`, and its OpenCV
/// score is `best - 1`. A cheaper necessary condition runs first: an arc of 9 covers one
/// pixel of every opposite pair `(k, k + 8)`, so `min over k of max(d_k, d_{k+8})` must
/// exceed `t`; blocks where no lane passes it stop there.
#[inline]
fn block_scores(rows: &[&[u8]; 7], x: usize, t: u8) -> Option<[u8; LANES]> {
    let c: &[u8; LANES] = rows[3].get(x..x + LANES)?.try_into().ok()?;
    // Every circle pixel of the block lies inside the rows when these two hold.
    let x0 = x.checked_sub(3)?;
    let x1 = x + LANES + 3;
    if rows.iter().any(|r| r.len() < x1) {
        return None;
    }
    let mut win: [&[u8]; 7] = [&[]; 7];
    for (w, r) in win.iter_mut().zip(rows.iter()) {
        *w = r.get(x0..x1)?;
    }
    let mut p: [&[u8; LANES]; 16] = [c; 16];
    for (k, pk) in p.iter_mut().enumerate() {
        let d = (CIRCLE_DX[k] + 3).unsigned_abs();
        *pk = win[CIRCLE_ROW[k]].get(d..d + LANES)?.try_into().ok()?;
    }
    Some(block_kernel(c, &p, t))
}

/// The branch-free body of [`block_scores`] on loaded pixels: `c` the centres, `p[k]` circle
/// pixel `k` of every lane.
#[inline(always)]
fn block_kernel(c: &[u8; LANES], p: &[&[u8; LANES]; 16], t: u8) -> [u8; LANES] {
    let mut brighter = [[0u8; LANES]; 16];
    let mut darker = [[0u8; LANES]; 16];
    for k in 0..16 {
        for i in 0..LANES {
            brighter[k][i] = p[k][i].saturating_sub(c[i]);
            darker[k][i] = c[i].saturating_sub(p[k][i]);
        }
    }
    let mut pairs_b = [0xFFu8; LANES];
    let mut pairs_d = [0xFFu8; LANES];
    for k in 0..8 {
        for i in 0..LANES {
            pairs_b[i] = pairs_b[i].min(brighter[k][i].max(brighter[k + 8][i]));
            pairs_d[i] = pairs_d[i].min(darker[k][i].max(darker[k + 8][i]));
        }
    }
    let mut possible = 0u8;
    for i in 0..LANES {
        possible |= u8::from(pairs_b[i].max(pairs_d[i]) > t);
    }
    if possible == 0 {
        return [0; LANES];
    }
    let best_b = best_arc9(&brighter);
    let best_d = best_arc9(&darker);
    let mut out = [0u8; LANES];
    for i in 0..LANES {
        let best = best_b[i].max(best_d[i]);
        // The stored value is score + 1 = best for a corner, 0 otherwise.
        out[i] = if best > t { best } else { 0 };
    }
    out
}

/// Per lane, the largest over the 16 cyclic arcs of 9 of the smallest value on the arc.
#[inline(always)]
fn best_arc9(d: &[[u8; LANES]; 16]) -> [u8; LANES] {
    let mut m2 = [[0u8; LANES]; 16];
    let mut m4 = [[0u8; LANES]; 16];
    let mut best = [0u8; LANES];
    for k in 0..16 {
        for i in 0..LANES {
            m2[k][i] = d[k][i].min(d[(k + 1) % 16][i]);
        }
    }
    for k in 0..16 {
        for i in 0..LANES {
            m4[k][i] = m2[k][i].min(m2[(k + 2) % 16][i]);
        }
    }
    for k in 0..16 {
        for i in 0..LANES {
            let m8 = m4[k][i].min(m4[(k + 4) % 16][i]);
            best[i] = best[i].max(m8.min(d[(k + 8) % 16][i]));
        }
    }
    best
}

/// The exact segment test for one pixel, on bit masks (used for the pixels at the end of a
/// row that do not fill a block).
#[inline]
fn pixel_segment_test(c: u8, circle: &[u8; 16], t: u8) -> bool {
    let hi = c.saturating_add(t);
    let lo = c.saturating_sub(t);
    let mut bright = 0u32;
    let mut dark = 0u32;
    for (k, &p) in circle.iter().enumerate() {
        bright |= u32::from(p > hi) << k;
        dark |= u32::from(p < lo) << k;
    }
    has_arc9(bright) || has_arc9(dark)
}

/// Full test of the pixels of row `y` flagged by the compass test; writes `score + 1` for
/// corners and 0 for other pixels into `scores` (one per pixel of the row). `flags[i]` is
/// pixel `x0 + i`.
fn score_row(
    img: &ImageView<'_>,
    y: usize,
    x0: usize,
    t: u8,
    kernel: FastKernel,
    flags: &[u8],
    scores: &mut [u8],
) -> Option<()> {
    scores.fill(0);
    let rows = [
        img.row(y - 3)?,
        img.row(y - 2)?,
        img.row(y - 1)?,
        img.row(y)?,
        img.row(y + 1)?,
        img.row(y + 2)?,
        img.row(y + 3)?,
    ];
    let center_row = rows[3];
    for (b, chunk) in flags.chunks(LANES).enumerate() {
        let empty = match <[u8; LANES]>::try_from(chunk) {
            Ok(word) => u128::from_le_bytes(word) == 0,
            Err(_) => chunk.iter().all(|&f| f == 0),
        };
        if empty {
            continue;
        }
        let x = x0 + b * LANES;
        let block = if kernel == FastKernel::Blocks && chunk.len() == LANES {
            block_scores(&rows, x, t)
        } else {
            None
        };
        match block {
            Some(stored) => {
                if let Some(dst) = scores.get_mut(x..x + LANES) {
                    dst.copy_from_slice(&stored);
                }
            }
            None => {
                for (i, &f) in chunk.iter().enumerate() {
                    if f == 0 {
                        continue;
                    }
                    let c = *center_row.get(x + i)?;
                    let circle = circle_at(&rows, x + i)?;
                    if pixel_segment_test(c, &circle, t) {
                        if let Some(s) = scores.get_mut(x + i) {
                            // Stored as score + 1 (at most 255), so that 0 means "no corner".
                            *s = score_from_circle(c, &circle).saturating_add(1);
                        }
                    }
                }
            }
        }
    }
    Some(())
}

/// Emits the corners of row `y` whose score beats their 8 neighbours (`prev`, `next` are the
/// score rows above and below; all rows hold `score + 1`, or 0 for non-corners). `keep` is
/// scratch of the row's width.
///
/// As in OpenCV, a corner is kept when its score is strictly greater than each neighbour's,
/// where a non-corner counts as score 0; so a corner of score 0 is always suppressed. On the
/// stored values this is `stored > max(1, largest neighbour)`, which a contiguous,
/// vectorised pass computes for the whole row before the few survivors are emitted.
fn suppress_row(
    y: usize,
    prev: &[u8],
    cur: &[u8],
    next: &[u8],
    keep: &mut [u8],
    sink: &mut impl FnMut(FastCorner),
) -> usize {
    let n = cur.len();
    if n < 3 || prev.len() != n || next.len() != n || keep.len() < n {
        return 0;
    }
    let _ = keep;
    let mut count = 0;
    let mut emit = |x: usize, stored: u8| {
        sink(FastCorner {
            x: x as u16, // lossless: widths above u16::MAX are rejected
            y: y as u16,
            score: stored - 1,
        });
        count += 1;
    };
    // Pixels 1 ..= n - 2 in chunks of 16; empty chunks (most of them) are skipped at once.
    let mut x = 1;
    while x + 1 < n {
        let block = cur
            .get(x..x + 16)
            .and_then(|c| <&[u8; 16]>::try_from(c).ok());
        match (block, x + 17 <= n) {
            (Some(cc), true) => {
                if u128::from_le_bytes(*cc) != 0 {
                    let keep = nms_block(
                        &prev[x - 1..x + 17],
                        &cur[x - 1..x + 17],
                        &next[x - 1..x + 17],
                    );
                    for (j, (&k, &stored)) in keep.iter().zip(cc.iter()).enumerate() {
                        if k != 0 {
                            emit(x + j, stored);
                        }
                    }
                }
                x += 16;
            }
            _ => {
                let stored = cur[x];
                let around = prev[x - 1]
                    .max(prev[x])
                    .max(prev[x + 1])
                    .max(cur[x - 1])
                    .max(cur[x + 1])
                    .max(next[x - 1])
                    .max(next[x])
                    .max(next[x + 1])
                    .max(1);
                if stored > around {
                    emit(x, stored);
                }
                x += 1;
            }
        }
    }
    count
}

/// Suppression of 16 pixels at once: `prev`, `cur`, `next` hold the 18 stored values from one
/// pixel left of the block to one pixel right of it. Returns 1 where the pixel is kept.
#[inline]
fn nms_block(prev: &[u8], cur: &[u8], next: &[u8]) -> [u8; 16] {
    let mut keep = [0u8; 16];
    if prev.len() < 18 || cur.len() < 18 || next.len() < 18 {
        return keep;
    }
    for i in 0..16 {
        let around = prev[i]
            .max(prev[i + 1])
            .max(prev[i + 2])
            .max(cur[i])
            .max(cur[i + 2])
            .max(next[i])
            .max(next[i + 1])
            .max(next[i + 2])
            .max(1);
        keep[i] = u8::from(cur[i + 1] > around);
    }
    keep
}

/// How the exact segment test runs. Both give identical corners and scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FastKernel {
    /// Blocks of 16 pixels tested and scored together, branch-free (vectorised where the
    /// target has SIMD: x86-64 SSE2/AVX2, AArch64 NEON).
    Blocks,
    /// One candidate pixel at a time on bit masks (cheaper on scalar cores such as
    /// Cortex-M, where a block would do 16 pixels of work for every candidate).
    Pixels,
}

impl FastKernel {
    /// The kernel [`detect`] uses on this target: `Blocks` with SIMD, `Pixels` without.
    pub const DEFAULT: FastKernel = if cfg!(any(target_arch = "x86_64", target_arch = "aarch64")) {
        FastKernel::Blocks
    } else {
        FastKernel::Pixels
    };
}

/// Detects FAST-9 corners in `img` with `cfg`, calling `sink` for each one in row-major order.
/// Returns the number of corners emitted.
///
/// `scratch` must hold [`fast_scratch_bytes`]`(img.width())` bytes.
pub fn detect(
    img: &ImageView<'_>,
    cfg: &FastConfig,
    scratch: &mut [u8],
    sink: impl FnMut(FastCorner),
) -> Result<usize, Error> {
    detect_with(img, cfg, FastKernel::DEFAULT, scratch, sink)
}

/// [`detect`] with an explicit segment-test kernel (for tests and benchmarks).
pub fn detect_with(
    img: &ImageView<'_>,
    cfg: &FastConfig,
    kernel: FastKernel,
    scratch: &mut [u8],
    mut sink: impl FnMut(FastCorner),
) -> Result<usize, Error> {
    let (w, h) = (img.width(), img.height());
    if cfg.border_px < 3 {
        return Err(Error::BadParameter("fast.border_px must be at least 3"));
    }
    if w > usize::from(u16::MAX) || h > usize::from(u16::MAX) {
        return Err(Error::BadDimensions {
            width: w,
            height: h,
        });
    }
    let needed = fast_scratch_bytes(w);
    if scratch.len() < needed {
        return Err(Error::BufferTooSmall {
            needed,
            given: scratch.len(),
        });
    }
    let b = cfg.border_px;
    if w < 2 * b + 1 || h < 2 * b + 1 {
        return Ok(0);
    }
    let t = cfg.threshold;
    let (score_rows, rest) = scratch.split_at_mut(3 * w);
    let flags_full = rest.get_mut(..w).ok_or(Error::BadParameter("scratch"))?;
    score_rows.fill(0);
    let xs = b;
    let xe = w - b;
    let mut emitted = 0;
    for y in b..h - b {
        let slot = y % 3;
        // Compass test on [xs, xe).
        let flags = flags_full
            .get_mut(..xe - xs)
            .ok_or(Error::BadParameter("scratch"))?;
        let center = img.row(y).and_then(|r| r.get(xs..xe));
        let top = img.row(y - 3).and_then(|r| r.get(xs..xe));
        let bottom = img.row(y + 3).and_then(|r| r.get(xs..xe));
        let row = img.row(y);
        let left = row.and_then(|r| r.get(xs - 3..xe - 3));
        let right = row.and_then(|r| r.get(xs + 3..xe + 3));
        if let (Some(c), Some(tp), Some(bt), Some(lf), Some(rt)) =
            (center, top, bottom, left, right)
        {
            compass_test(c, tp, bt, lf, rt, t, flags);
        } else {
            flags.fill(0);
        }
        {
            let scores = score_rows
                .get_mut(slot * w..(slot + 1) * w)
                .ok_or(Error::BadParameter("scratch"))?;
            if score_row(img, y, xs, t, kernel, flags, scores).is_none() {
                scores.fill(0);
            }
        }
        if !cfg.nonmax_suppression {
            let scores = score_rows
                .get(slot * w..(slot + 1) * w)
                .ok_or(Error::BadParameter("scratch"))?;
            for (x, &stored) in scores.iter().enumerate() {
                if stored > 0 {
                    sink(FastCorner {
                        x: x as u16, // lossless: widths above u16::MAX are rejected
                        y: y as u16,
                        score: stored - 1,
                    });
                    emitted += 1;
                }
            }
            continue;
        }
        // Suppression of the previous row, now that its lower neighbour is known.
        if y > b {
            emitted += suppress_at(score_rows, flags_full, w, y - 1, &mut sink);
        }
        // Clear the slot that will be the row below the last one.
        if y + 1 == h - b {
            let next = (y + 1) % 3;
            if let Some(r) = score_rows.get_mut(next * w..(next + 1) * w) {
                r.fill(0);
            }
            emitted += suppress_at(score_rows, flags_full, w, y, &mut sink);
        }
    }
    Ok(emitted)
}

/// Runs suppression on row `y` using the ring slots of `y - 1`, `y` and `y + 1`.
fn suppress_at(
    score_rows: &[u8],
    keep: &mut [u8],
    w: usize,
    y: usize,
    sink: &mut impl FnMut(FastCorner),
) -> usize {
    let slot = |r: usize| score_rows.get((r % 3) * w..(r % 3 + 1) * w);
    match (slot(y + 2), slot(y), slot(y + 1)) {
        // (y + 2) % 3 == (y - 1) % 3
        (Some(prev), Some(cur), Some(next)) => suppress_row(y, prev, cur, next, keep, sink),
        _ => 0,
    }
}
