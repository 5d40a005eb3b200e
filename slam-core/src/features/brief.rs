//! Rotated BRIEF binary descriptors (256 bits), as in ORB, computed on keyframes only.
//!
//! The sampling pattern is 256 pairs of points in the disc of radius 13 around the keypoint,
//! drawn once at compile time from an approximately Gaussian distribution (the sum of four
//! uniform integers scaled to a standard deviation of 6.2 px, the BRIEF paper's "G II" with
//! `sigma^2 = S^2 / 25` for a 31-pixel patch, then clipped to the disc), with a fixed seed. It is our own pattern (not
//! ORB's learned one), so descriptors are not interchangeable with OpenCV's.
//!
//! For a keypoint with intensity-centroid angle `theta`, each pattern point is rotated by
//! `theta` and rounded to the nearest pixel; bit `i` is set when the 3x3 box mean at the first
//! point of pair `i` is smaller than at the second. The 3x3 mean stands in for ORB's Gaussian
//! pre-smoothing without a blurred copy of the image. Points must lie at least
//! [`BRIEF_RADIUS`] + 1 pixels from the border of their level.

use fixed::types::I4F12;
use micromath::F32Ext;

use crate::features::Keypoint;
use crate::image::{FrameAccess, ImageView, Pyramid};

/// Largest distance of a (rotated) pattern point from the keypoint, in pixels of its level.
pub const BRIEF_RADIUS: usize = 13;

/// A 256-bit descriptor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Descriptor(pub [u32; 8]);

impl Descriptor {
    /// Hamming distance to `other` (0..=256).
    pub fn distance(&self, other: &Descriptor) -> u32 {
        self.0
            .iter()
            .zip(other.0.iter())
            .map(|(a, b)| (a ^ b).count_ones())
            .sum()
    }
}

/// One step of xorshift32 (Marsaglia), usable in `const` context.
const fn xorshift(mut x: u32) -> u32 {
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    x
}

/// A Gaussian-like offset in `-16..=16`: the sum of four uniform values in `-4..=4`.
const fn gauss_like(state: &mut u32) -> i32 {
    let mut s = 0i32;
    let mut k = 0;
    while k < 4 {
        *state = xorshift(*state);
        s += (*state % 9) as i32 - 4;
        k += 1;
    }
    s
}

/// The pattern: `[x1, y1, x2, y2]` per bit, every point within [`BRIEF_RADIUS`].
const fn make_pattern() -> [[i8; 4]; 256] {
    let mut out = [[0i8; 4]; 256];
    let mut state: u32 = 0x1234_5678;
    let mut i = 0;
    let r2 = (BRIEF_RADIUS * BRIEF_RADIUS) as i32;
    while i < 256 {
        let mut p = [0i32; 4];
        let mut j = 0;
        while j < 2 {
            loop {
                // The 4-sum has sigma sqrt(4 * 80 / 12) = 5.16; times 6/5 gives 6.2 = 31 / 5.
                let x = gauss_like(&mut state) * 6 / 5;
                let y = gauss_like(&mut state) * 6 / 5;
                if x * x + y * y <= r2 {
                    p[2 * j] = x;
                    p[2 * j + 1] = y;
                    break;
                }
            }
            j += 1;
        }
        if p[0] != p[2] || p[1] != p[3] {
            out[i] = [p[0] as i8, p[1] as i8, p[2] as i8, p[3] as i8];
            i += 1;
        }
    }
    out
}

/// The compile-time sampling pattern.
pub static PATTERN: [[i8; 4]; 256] = PATTERN_CONST;

/// [`PATTERN`] in `const` context (for the tables derived from it).
const PATTERN_CONST: [[i8; 4]; 256] = make_pattern();

/// The distinct points of the pattern in order of first use (the first `.1` entries).
const fn distinct_points() -> ([[i8; 2]; 512], usize) {
    let mut out = [[0i8; 2]; 512];
    let mut n = 0;
    let mut i = 0;
    while i < 512 {
        let p = [
            PATTERN_CONST[i / 2][2 * (i % 2)],
            PATTERN_CONST[i / 2][2 * (i % 2) + 1],
        ];
        let mut j = 0;
        while j < n && (out[j][0] != p[0] || out[j][1] != p[1]) {
            j += 1;
        }
        if j == n {
            out[n] = p;
            n += 1;
        }
        i += 1;
    }
    (out, n)
}

/// The distinct points of the pattern and their number.
const DISTINCT: ([[i8; 2]; 512], usize) = distinct_points();

/// Number of distinct pattern points (255 of the 512): each keypoint rotates and sums the box
/// of each once.
const POINT_COUNT: usize = DISTINCT.1;

// Point indices are stored as `u8`, and box sums are kept in an array of 256.
const _: () = assert!(POINT_COUNT <= 256);

/// The distinct pattern points, `[x, y]`.
static POINTS: [[i8; 2]; POINT_COUNT] = {
    let mut out = [[0i8; 2]; POINT_COUNT];
    let mut i = 0;
    while i < POINT_COUNT {
        out[i] = DISTINCT.0[i];
        i += 1;
    }
    out
};

/// For each bit, the indices in [`POINTS`] of its two points.
static PAIRS: [[u8; 2]; 256] = {
    let mut out = [[0u8; 2]; 256];
    let mut i = 0;
    while i < 256 {
        let mut k = 0;
        while k < 2 {
            let (x, y) = (PATTERN_CONST[i][2 * k], PATTERN_CONST[i][2 * k + 1]);
            let mut j = 0;
            while POINTS[j][0] != x || POINTS[j][1] != y {
                j += 1;
            }
            out[i][k] = j as u8; // j < POINT_COUNT <= 256
            k += 1;
        }
        i += 1;
    }
    out
};

/// Largest offset of a rotated pattern point from the keypoint: the rotation keeps the
/// norm (at most `BRIEF_RADIUS`; micromath's sine and cosine are within 0.002, which stretches
/// it by less than 0.3%), so both rounded offsets stay within `BRIEF_RADIUS` (checked for
/// every representable angle by the tests).
const REACH: i32 = BRIEF_RADIUS as i32;
/// Rows of the patch the box sums read: offsets `-(REACH + 1) ..= REACH + 1`.
const PATCH_ROWS: usize = 2 * BRIEF_RADIUS + 3;
/// Columns of the patch: offsets `-(REACH + 1) ..= REACH + 2` (one more, so that the three
/// pixels of a box are read as one 32-bit word).
const PATCH_COLS: usize = 2 * BRIEF_RADIUS + 4;

/// The rounding of a rotated pattern coordinate, `round(a * u - b * v)` in `f32` with
/// micromath's rounding (half away from zero), clamped to `±(BRIEF_RADIUS + 1)`: the
/// definition, which [`Rotation::coord`] reproduces in integers.
#[inline]
fn rotated_coord_f32(a: f32, b: f32, u: i8, v: i8) -> i32 {
    let r = F32Ext::round(a * f32::from(u) - b * f32::from(v));
    let bound = (BRIEF_RADIUS + 1) as f32;
    // Exact: an integer-valued f32 within ±14 after the clamp.
    r.clamp(-bound, bound) as i32
}

/// [`rotated_coord_f32`] out of line: the rare fallback of [`Rotation::coord`].
#[cold]
#[inline(never)]
fn rotated_coord_f32_cold(a: f32, b: f32, u: i8, v: i8) -> i32 {
    rotated_coord_f32(a, b, u, v)
}

/// Fixed-point bits of [`Rotation`]'s coefficients.
const Q: u32 = 24;
/// Margin in Q24 units around a rounding boundary inside which the fixed-point value does not
/// decide the rounding, and the `f32` definition is evaluated instead.
///
/// The fixed-point value `a_q * u - b_q * v` (coefficients truncated to Q24, so each off by
/// less than 2^-24) is within `(|u| + |v|) * 2^-24 <= 26 * 2^-24` of the exact real value
/// `a * u - b * v`; the `f32` evaluation (two products, a difference and the `+ 0.5` of the
/// rounding, each below 16 in magnitude and so off by at most 2^-21) is within 2^-19 = 32 *
/// 2^-24 of it. Away from the boundary by more than 58 units both round the same way; 256
/// leaves room.
const TOL_Q: i32 = 256;
/// Added before the shift: one half (the rounding) plus [`TOL_Q`], so that the fraction bits
/// of the sum are below `2 * TOL_Q` exactly when the value is within `TOL_Q` of a boundary.
const OFFSET_Q: i32 = (1 << (Q - 1)) + TOL_Q;
/// The fraction bits at or above `2 * TOL_Q`: all clear near a boundary.
const NEAR_MASK_Q: i32 = ((1 << Q) - 1) & !(2 * TOL_Q - 1);

/// The pattern rotation of one keypoint: `rx = round(c u - s v)`, `ry = round(s u + c v)`,
/// evaluated in Q24 integers, falling back to the `f32` definition ([`rotated_coord_f32`])
/// when the fixed-point value lies within [`TOL_Q`] of a rounding boundary, so that the result
/// is always that of the definition.
#[derive(Debug, Clone, Copy)]
struct Rotation {
    c: f32,
    s: f32,
    c_q: i32,
    s_q: i32,
}

impl Rotation {
    fn new(c: f32, s: f32) -> Self {
        // |c|, |s| <= 1.01 (micromath's sine and cosine are within 0.002 of the true ones), so
        // the products fit an i32; `as` truncates towards zero, off by less than 2^-24.
        let q = (1u32 << Q) as f32;
        Self {
            c,
            s,
            c_q: (c * q) as i32,
            s_q: (s * q) as i32,
        }
    }

    /// `round(a u - b v)` as [`rotated_coord_f32`], with `a_q`, `b_q` the Q24 values of `a`,
    /// `b`.
    #[inline(always)]
    fn coord(a: f32, b: f32, a_q: i32, b_q: i32, u: i8, v: i8) -> i32 {
        // |u|, |v| <= BRIEF_RADIUS: |a_q u| + |b_q v| < 2 * 1.01 * 2^24 * 13 < 2^29.
        let w = a_q * i32::from(u) - b_q * i32::from(v) + OFFSET_Q;
        if w & NEAR_MASK_Q == 0 {
            return rotated_coord_f32_cold(a, b, u, v);
        }
        // Not near a boundary, so adding TOL_Q did not carry into the integer part.
        w >> Q
    }

    /// The rotated offsets `(rx, ry)` of pattern point `(u, v)`.
    #[inline(always)]
    fn apply(&self, u: i8, v: i8) -> (i32, i32) {
        (
            Self::coord(self.c, self.s, self.c_q, self.s_q, u, v),
            // s u + c v = s u - (-c) v, in f32 as well (negation is exact).
            Self::coord(self.s, -self.c, self.s_q, -self.c_q, u, v),
        )
    }
}

/// The rows of the patch around `(x, y)` that the boxes of rotated points read, or `None`
/// when it does not fit.
#[inline]
fn patch_rows<'a>(
    img: &ImageView<'a>,
    x: usize,
    y: usize,
) -> Option<[&'a [u8; PATCH_COLS]; PATCH_ROWS]> {
    let reach = BRIEF_RADIUS + 1;
    let x0 = x.checked_sub(reach)?;
    let y0 = y.checked_sub(reach)?;
    let mut rows: [&[u8; PATCH_COLS]; PATCH_ROWS] = [&[0; PATCH_COLS]; PATCH_ROWS];
    for (r, row) in rows.iter_mut().enumerate() {
        *row = img.row(y0 + r)?.get(x0..x0 + PATCH_COLS)?.try_into().ok()?;
    }
    Some(rows)
}

/// Sum of the 3x3 box centred on offset `(rx, ry)` of the patch, 0 outside it (never for a
/// rotated pattern point).
///
/// Each row's three pixels come from one 32-bit word: its bytes 0 and 2 go to the two 16-bit
/// lanes of one sum, bytes 1 and 3 to another (Armv7E-M does each mask-and-add in one
/// `uxtab16`), and the box is byte 0 + byte 1 + byte 2 of the three rows together.
#[inline(always)]
fn box_at(rows: &[&[u8; PATCH_COLS]; PATCH_ROWS], rx: i32, ry: i32) -> u32 {
    const LAST: i32 = 2 * REACH;
    let (c, r) = (rx + REACH, ry + REACH);
    if !(0..=LAST).contains(&c) || !(0..=LAST).contains(&r) {
        return 0;
    }
    // Both in 0..=LAST now: lossless.
    let (Ok(c), Ok(r)) = (usize::try_from(c), usize::try_from(r)) else {
        return 0;
    };
    let (Some(r0), Some(r1), Some(r2)) = (rows.get(r), rows.get(r + 1), rows.get(r + 2)) else {
        return 0;
    };
    let (mut even, mut odd) = (0u32, 0u32);
    for row in [r0, r1, r2] {
        let w = row
            .get(c..c + 4)
            .and_then(|b| <[u8; 4]>::try_from(b).ok())
            .map_or(0, u32::from_le_bytes);
        even += w & 0x00FF_00FF;
        odd += (w >> 8) & 0x00FF_00FF;
    }
    // Lanes: even = (b0, b2), odd = (b1, b3), each at most 3 * 255.
    ((even + odd) & 0xFFFF) + (even >> 16)
}

/// Whether the rotated pattern around integer `(x, y)` fits inside a `width x height` image
/// (whatever the angle), that is, whether [`describe`] gives a descriptor there.
pub fn pattern_fits(width: usize, height: usize, x: usize, y: usize) -> bool {
    let margin = BRIEF_RADIUS + 2;
    x >= margin && y >= margin && x + margin < width && y + margin < height
}

/// The descriptor of the keypoint at integer `(x, y)` of `img` with orientation `angle`, or
/// `None` when the rotated pattern does not fit inside the image.
///
/// Each of the pattern's distinct points is rotated once, in fixed point (see `Rotation`),
/// and its box summed from the rows of the patch, sliced once; the bits then compare those
/// sums. The result is bit for bit that of the definition in the module doc.
pub fn describe(img: &ImageView<'_>, x: usize, y: usize, angle: I4F12) -> Option<Descriptor> {
    if !pattern_fits(img.width(), img.height(), x, y) {
        return None;
    }
    let a: f32 = angle.to_num();
    // micromath, explicitly: the same arithmetic on every target (and in unit tests).
    let rot = Rotation::new(F32Ext::cos(a), F32Ext::sin(a));
    let rows = patch_rows(img, x, y)?;
    // Indexed by u8, so no bounds checks; entries past POINT_COUNT stay 0 and are unused.
    let mut sums = [0u16; 256];
    for (sum, p) in sums.iter_mut().zip(POINTS.iter()) {
        let (rx, ry) = rot.apply(p[0], p[1]);
        // At most 9 * 255.
        *sum = u16::try_from(box_at(&rows, rx, ry) & 0xFFFF).unwrap_or(u16::MAX);
    }
    let mut d = [0u32; 8];
    for (word, pairs) in d.iter_mut().zip(PAIRS.chunks_exact(32)) {
        let mut bits = 0u32;
        for (bit, &[a, b]) in pairs.iter().enumerate() {
            bits |= u32::from(sums[usize::from(a)] < sums[usize::from(b)]) << bit;
        }
        *word = bits;
    }
    Some(Descriptor(d))
}

/// The descriptor of keypoint `k` on its own level of `pyramid` (its level-0 position mapped
/// to the nearest pixel of that level), or `None` when the pattern does not fit there.
pub fn describe_keypoint<F: FrameAccess>(
    pyramid: &Pyramid<'_, F>,
    k: &Keypoint,
) -> Option<Descriptor> {
    let level = usize::from(k.level);
    let img = pyramid.level(level)?;
    let (x, y) = pyramid.level_pixel(level, k.x, k.y)?;
    describe(&img, x, y, k.angle)
}

/// Whether [`describe_keypoint`] gives a descriptor for `k` (its pattern fits in its level).
pub fn keypoint_describable<F: FrameAccess>(pyramid: &Pyramid<'_, F>, k: &Keypoint) -> bool {
    let level = usize::from(k.level);
    let Some(img) = pyramid.level(level) else {
        return false;
    };
    pyramid
        .level_pixel(level, k.x, k.y)
        .is_some_and(|(x, y)| pattern_fits(img.width(), img.height(), x, y))
}

/// Sum of the 3x3 box around `(x, y)` (caller guarantees it is inside), for
/// [`describe_reference`].
#[cfg(test)]
fn box3(img: &ImageView<'_>, x: usize, y: usize) -> u32 {
    let mut s = 0u32;
    for yy in y - 1..=y + 1 {
        if let Some(r) = img.row(yy).and_then(|r| r.get(x - 1..=x + 1)) {
            s += r.iter().map(|&p| u32::from(p)).sum::<u32>();
        }
    }
    s
}

/// [`describe`] as defined in the module doc, directly: every rotated point in `f32`, every
/// box summed on its own (the reference the tests compare with).
#[cfg(test)]
fn describe_reference(img: &ImageView<'_>, x: usize, y: usize, angle: I4F12) -> Option<Descriptor> {
    let margin = BRIEF_RADIUS + 2;
    if x < margin || y < margin || x + margin >= img.width() || y + margin >= img.height() {
        return None;
    }
    let a: f32 = angle.to_num();
    let (s, c) = (F32Ext::sin(a), F32Ext::cos(a));
    let rot = |px: i8, py: i8| -> (usize, usize) {
        let (fx, fy) = (f32::from(px), f32::from(py));
        let rx = F32Ext::round(c * fx - s * fy);
        let ry = F32Ext::round(s * fx + c * fy);
        let bound = (BRIEF_RADIUS + 1) as f32;
        let (rx, ry) = (
            rx.clamp(-bound, bound) as i32,
            ry.clamp(-bound, bound) as i32,
        );
        (
            x.saturating_add_signed(rx as isize),
            y.saturating_add_signed(ry as isize),
        )
    };
    let mut d = [0u32; 8];
    for (i, p) in PATTERN.iter().enumerate() {
        let (ax, ay) = rot(p[0], p[1]);
        let (bx, by) = rot(p[2], p[3]);
        if box3(img, ax, ay) < box3(img, bx, by) {
            d[i / 32] |= 1 << (i % 32);
        }
    }
    Some(Descriptor(d))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pattern_is_inside_and_spread() {
        let r2 = (BRIEF_RADIUS * BRIEF_RADIUS) as i32;
        let mut far = 0;
        for p in PATTERN.iter() {
            for k in [0, 2] {
                let (x, y) = (i32::from(p[k]), i32::from(p[k + 1]));
                assert!(x * x + y * y <= r2);
                far += usize::from(x * x + y * y > 36);
            }
            assert!(p[0] != p[2] || p[1] != p[3]);
        }
        assert!(
            far > 100,
            "the pattern should reach beyond 6 px ({far} points)"
        );
    }

    #[test]
    fn distance_counts_bits() {
        let a = Descriptor([0; 8]);
        let mut b = a;
        b.0[3] = 0b1011;
        b.0[7] = u32::MAX;
        assert_eq!(a.distance(&b), 35);
        assert_eq!(b.distance(&b), 0);
    }

    #[test]
    fn fixed_point_rotation_is_the_f32_definition() {
        // Every representable angle (all I4F12 values) and every offset a pattern point can
        // have (the disc of radius BRIEF_RADIUS): the fixed-point rotation is the f32
        // definition, and stays within REACH.
        let mut fallbacks = 0;
        let mut checked = 0;
        for bits in i16::MIN..=i16::MAX {
            let a: f32 = I4F12::from_bits(bits).to_num();
            let rot = Rotation::new(F32Ext::cos(a), F32Ext::sin(a));
            for u in -REACH..=REACH {
                for v in -REACH..=REACH {
                    if u * u + v * v > REACH * REACH {
                        continue;
                    }
                    let (u, v) = (u as i8, v as i8);
                    let got = rot.apply(u, v);
                    let want = (
                        rotated_coord_f32(rot.c, rot.s, u, v),
                        rotated_coord_f32(rot.s, -rot.c, u, v),
                    );
                    assert_eq!(got, want, "angle {a} offset ({u}, {v})");
                    assert!(got.0.abs() <= REACH && got.1.abs() <= REACH);
                    let w = rot.c_q * i32::from(u) - rot.s_q * i32::from(v) + OFFSET_Q;
                    fallbacks += usize::from(w & NEAR_MASK_Q == 0);
                    checked += 1;
                }
            }
        }
        // The fallback is exercised, and rare.
        assert!(fallbacks > 100, "{fallbacks} fallbacks");
        assert!(fallbacks * 100 < checked, "{fallbacks} of {checked}");
    }

    #[test]
    fn describe_matches_the_reference() {
        let (w, h) = (64, 48);
        let mut state = 0x9E37_79B9u32;
        for round in 0..40 {
            let img: Vec<u8> = (0..w * h)
                .map(|i| {
                    state = xorshift(state);
                    // Smooth-ish in half the rounds (ties between boxes), noise in the rest.
                    if round % 2 == 0 {
                        ((i % w) * 3 + (i / w) * 2) as u8 ^ (state % 4) as u8
                    } else {
                        state as u8
                    }
                })
                .collect();
            let v = ImageView::packed(&img, w, h).unwrap();
            for k in 0..60 {
                let angle = I4F12::from_num(-3.2 + 0.107 * (k + round) as f32);
                for (x, y) in [(15, 15), (32, 24), (48, 32), (16, 32), (14, 20)] {
                    assert_eq!(
                        describe(&v, x, y, angle),
                        describe_reference(&v, x, y, angle),
                        "round {round} angle {angle} at ({x}, {y})"
                    );
                }
            }
        }
    }
}
