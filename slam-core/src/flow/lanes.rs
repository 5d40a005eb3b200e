//! The fixed-point inner loops of Lucas-Kanade on rows of a fixed, padded width.
//!
//! Every window row is `W` = 8, 16 or 24 `i16` samples (one to three 128-bit vectors: SSE or
//! NEON registers), the fewest whole vectors that hold the configured window (24 for the
//! default 21x21, at most [`WINDOW_COLS`]), and every template row `W + 8`; columns past the
//! window get zero gradients and so add nothing. With the
//! trip counts known at compile time, each loop below compiles to a few straight-line vector
//! instructions (`pmullw`, `pmulhw`, `pmaddwd` on x86; their NEON counterparts on AArch64)
//! with no bounds checks and no scalar remainder.
//!
//! Sample formats: image pixels are `u8`; horizontally interpolated rows are Q7 grey
//! (`a * (128 - fx) + b * fx`, at most 32,640); window samples, templates and gradients are
//! Q4 grey (1/16 grey level, at most 4080 in magnitude).

use crate::config::MAX_LK_WINDOW_RADIUS;

/// Samples per window row of the widest window (`2 * MAX_LK_WINDOW_RADIUS + 1` = 21) rounded
/// up to whole 8-lane vectors.
pub const WINDOW_COLS: usize = (2 * MAX_LK_WINDOW_RADIUS + 1).div_ceil(8) * 8;
/// Samples per template row: a window row plus the gradient's neighbours, in whole vectors.
pub const TEMPLATE_COLS: usize = WINDOW_COLS + 8;

/// Horizontal interpolation of one image row: `out[i] = row[i] * (128 - fx) + row[i + 1] *
/// fx` (Q7), for `fx` in `0..128`. `row` must hold at least `N + 1` pixels; otherwise `out`
/// is left as it is.
#[inline(always)]
pub fn horizontal<const N: usize>(row: &[u8], fx: i16, out: &mut [i16; N]) {
    let Some(src) = row.get(..=N) else { return };
    for (i, o) in out.iter_mut().enumerate() {
        let (a, b) = (i16::from(src[i]), i16::from(src[i + 1]));
        // A convex combination of two bytes: every term and the sum fit in i16.
        *o = (a << 7) + (b - a) * fx;
    }
}

/// Vertical interpolation of two horizontally interpolated rows into Q4 samples:
/// `((h0 >> 1) + ((h1 - h0) * fy8 >> 16) + 2) >> 2` with `fy8 = fy << 8` (`fy` in `0..128`),
/// a high-half multiply.
#[inline(always)]
pub fn vertical<const N: usize>(h0: &[i16; N], h1: &[i16; N], fy8: i16, out: &mut [i16; N]) {
    for ((o, &a), &b) in out.iter_mut().zip(h0).zip(h1) {
        // |h1 - h0| <= 32,640 and fy8 <= 32,512: the high half fits in i16.
        let p = ((i32::from(b - a) * i32::from(fy8)) >> 16) as i16;
        *o = ((a >> 1) + p + 2) >> 2;
    }
}

/// `(sum (t - j) * gx, sum (t - j) * gy)` over one window row of Q4 samples (each sum at most
/// `24 * 4080^2`, well inside `i32`).
#[inline(always)]
pub fn mismatch_dots<const W: usize>(
    t: &[i16; W],
    j: &[i16; W],
    gx: &[i16; W],
    gy: &[i16; W],
) -> (i32, i32) {
    let (mut sx, mut sy) = (0i32, 0i32);
    for i in 0..W {
        let d = i32::from(t[i] - j[i]); // both in 0..=4080
        sx += d * i32::from(gx[i]);
        sy += d * i32::from(gy[i]);
    }
    (sx, sy)
}

/// [`horizontal`], [`vertical`] and [`mismatch_dots`] of one window row in a single pass, for
/// scalar cores: `row` is the image row below the one `h_above` was interpolated from. Each
/// sample is interpolated horizontally (`h`), vertically between `h_above` and `h`, and its
/// mismatch accumulated, with the same arithmetic as the three kernels; `h_above` becomes this
/// row's `h`. No window row is stored and no row buffer is swapped, which on a core without
/// vectors costs as much as the arithmetic. `row` must hold at least `W + 1` pixels; otherwise
/// nothing changes and the sums are 0.
#[inline(always)]
pub fn mismatch_row_fused<const W: usize>(
    row: &[u8],
    (fx, fy8): (i16, i16),
    h_above: &mut [i16; W],
    (t, gx, gy): (&[i16; W], &[i16; W], &[i16; W]),
) -> (i32, i32) {
    let Some(src) = row.get(..=W) else {
        return (0, 0);
    };
    let (mut sx, mut sy) = (0i32, 0i32);
    for i in 0..W {
        let (a, b) = (i16::from(src[i]), i16::from(src[i + 1]));
        let h = (a << 7) + (b - a) * fx;
        let above = h_above[i];
        h_above[i] = h;
        // As in `vertical`: the high half fits in i16.
        let p = ((i32::from(h - above) * i32::from(fy8)) >> 16) as i16;
        let j = ((above >> 1) + p + 2) >> 2;
        let d = i32::from(t[i] - j);
        sx += d * i32::from(gx[i]);
        sy += d * i32::from(gy[i]);
    }
    (sx, sy)
}

/// `sum a * b` over one window row of Q4 samples, in `i32`.
#[inline(always)]
pub fn dot<const W: usize>(a: &[i16; W], b: &[i16; W]) -> i32 {
    let mut s = 0i32;
    for i in 0..W {
        s += i32::from(a[i]) * i32::from(b[i]);
    }
    s
}

/// Scharr gradients (Q4: the kernel's weights sum to 32) at the window positions of one
/// template row triple; the window sample `mid[i + 1]` goes to `t[i]`. The sum
/// `(3 (u2 - u0 + d2 - d0) + 10 (m2 - m0)) / 32` is split so that no partial sum leaves
/// `i16`: `3 * 2 * 4080 = 24,480`, halved, plus `5 * 4080`, is at most 32,640.
#[inline(always)]
pub fn scharr_row<const W: usize, const T: usize>(
    u: &[i16; T],
    m: &[i16; T],
    d: &[i16; T],
    gx: &mut [i16; W],
    gy: &mut [i16; W],
    t: &mut [i16; W],
) {
    // T >= W + 2 for every instantiation (see `lk.rs`), so the indices below stay inside.
    for i in 0..W.min(T.saturating_sub(2)) {
        gx[i] = (((3 * ((u[i + 2] - u[i]) + (d[i + 2] - d[i]))) >> 1) + 5 * (m[i + 2] - m[i])) >> 4;
        gy[i] =
            (((3 * ((d[i] - u[i]) + (d[i + 2] - u[i + 2]))) >> 1) + 5 * (d[i + 1] - u[i + 1])) >> 4;
        t[i] = m[i + 1];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lane kernels against plain integer arithmetic on every fraction.
    #[test]
    fn interpolation_matches_the_formula() {
        let row: [u8; TEMPLATE_COLS + 1] = core::array::from_fn(|i| (i * 37 % 256) as u8);
        let row2: [u8; TEMPLATE_COLS + 1] = core::array::from_fn(|i| (255 - i * 11 % 256) as u8);
        for f in 0..128i16 {
            let (mut h0, mut h1, mut out) = (
                [0i16; TEMPLATE_COLS],
                [0; TEMPLATE_COLS],
                [0; TEMPLATE_COLS],
            );
            horizontal(&row, f, &mut h0);
            horizontal(&row2, f, &mut h1);
            vertical(&h0, &h1, f << 8, &mut out);
            for i in 0..TEMPLATE_COLS {
                let (a, b) = (i32::from(row[i]), i32::from(row[i + 1]));
                let (c, e) = (i32::from(row2[i]), i32::from(row2[i + 1]));
                let f = i32::from(f);
                let (x0, x1) = (a * (128 - f) + b * f, c * (128 - f) + e * f);
                assert_eq!(i32::from(h0[i]), x0);
                let j6 = (x0 >> 1) + (((x1 - x0) * (f << 8)) >> 16);
                assert_eq!(i32::from(out[i]), (j6 + 2) >> 2);
                // Within half a Q4 step and a bit of the exact bilinear value.
                let exact = f64::from(x0 * (128 - f) + x1 * f) / 16384.0 * 16.0;
                assert!(
                    (f64::from(out[i]) - exact).abs() <= 0.75,
                    "{} {exact}",
                    out[i]
                );
            }
        }
        // A row too short leaves the output alone.
        let mut o = [7i16; WINDOW_COLS];
        horizontal(&row[..WINDOW_COLS], 3, &mut o);
        assert!(o.iter().all(|&v| v == 7));
    }

    /// The scalar cores' fused row against horizontal, vertical and mismatch_dots in turn:
    /// the same sums and the same carried row, bit for bit, for every fraction pair's class.
    fn fused_matches_composed<const W: usize>() {
        let rows: [[u8; 26]; 3] =
            core::array::from_fn(|r| core::array::from_fn(|i| ((i * 37 + r * 101) % 256) as u8));
        let t: [i16; W] = core::array::from_fn(|i| (i as i16 * 173) % 4081);
        let gx: [i16; W] = core::array::from_fn(|i| (i as i16 * 331) % 8161 - 4080);
        let gy: [i16; W] = core::array::from_fn(|i| 4080 - (i as i16 * 59) % 8161);
        for fx in (0..128i16).step_by(5) {
            for fy in (0..128i16).step_by(3) {
                let mut above = [0i16; W];
                horizontal(&rows[0], fx, &mut above);
                let mut carried = above;
                for row in &rows[1..] {
                    let mut h = [0i16; W];
                    let mut j = [0i16; W];
                    horizontal(row, fx, &mut h);
                    vertical(&above, &h, fy << 8, &mut j);
                    let composed = mismatch_dots(&t, &j, &gx, &gy);
                    let fused =
                        mismatch_row_fused(row, (fx, fy << 8), &mut carried, (&t, &gx, &gy));
                    assert_eq!(fused, composed, "W {W} fx {fx} fy {fy}");
                    assert_eq!(carried, h);
                    above = h;
                }
            }
        }
        // A row too short: nothing changes.
        let mut carried = [5i16; W];
        assert_eq!(
            mismatch_row_fused(&rows[0][..W], (3, 7 << 8), &mut carried, (&t, &gx, &gy)),
            (0, 0)
        );
        assert!(carried.iter().all(|&v| v == 5));
    }

    #[test]
    fn fused_row_matches_the_three_kernels() {
        fused_matches_composed::<7>();
        fused_matches_composed::<8>();
        fused_matches_composed::<24>();
    }

    #[test]
    fn dots_and_gradients_match_the_formula() {
        let t: [i16; WINDOW_COLS] = core::array::from_fn(|i| (i as i16 * 173) % 4081);
        let j: [i16; WINDOW_COLS] = core::array::from_fn(|i| 4080 - (i as i16 * 97) % 4081);
        let gx: [i16; WINDOW_COLS] = core::array::from_fn(|i| (i as i16 * 331) % 8161 - 4080);
        let gy: [i16; WINDOW_COLS] = core::array::from_fn(|i| 4080 - (i as i16 * 59) % 8161);
        let (sx, sy) = mismatch_dots(&t, &j, &gx, &gy);
        let ex: i64 = (0..WINDOW_COLS)
            .map(|i| i64::from(t[i] - j[i]) * i64::from(gx[i]))
            .sum();
        let ey: i64 = (0..WINDOW_COLS)
            .map(|i| i64::from(t[i] - j[i]) * i64::from(gy[i]))
            .sum();
        assert_eq!((i64::from(sx), i64::from(sy)), (ex, ey));
        let ed: i64 = (0..WINDOW_COLS)
            .map(|i| i64::from(gx[i]) * i64::from(gy[i]))
            .sum();
        assert_eq!(i64::from(dot(&gx, &gy)), ed);
        // Extreme template rows: the split Scharr sum equals the direct one.
        let u: [i16; TEMPLATE_COLS] = core::array::from_fn(|i| if i % 3 == 0 { 4080 } else { 0 });
        let m: [i16; TEMPLATE_COLS] = core::array::from_fn(|i| if i % 2 == 0 { 0 } else { 4080 });
        let d: [i16; TEMPLATE_COLS] = core::array::from_fn(|i| if i % 5 < 2 { 4080 } else { 0 });
        let (mut ga, mut gb, mut tv) = ([0i16; WINDOW_COLS], [0; WINDOW_COLS], [0; WINDOW_COLS]);
        scharr_row(&u, &m, &d, &mut ga, &mut gb, &mut tv);
        for i in 0..WINDOW_COLS {
            let (u, m, d) = (
                |k: usize| i32::from(u[i + k]),
                |k: usize| i32::from(m[i + k]),
                |k: usize| i32::from(d[i + k]),
            );
            let dx = 3 * (u(2) - u(0)) + 10 * (m(2) - m(0)) + 3 * (d(2) - d(0));
            let dy = 3 * (d(0) - u(0)) + 10 * (d(1) - u(1)) + 3 * (d(2) - u(2));
            assert!((i32::from(ga[i]) - dx / 32).abs() <= 1, "{} {}", ga[i], dx);
            assert!((i32::from(gb[i]) - dy / 32).abs() <= 1, "{} {}", gb[i], dy);
            assert_eq!(tv[i], m(1) as i16);
        }
    }
}
