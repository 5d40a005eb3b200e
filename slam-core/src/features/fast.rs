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
//!
//! On scalar cores ([`FastKernel::Pixels`], the default without SIMD, e.g. Cortex-M) each row
//! goes through a different pass instead: groups of 4 pixels are tested against the opposite
//! pairs 0/8 and 4/12 at once in 16-bit lanes of a `u32`, and the pixels that pass are
//! classified with OpenCV's threshold table, pair after pair, then get the exact test on
//! their packed 2-bit codes and a score computed over the passing arcs only.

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

/// Code of a circle pixel in [`ThresholdTable`]: darker than `c - t`.
const DARK: u8 = 1;
/// Code of a circle pixel in [`ThresholdTable`]: brighter than `c + t`.
const BRIGHT: u8 = 2;

/// OpenCV's threshold table: entry `255 + p - c` is [`DARK`] when `p < c - t`, [`BRIGHT`] when
/// `p > c + t` and 0 otherwise, so that one load classifies a circle pixel `p` against the
/// centre `c`.
struct ThresholdTable([u8; 512]);

impl ThresholdTable {
    fn new(t: u8) -> Self {
        let mut tab = [0u8; 512];
        let t = i32::from(t);
        for (d, e) in (-255i32..).zip(tab.iter_mut()) {
            // d = p - c
            *e = if d < -t {
                DARK
            } else if d > t {
                BRIGHT
            } else {
                0
            };
        }
        Self(tab)
    }

    /// The code of circle pixel `p` for the centre whose `k = 255 - c`.
    #[inline(always)]
    fn code(&self, k: usize, p: u8) -> u8 {
        // k <= 255 and p <= 255, so the index is at most 510.
        self.0.get(k + usize::from(p)).copied().unwrap_or(0)
    }
}

/// The exact test and score of one pixel whose 7x7 neighbourhood is `w` (rows `y - 3 ..=
/// y + 3`, columns `x - 3 ..= x + 3`): `score + 1` for a corner, 0 otherwise.
///
/// The circle pixels are classified with the threshold table; since an arc of 9 holds one
/// pixel of every opposite pair `(k, k + 8)`, a corner has a sign present in every pair, which
/// rejects most pixels after a few pairs (OpenCV's order: 0/8, 4/12, then 2/10 and 6/14, then
/// the odd pairs). The survivors' 2-bit codes are packed into one word, and ANDing rotated
/// copies of it leaves bit `2k + s` set exactly where an arc of 9 of sign `s` starts at circle
/// pixel `k`. The score is then the largest, over those arcs only, of the smallest absolute
/// difference on the arc (an arc whose pixels do not all pass `t` cannot be larger).
#[inline(always)]
fn pixel_level(w: &[&[u8; 7]; 7], tab: &ThresholdTable) -> u8 {
    let [w0, w1, w2, w3, w4, w5, w6] = *w;
    let c = w3[3];
    let k = 255 - usize::from(c);
    let code = |p: u8| tab.code(k, p);
    // Circle pixel j is CIRCLE[j] = (dx, dy): window row 3 + dy, column 3 + dx.
    let (c0, c8) = (code(w6[3]), code(w0[3]));
    let mut d = c0 | c8;
    if d == 0 {
        return 0;
    }
    let (c4, c12) = (code(w3[6]), code(w3[0]));
    d &= c4 | c12;
    if d == 0 {
        return 0;
    }
    let (c2, c10) = (code(w5[5]), code(w1[1]));
    let (c6, c14) = (code(w1[5]), code(w5[1]));
    d &= (c2 | c10) & (c6 | c14);
    if d == 0 {
        return 0;
    }
    let (c1, c9) = (code(w6[4]), code(w0[2]));
    let (c3, c11) = (code(w4[6]), code(w2[0]));
    let (c5, c13) = (code(w2[6]), code(w4[0]));
    let (c7, c15) = (code(w0[4]), code(w6[2]));
    d &= (c1 | c9) & (c3 | c11) & (c5 | c13) & (c7 | c15);
    if d == 0 {
        return 0;
    }
    // Bit 2j is DARK, bit 2j + 1 BRIGHT for circle pixel j.
    let codes = [
        c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11, c12, c13, c14, c15,
    ];
    let mut m = 0u32;
    for (j, &cj) in codes.iter().enumerate() {
        m |= u32::from(cj) << (2 * j);
    }
    // Arcs of 2, 4, 8 and 9 pixels (rotations by even amounts keep the signs apart).
    let a = m & m.rotate_right(2);
    let a = a & a.rotate_right(4);
    let a = a & a.rotate_right(8);
    let arcs = a & m.rotate_right(16);
    if arcs == 0 {
        return 0;
    }
    // The circle twice over, so that every arc is contiguous.
    let once = [
        w6[3], w6[4], w5[5], w4[6], w3[6], w2[6], w1[5], w0[4], w0[3], w0[2], w1[1], w2[0], w3[0],
        w4[0], w5[1], w6[2],
    ];
    let mut circle = [0u8; 32];
    circle[..16].copy_from_slice(&once);
    circle[16..].copy_from_slice(&once);
    // Two arcs of 9 of opposite signs would need 18 pixels: all set bits have one sign.
    let bright = arcs & 0xAAAA_AAAA != 0;
    let mut starts = (arcs | (arcs >> 1)) & 0x5555_5555;
    let mut best = 0u8;
    while starts != 0 {
        let start = (starts.trailing_zeros() / 2) as usize; // < 16: lossless
        starts &= starts - 1;
        let Some(arc) = circle.get(start..start + 9) else {
            continue;
        };
        // Every pixel of the arc passes t on its side, so neither difference wraps.
        let v = if bright {
            arc.iter().fold(u8::MAX, |lo, &p| lo.min(p)) - c
        } else {
            c - arc.iter().fold(0, |hi, &p| hi.max(p))
        };
        best = best.max(v);
    }
    // For a corner, best > t >= 0 and the score is best - 1, stored as best.
    best
}

/// The 7 windows of 7 pixels centred on column `i + 3` of the rows, or `None` past the end.
#[inline(always)]
fn windows_at<'a>(r: &[&'a [u8]; 7], i: usize) -> Option<[&'a [u8; 7]; 7]> {
    let win = |row: &'a [u8]| row.get(i..i + 7).and_then(|s| <&[u8; 7]>::try_from(s).ok());
    Some([
        win(r[0])?,
        win(r[1])?,
        win(r[2])?,
        win(r[3])?,
        win(r[4])?,
        win(r[5])?,
        win(r[6])?,
    ])
}

/// The pairs 0/8 and 4/12 of the segment test for 4 neighbouring pixels at once, in 16-bit
/// lanes (pixels 0 and 2 of the word in one `u32`, 1 and 3 in another). Returns a mask with
/// bit 9 (pixel 0), 10 (pixel 1), 25 (pixel 2) or 26 (pixel 3) set for the pixels that pass.
///
/// For a lane holding a circle pixel `p` and its centre `c`, `p + (511 - t) - c` is in
/// `1..=766` and reaches 512 (bit 9) exactly when `p > c + t`, and `c + (511 - t) - p`
/// exactly when `p < c - t`; no lane borrows from or carries into the next.
#[inline(always)]
fn pairs_0_8_4_12(c: u32, p0: u32, p8: u32, p4: u32, p12: u32, t: u8) -> u32 {
    const LO: u32 = 0x00FF_00FF;
    let kb = (511 - u32::from(t)) * 0x0001_0001;
    let half = |w: u32| (w & LO, (w >> 8) & LO);
    let test = |c: u32, p0: u32, p8: u32, p4: u32, p12: u32| {
        let (cp, cm) = (c + kb, c.wrapping_sub(kb));
        let dark = (cp.wrapping_sub(p0) | cp.wrapping_sub(p8))
            & (cp.wrapping_sub(p4) | cp.wrapping_sub(p12));
        let bright = (p0.wrapping_sub(cm) | p8.wrapping_sub(cm))
            & (p4.wrapping_sub(cm) | p12.wrapping_sub(cm));
        (dark | bright) & 0x0200_0200
    };
    let (ce, co) = half(c);
    let (p0e, p0o) = half(p0);
    let (p8e, p8o) = half(p8);
    let (p4e, p4o) = half(p4);
    let (p12e, p12o) = half(p12);
    test(ce, p0e, p8e, p4e, p12e) | (test(co, p0o, p8o, p4o, p12o) << 1)
}

/// The scalar segment test and score of row `y` (rows `y - 3 ..= y + 3` in `rows`) on
/// `[xs, xe)`: writes `score + 1` for corners and 0 elsewhere into `scores` (one per pixel of
/// the row).
///
/// Groups of 4 pixels first go through the pairs 0/8 and 4/12 together in 16-bit lanes
/// ([`pairs_0_8_4_12`]), which reject most of them; the pixels that pass, and the last
/// pixels of the row, get [`pixel_level`].
fn scalar_row(
    rows: &[&[u8]; 7],
    xs: usize,
    xe: usize,
    t: u8,
    tab: &ThresholdTable,
    scores: &mut [u8],
) -> Option<()> {
    scores.fill(0);
    let lo = xs.checked_sub(3)?;
    let hi = xe + 3;
    let mut r: [&[u8]; 7] = [&[]; 7];
    for (ri, row) in r.iter_mut().zip(rows.iter()) {
        *ri = row.get(lo..hi)?;
    }
    let out = scores.get_mut(xs..xe)?;
    let n = out.len();
    let word = |s: &[u8]| <[u8; 4]>::try_from(s).map_or(0, u32::from_le_bytes);
    // Pixel i of `out` is at index i + 3 of every row of `r`.
    let mut done = 0;
    let mut i = 0;
    while i + 4 <= n {
        let (Some(mid), Some(top), Some(bottom)) = (
            r[3].get(i..i + 10),
            r[0].get(i + 3..i + 7),
            r[6].get(i + 3..i + 7),
        ) else {
            break;
        };
        // mid: pixels i - 3 ..= i + 6 of the row (the 4 centres at 3..7).
        let pass = pairs_0_8_4_12(
            word(&mid[3..7]),
            word(bottom),
            word(top),
            word(&mid[6..10]),
            word(&mid[..4]),
            t,
        );
        if pass != 0 {
            // The 10 columns of every row that the 4 pixels' neighbourhoods span.
            let mut wide: [&[u8; 10]; 7] = [&[0; 10]; 7];
            for (wk, rk) in wide.iter_mut().zip(r.iter()) {
                match rk.get(i..i + 10).map(<&[u8; 10]>::try_from) {
                    Some(Ok(s)) => *wk = s,
                    _ => return None,
                }
            }
            let mut bits = pass;
            while bits != 0 {
                let bit = bits.trailing_zeros();
                bits &= bits - 1;
                // Bits 9, 10, 25, 26 are pixels 0, 1, 2, 3.
                let j = ((bit >> 3) & 2) as usize | ((bit + 1) & 1) as usize;
                let mut w: [&[u8; 7]; 7] = [&[0; 7]; 7];
                for (wk, row) in w.iter_mut().zip(wide.iter()) {
                    if let Some(Ok(s)) = row.get(j..j + 7).map(<&[u8; 7]>::try_from) {
                        *wk = s;
                    }
                }
                if let Some(o) = out.get_mut(i + j) {
                    *o = pixel_level(&w, tab);
                }
            }
        }
        i += 4;
        done = i;
    }
    for (i, o) in out.iter_mut().enumerate().skip(done) {
        if let Some(w) = windows_at(&r, i) {
            *o = pixel_level(&w, tab);
        }
    }
    Some(())
}

/// How the exact segment test runs. Both give identical corners and scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum FastKernel {
    /// Blocks of 16 pixels tested and scored together, branch-free (vectorised where the
    /// target has SIMD: x86-64 SSE2/AVX2, AArch64 NEON).
    Blocks,
    /// One pixel at a time after a 4-pixel lane prefilter, with a threshold table (cheaper
    /// on scalar cores such as Cortex-M, where a block would do 16 pixels of work for every
    /// candidate).
    Pixels,
}

impl FastKernel {
    /// The kernel [`detect`] uses on this target: `Blocks` with SIMD, `Pixels` without.
    pub const DEFAULT: FastKernel = if crate::config::VECTOR_TARGET {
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
    let table = (kernel == FastKernel::Pixels).then(|| ThresholdTable::new(t));
    // `scratch` holds 4 * w bytes (checked above): three score rows used as a ring, then one
    // row of flags. Every slice taken from them below is in range by that layout; an empty
    // slice stands in for the impossible case instead of an error.
    let (score_rows, rest) = scratch.split_at_mut(3 * w);
    let flags_full = rest.get_mut(..w).unwrap_or_default();
    score_rows.fill(0);
    let xs = b;
    let xe = w - b;
    let mut emitted = 0;
    for y in b..h - b {
        let slot = y % 3;
        if let Some(tab) = &table {
            let scores = score_rows
                .get_mut(slot * w..(slot + 1) * w)
                .unwrap_or_default();
            let rows = [
                img.row(y - 3),
                img.row(y - 2),
                img.row(y - 1),
                img.row(y),
                img.row(y + 1),
                img.row(y + 2),
                img.row(y + 3),
            ];
            let done = match rows {
                [Some(a), Some(b), Some(c), Some(d), Some(e), Some(f), Some(g)] => {
                    scalar_row(&[a, b, c, d, e, f, g], xs, xe, t, tab, scores)
                }
                _ => None,
            };
            if done.is_none() {
                scores.fill(0);
            }
        } else {
            // Compass test on [xs, xe).
            let flags = flags_full.get_mut(..xe - xs).unwrap_or_default();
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
                    .unwrap_or_default();
                if score_row(img, y, xs, t, kernel, flags, scores).is_none() {
                    scores.fill(0);
                }
            }
        }
        if !cfg.nonmax_suppression {
            let scores = score_rows.get(slot * w..(slot + 1) * w).unwrap_or_default();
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
            emitted += suppress_at(score_rows, flags_full, w, y - 1, kernel, &mut sink);
        }
        // Clear the slot that will be the row below the last one.
        if y + 1 == h - b {
            let next = (y + 1) % 3;
            if let Some(r) = score_rows.get_mut(next * w..(next + 1) * w) {
                r.fill(0);
            }
            emitted += suppress_at(score_rows, flags_full, w, y, kernel, &mut sink);
        }
    }
    Ok(emitted)
}

/// Runs suppression on row `y` using the ring slots of `y - 1`, `y` and `y + 1`: 16 pixels at
/// a time with [`FastKernel::Blocks`] (vectorised), corner by corner with
/// [`FastKernel::Pixels`] (few corners per row, on scalar cores).
fn suppress_at(
    score_rows: &[u8],
    keep: &mut [u8],
    w: usize,
    y: usize,
    kernel: FastKernel,
    sink: &mut impl FnMut(FastCorner),
) -> usize {
    let slot = |r: usize| score_rows.get((r % 3) * w..(r % 3 + 1) * w);
    match (slot(y + 2), slot(y), slot(y + 1)) {
        // (y + 2) % 3 == (y - 1) % 3
        (Some(prev), Some(cur), Some(next)) => match kernel {
            FastKernel::Blocks => suppress_row(y, prev, cur, next, keep, sink),
            FastKernel::Pixels => suppress_row_sparse(y, prev, cur, next, sink),
        },
        _ => 0,
    }
}

/// [`suppress_row`] for rows with few corners: the row is scanned a 32-bit word at a time,
/// and only its corners are compared with their 8 neighbours.
fn suppress_row_sparse(
    y: usize,
    prev: &[u8],
    cur: &[u8],
    next: &[u8],
    sink: &mut impl FnMut(FastCorner),
) -> usize {
    let n = cur.len();
    if n < 3 || prev.len() != n || next.len() != n {
        return 0;
    }
    let mut count = 0;
    let three = |r: &[u8], x: usize| {
        r.get(x - 1..x + 2)
            .map_or(u8::MAX, |v| v[0].max(v[1]).max(v[2]))
    };
    let Some(inner) = cur.get(1..n - 1) else {
        return 0;
    };
    // Pixels 1 ..= n - 2.
    for (c, chunk) in inner.chunks(4).enumerate() {
        if let Ok(word) = <[u8; 4]>::try_from(chunk) {
            if u32::from_le_bytes(word) == 0 {
                continue;
            }
        }
        for (j, &stored) in chunk.iter().enumerate() {
            if stored == 0 {
                continue;
            }
            let x = 1 + 4 * c + j;
            let side = |i: usize| cur.get(i).copied().unwrap_or(u8::MAX);
            let around = three(prev, x)
                .max(three(next, x))
                .max(side(x - 1))
                .max(side(x + 1))
                .max(1);
            if stored > around {
                sink(FastCorner {
                    x: x as u16, // lossless: widths above u16::MAX are rejected
                    y: y as u16,
                    score: stored - 1,
                });
                count += 1;
            }
        }
    }
    count
}
