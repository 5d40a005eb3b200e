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
        let (b0, b4, b8, b12) = (
            u8::from(bt > hi),
            u8::from(rt > hi),
            u8::from(tp > hi),
            u8::from(lf > hi),
        );
        let (d0, d4, d8, d12) = (
            u8::from(bt < lo),
            u8::from(rt < lo),
            u8::from(tp < lo),
            u8::from(lf < lo),
        );
        *f = (b0 & b4)
            | (b4 & b8)
            | (b8 & b12)
            | (b12 & b0)
            | (d0 & d4)
            | (d4 & d8)
            | (d8 & d12)
            | (d12 & d0);
    }
}

/// Full test of the pixels of row `y` flagged by the compass test; writes `score + 1` for
/// corners and 0 for other pixels into `scores` (one per pixel of the row).
fn score_row(
    img: &ImageView<'_>,
    y: usize,
    x0: usize,
    t: u8,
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
    let mut base = 0;
    for chunk in flags.chunks(8) {
        let mut word = [0u8; 8];
        if let Some(w) = word.get_mut(..chunk.len()) {
            w.copy_from_slice(chunk);
        }
        if u64::from_le_bytes(word) != 0 {
            for (i, &f) in chunk.iter().enumerate() {
                if f == 0 {
                    continue;
                }
                let x = x0 + base + i;
                let c = *center_row.get(x)?;
                let circle = circle_at(&rows, x)?;
                let hi = c.saturating_add(t);
                let lo = c.saturating_sub(t);
                let mut bright = 0u32;
                let mut dark = 0u32;
                for (k, &p) in circle.iter().enumerate() {
                    bright |= u32::from(p > hi) << k;
                    dark |= u32::from(p < lo) << k;
                }
                if has_arc9(bright) || has_arc9(dark) {
                    if let Some(s) = scores.get_mut(x) {
                        // Stored as score + 1 (at most 255), so that 0 means "no corner".
                        *s = score_from_circle(c, &circle).saturating_add(1);
                    }
                }
            }
        }
        base += chunk.len();
    }
    Some(())
}

/// Emits the corners of row `y` whose score beats their 8 neighbours (`prev`, `next` are the
/// score rows above and below; all rows hold `score + 1`, or 0 for non-corners).
///
/// As in OpenCV, a corner is kept when its score is strictly greater than each neighbour's,
/// where a non-corner counts as score 0; so a corner of score 0 is always suppressed.
fn suppress_row(
    y: usize,
    prev: &[u8],
    cur: &[u8],
    next: &[u8],
    sink: &mut impl FnMut(FastCorner),
) -> usize {
    let mut count = 0;
    let n = cur.len().min(prev.len()).min(next.len());
    if n < 3 {
        return 0;
    }
    let score = |v: u8| v.saturating_sub(1);
    for x in 1..n - 1 {
        let stored = cur[x];
        if stored <= 1 {
            continue; // not a corner, or a corner of score 0
        }
        let s = stored - 1;
        let beats = s > score(cur[x - 1])
            && s > score(cur[x + 1])
            && s > score(prev[x - 1])
            && s > score(prev[x])
            && s > score(prev[x + 1])
            && s > score(next[x - 1])
            && s > score(next[x])
            && s > score(next[x + 1]);
        if beats {
            sink(FastCorner {
                x: x as u16, // lossless: detect() rejects widths above u16::MAX
                y: y as u16,
                score: s,
            });
            count += 1;
        }
    }
    count
}

/// Detects FAST-9 corners in `img` with `cfg`, calling `sink` for each one in row-major order.
/// Returns the number of corners emitted.
///
/// `scratch` must hold [`fast_scratch_bytes`]`(img.width())` bytes.
pub fn detect(
    img: &ImageView<'_>,
    cfg: &FastConfig,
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
            if score_row(img, y, xs, t, flags, scores).is_none() {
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
            emitted += suppress_at(score_rows, w, y - 1, &mut sink);
        }
        // Clear the slot that will be the row below the last one.
        if y + 1 == h - b {
            let next = (y + 1) % 3;
            if let Some(r) = score_rows.get_mut(next * w..(next + 1) * w) {
                r.fill(0);
            }
            emitted += suppress_at(score_rows, w, y, &mut sink);
        }
    }
    Ok(emitted)
}

/// Runs suppression on row `y` using the ring slots of `y - 1`, `y` and `y + 1`.
fn suppress_at(score_rows: &[u8], w: usize, y: usize, sink: &mut impl FnMut(FastCorner)) -> usize {
    let slot = |r: usize| score_rows.get((r % 3) * w..(r % 3 + 1) * w);
    match (slot(y + 2), slot(y), slot(y + 1)) {
        // (y + 2) % 3 == (y - 1) % 3
        (Some(prev), Some(cur), Some(next)) => suppress_row(y, prev, cur, next, sink),
        _ => 0,
    }
}
