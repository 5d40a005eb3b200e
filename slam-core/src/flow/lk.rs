//! Pyramidal Lucas-Kanade point tracking (Bouguet's pyramidal scheme, as in OpenCV's
//! `calcOpticalFlowPyrLK`), in fixed point.
//!
//! For each point, coarse to fine over the levels both pyramids share: the template window of
//! the previous frame is sampled once per level around the point, by separable bilinear
//! interpolation in `i16` (fractions in Q7, intensities kept in Q4, 1/16 grey level); its
//! Scharr gradients (also Q4, `i16`) give the 2x2 normal matrix `G`. Window rows are padded to
//! 24 samples (three 8-lane vectors) with zero gradients in the padding, so every inner loop
//! has a fixed trip count and vectorises without a scalar remainder (see `lanes.rs`); on cores
//! without vectors a 7x7 window takes rows of exactly 7 and each window row is sampled and
//! compared in one pass (`mismatch_row_fused` in `lanes.rs`), with the same integers. Then up to `max_iterations` Gauss-Newton steps: sample the
//! next frame's window at the current estimate, accumulate the mismatch vector
//! `b = sum (T - J) * grad T` (row sums in `i32`, totals in `i64`), and move by `G^-1 b`
//! (solved exactly in `i128`, the result in Q16 pixels). Iteration stops when the step is
//! shorter than `epsilon_px` (`coarse_epsilon_px` on the levels above 0), or when a step
//! undoes the previous one (then half of it is taken back, as OpenCV does). The estimate moves
//! to the next finer level by
//! `x_{l-1} = (x_l + 0.5) / s - 0.5`.
//!
//! Window pixels outside the image replicate the border. A point is lost when its window's
//! smaller gradient eigenvalue per pixel is under `min_eigen_per_px` at level 0, when it
//! leaves the image, or when the forward-backward check fails: the point tracked back from
//! its new position must land within `forward_backward_px` of where it started.
//!
//! The parameters and their defaults are in [`LkConfig`].

use fixed::types::I16F16;

use crate::config::{LkConfig, MAX_LK_WINDOW_RADIUS, VECTOR_TARGET};
use crate::geometry::Point2;
use crate::image::pyramid::level_scale_q16;
use crate::image::{FrameAccess, ImageView, Pyramid};
use crate::Error;

use super::lanes::{self, TEMPLATE_COLS};

/// Rows of the largest window.
const MAX_WINDOW_ROWS: usize = 2 * MAX_LK_WINDOW_RADIUS + 1;
/// Rows of the largest template (the window plus one row each side for the gradients).
const MAX_TEMPLATE_ROWS: usize = MAX_WINDOW_ROWS + 2;

/// Why a point was or was not tracked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum TrackStatus {
    /// Tracked; the position is valid.
    Tracked,
    /// The point or its estimate left the image.
    OutOfImage,
    /// Too little texture in the window at level 0 (small gradient eigenvalue).
    LowTexture,
    /// Tracked back, the point did not return to where it started.
    ForwardBackward,
}

/// A tracked position and its status.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TrackedPoint {
    /// Position in the next frame, level-0 pixels (meaningful only when tracked).
    pub position: Point2,
    /// The outcome.
    pub status: TrackStatus,
}

/// Bilinear interpolation in `i16` lanes ([`lanes`]). A Q16 position's fractions are cut
/// to Q7 (`fx`, `fy` in `0..128`). Each image row is first interpolated horizontally,
/// `h = a * (128 - fx) + b * fx` (Q7 grey, at most 32,640, so exact in `i16`); two such rows
/// then give `j = (h0 >> 1) + ((h1 - h0) * (fy << 8)) >> 16` (Q6, a high-half multiply) and
/// the sample `(j + 2) >> 2` (Q4, 1/16 grey level, at most 4080). The template and the
/// moving window use the same arithmetic, so their rounding agrees.
#[derive(Clone, Copy)]
struct Bilinear {
    /// Horizontal fraction, Q7.
    fx: i16,
    /// Vertical fraction shifted for the high-half multiply: `fy << 8`.
    fy8: i16,
}

impl Bilinear {
    fn new(x_q16: i32, y_q16: i32) -> Self {
        // Both fractions are in 0..128, so the casts are exact.
        let fx = ((x_q16 & 0xFFFF) >> 9) as i16;
        let fy = ((y_q16 & 0xFFFF) >> 9) as i16;
        Self { fx, fy8: fy << 8 }
    }
}

/// Samples `out.len()` rows of `N` samples whose top-left sample is at `(x + off, y + off)`
/// for the Q16 position `(x, y)` (row-major, Q4). Pixels outside the image replicate the
/// border: rows and columns are clamped, then the same arithmetic runs on the clamped pixels.
fn sample_block<const N: usize>(
    img: &ImageView<'_>,
    x_q16: i32,
    y_q16: i32,
    off: i32,
    out: &mut [[i16; N]],
) {
    let bl = Bilinear::new(x_q16, y_q16);
    let x0 = (x_q16 >> 16).saturating_add(off);
    let y0 = (y_q16 >> 16).saturating_add(off);
    let (iw, ih) = (img.width(), img.height());
    let (Some(lastx), Some(lasty)) = (iw.checked_sub(1), ih.checked_sub(1)) else {
        return;
    };
    let x_first = usize::try_from(x0).ok().filter(|&x| x + N < iw);
    // Columns clamped to the image, used only when the block crosses the left or right edge.
    let mut seg = [0u8; TEMPLATE_COLS + 1];
    let mut line = |k: usize, h: &mut [i16; N]| {
        let y = i64::from(y0) + i64::try_from(k).unwrap_or(0);
        let y = usize::try_from(y.max(0)).unwrap_or(0).min(lasty);
        let Some(row) = img.row(y) else { return };
        match x_first {
            Some(xs) => lanes::horizontal(row.get(xs..).unwrap_or(&[]), bl.fx, h),
            None => {
                for (i, v) in seg.iter_mut().enumerate().take(N + 1) {
                    let x = i64::from(x0) + i64::try_from(i).unwrap_or(0);
                    let x = usize::try_from(x.max(0)).unwrap_or(0).min(lastx);
                    *v = row.get(x).copied().unwrap_or(0);
                }
                lanes::horizontal(&seg, bl.fx, h);
            }
        }
    };
    let (mut h0, mut h1) = ([0i16; N], [0i16; N]);
    line(0, &mut h0);
    for (k, dst) in out.iter_mut().enumerate() {
        line(k + 1, &mut h1);
        lanes::vertical(&h0, &h1, bl.fy8, dst);
        core::mem::swap(&mut h0, &mut h1);
    }
}

/// A window's template rows, then its x and y gradient rows.
type WindowRows<'a, const W: usize> = (&'a [[i16; W]], &'a [[i16; W]], &'a [[i16; W]]);

/// The mismatch vector `b = sum (T - J) * (gx, gy)` of the window `J` (radius `r`) sampled
/// from `img` at the Q16 position `(x, y)`, for the template rows `t` and gradient rows `gx`,
/// `gy` (zero in the padding columns, so padding adds nothing). When the window lies inside
/// the image, `J` is interpolated row by row on the fly from contiguous image rows: in one
/// pass per row when `fused` (see [`FUSED_ROWS`]), else by the three row kernels in turn; both
/// give the same sums.
fn mismatch<const W: usize>(
    img: &ImageView<'_>,
    (x_q16, y_q16): (i32, i32),
    r: usize,
    (t, gx, gy): WindowRows<'_, W>,
    fused: bool,
) -> (i64, i64) {
    let ri = i32::try_from(r).unwrap_or(0);
    let x0 = usize::try_from((x_q16 >> 16).saturating_sub(ri)).ok();
    let y0 = usize::try_from((y_q16 >> 16).saturating_sub(ri)).ok();
    let rows = t.len().min(gx.len()).min(gy.len());
    let (mut bx, mut by) = (0i64, 0i64);
    let inside = |xs: usize, ys: usize| xs + W < img.width() && ys + rows < img.height();
    if let Some((xs, ys)) = x0.zip(y0).filter(|&(x, y)| inside(x, y)) {
        let bl = Bilinear::new(x_q16, y_q16);
        let line = |y: usize| img.row(y).and_then(|r| r.get(xs..));
        let (mut h0, mut h1, mut j) = ([0i16; W], [0i16; W], [0i16; W]);
        lanes::horizontal(line(ys).unwrap_or(&[]), bl.fx, &mut h0);
        if fused {
            for (k, ((tr, gxr), gyr)) in t.iter().zip(gx).zip(gy).enumerate() {
                let row = line(ys + k + 1).unwrap_or(&[]);
                let (sx, sy) =
                    lanes::mismatch_row_fused(row, (bl.fx, bl.fy8), &mut h0, (tr, gxr, gyr));
                bx += i64::from(sx);
                by += i64::from(sy);
            }
            return (bx, by);
        }
        for (k, ((tr, gxr), gyr)) in t.iter().zip(gx).zip(gy).enumerate() {
            lanes::horizontal(line(ys + k + 1).unwrap_or(&[]), bl.fx, &mut h1);
            lanes::vertical(&h0, &h1, bl.fy8, &mut j);
            let (sx, sy) = lanes::mismatch_dots(tr, &j, gxr, gyr);
            bx += i64::from(sx);
            by += i64::from(sy);
            core::mem::swap(&mut h0, &mut h1);
        }
        return (bx, by);
    }
    let mut j_win = [[0i16; W]; MAX_WINDOW_ROWS];
    let j_win = &mut j_win[..rows.min(MAX_WINDOW_ROWS)];
    sample_block(img, x_q16, y_q16, -ri, j_win);
    for (((jr, tr), gxr), gyr) in j_win.iter().zip(t).zip(gx).zip(gy) {
        let (sx, sy) = lanes::mismatch_dots(tr, jr, gxr, gyr);
        bx += i64::from(sx);
        by += i64::from(sy);
    }
    (bx, by)
}

/// Maps a level-0 position to level `l`: `(x + 0.5) * s^l - 0.5`, in Q16.
fn to_level(p: i32, s_q16: i64) -> i32 {
    let v = (((i64::from(p) + 32_768) * s_q16) >> 16) - 32_768;
    i32::try_from(v).unwrap_or(if v > 0 { i32::MAX } else { i32::MIN })
}

/// Maps a position of level `l` to level `l - 1`: `(x + 0.5) / s - 0.5`, in Q16.
fn to_finer(p: i32, s_q16: i64) -> i32 {
    let v = ((i64::from(p) + 32_768) << 16) / s_q16.max(1) - 32_768;
    i32::try_from(v).unwrap_or(if v > 0 { i32::MAX } else { i32::MIN })
}

/// `x^2 + y^2` for `|x|, |y| < 2^32` (both callers' bound), in `u64`: each square is exact,
/// and so is the sum up to 2^64 - 1, where it saturates. In `i64`, `x * x + y * y` already
/// overflows at `|x| = |y| = 2^31` (2^62 + 2^62 = 2^63).
#[inline]
fn squared_length(x: i64, y: i64) -> u64 {
    let (x, y) = (x.unsigned_abs(), y.unsigned_abs());
    (x * x).saturating_add(y * y)
}

/// Result of tracking on one level.
enum LevelOutcome {
    /// The estimate after iterating.
    Moved(i32, i32),
    /// Too little texture: the estimate is left as it was.
    LowTexture,
}

/// Bits of the largest entry of a normalised [`NormalMatrix`].
const NORMAL_BITS: u32 = 22;

/// The 2x2 normal matrix `G = [a b; b c]`, scaled by `2^-shift` so that every entry is under
/// `2^NORMAL_BITS`, with its determinant.
#[derive(Clone, Copy)]
struct NormalMatrix {
    a: i64,
    b: i64,
    c: i64,
    det: i64,
    shift: u32,
}

impl NormalMatrix {
    /// Normalises `[a b; b c]` (`a, c >= 0`); `None` for negative diagonals.
    fn new(a: i64, b: i64, c: i64) -> Option<Self> {
        if a < 0 || c < 0 {
            return None;
        }
        let top = a.max(c).max(b.saturating_abs());
        let shift = (64 - top.leading_zeros()).saturating_sub(NORMAL_BITS);
        let (a, b, c) = (a >> shift, b >> shift, c >> shift);
        Some(Self {
            a,
            b,
            c,
            det: a * c - b * b,
            shift,
        })
    }

    /// Twice the smaller eigenvalue, in the scaled units: `a + c - sqrt((a - c)^2 + 4 b^2)`.
    fn lambda_min_x2(&self) -> i64 {
        let disc = ((self.a - self.c) * (self.a - self.c) + 4 * self.b * self.b).unsigned_abs();
        (self.a + self.c) - i64::try_from(disc.isqrt()).unwrap_or(i64::MAX)
    }

    /// The Gauss-Newton step `G^-1 (bx, by)` in Q16 pixels, clamped to +-2^14 pixels. Needs
    /// `det > 0`.
    fn step_q16(&self, bx: i64, by: i64) -> (i64, i64) {
        // b scaled like G; clamped so that the products below cannot overflow (a larger b
        // means a step far outside any image anyway).
        let lim = 1i64 << 38;
        let (bx, by) = (
            (bx >> self.shift).clamp(-lim, lim),
            (by >> self.shift).clamp(-lim, lim),
        );
        let det = self.det.max(1);
        // |num| < 2^23 * 2^38 = 2^61.
        let solve = |num: i64| -> i64 {
            let q = if num.unsigned_abs() < (1 << 46) {
                (num << 16) / det
            } else {
                (num / det).saturating_mul(65_536)
            };
            q.clamp(-(1 << 30), 1 << 30)
        };
        (
            solve(self.c * bx - self.b * by),
            solve(self.a * by - self.b * bx),
        )
    }
}

/// Iterates Lucas-Kanade on one level: template around `(px, py)` in `prev`, estimate starting
/// at `(nx, ny)` in `next` (all Q16 level pixels).
#[allow(clippy::too_many_arguments)]
fn track_level<const W: usize, const T: usize, const R: usize, const RT: usize>(
    prev: &ImageView<'_>,
    next: &ImageView<'_>,
    px: i32,
    py: i32,
    mut nx: i32,
    mut ny: i32,
    cfg: &LkConfig,
    epsilon: I16F16,
) -> LevelOutcome {
    let r = cfg.window_radius.min(MAX_LK_WINDOW_RADIUS);
    let side = 2 * r + 1;
    let n = side * side;
    let ri = i32::try_from(r).unwrap_or(0);
    // Arrays of the instantiation's rows only (`level_tracker` picks one whose `R` holds the
    // window): every array is zeroed on each call, and on a scalar core that costs an
    // instruction per word.
    let mut template = [[0i16; T]; RT];
    let mut gx = [[0i16; W]; R];
    let mut gy = [[0i16; W]; R];
    let mut t_win = [[0i16; W]; R];
    let (Some(template), Some(gx), Some(gy), Some(t_win)) = (
        template.get_mut(..side + 2),
        gx.get_mut(..side),
        gy.get_mut(..side),
        t_win.get_mut(..side),
    ) else {
        // Not reached: `level_tracker`'s instantiations hold their windows.
        return LevelOutcome::LowTexture;
    };
    sample_block(prev, px, py, -ri - 1, template);
    // Scharr gradients of the template over the window (Q4), zero past the window's width.
    let (mut a, mut b, mut c) = (0i64, 0i64, 0i64);
    for (((rows, gxr), gyr), tr) in template
        .windows(3)
        .zip(gx.iter_mut())
        .zip(gy.iter_mut())
        .zip(t_win.iter_mut())
    {
        let [up, mid, down] = rows else { break };
        lanes::scharr_row(up, mid, down, gxr, gyr, tr);
        gxr[side..].fill(0);
        gyr[side..].fill(0);
        a += i64::from(lanes::dot(gxr, gxr));
        b += i64::from(lanes::dot(gxr, gyr));
        c += i64::from(lanes::dot(gyr, gyr));
    }
    // G in Q8 grey^2 / px^2 (Q4 gradients). Scaled down by 2^shift so that its entries stay
    // under 2^NORMAL_BITS: then every product below fits in i64, which a 32-bit core divides
    // in software far faster than i128. A common scale of G and b leaves the step unchanged.
    let Some(g) = NormalMatrix::new(a, b, c) else {
        return LevelOutcome::LowTexture;
    };
    // Smaller eigenvalue: lambda_min / 256 / n < threshold  <=>
    // lambda_min_x2 * 2^shift * 128 < threshold_bits * n.
    let thr = i64::from(cfg.min_eigen_per_px.to_bits().max(0));
    let n64 = i64::try_from(n).unwrap_or(i64::MAX);
    if g.lambda_min_x2().saturating_mul(128) < (thr.saturating_mul(n64) >> g.shift) {
        return LevelOutcome::LowTexture;
    }
    if g.det <= 0 {
        return LevelOutcome::LowTexture;
    }
    let eps = i64::from(epsilon.to_bits().max(0));
    let eps2 = eps * eps;
    let mut prev_step = (0i64, 0i64);
    for it in 0..cfg.max_iterations {
        let (bx, by) = mismatch(next, (nx, ny), r, (t_win, gx, gy), FUSED_ROWS);
        let (sx, sy) = g.step_q16(bx, by);
        nx = nx.saturating_add(i32::try_from(sx).unwrap_or(0));
        ny = ny.saturating_add(i32::try_from(sy).unwrap_or(0));
        if sx * sx + sy * sy < eps2 {
            break;
        }
        // A step that undoes the previous one: settle in the middle and stop. Steps are
        // clamped to 2^30, so the sum is at most 2^31 an axis and its squared length, up to
        // 2^63, needs u64 (in i64 it overflowed with both axes at 2^31).
        if it > 0 && squared_length(sx + prev_step.0, sy + prev_step.1) < eps2.unsigned_abs() {
            nx = nx.saturating_sub(i32::try_from(sx / 2).unwrap_or(0));
            ny = ny.saturating_sub(i32::try_from(sy / 2).unwrap_or(0));
            break;
        }
        prev_step = (sx, sy);
    }
    LevelOutcome::Moved(nx, ny)
}

/// One level's tracker, monomorphised for the window and template row widths.
type LevelTracker =
    fn(&ImageView<'_>, &ImageView<'_>, i32, i32, i32, i32, &LkConfig, I16F16) -> LevelOutcome;

/// Whether a window row inside the image is interpolated and compared in one pass
/// (`lanes::mismatch_row_fused`) rather than by the horizontal, vertical and dot kernels in
/// turn, which carry the interpolated rows in two swapped buffers. Same integers either way;
/// the instructions per 640x480 frame of the host configuration (10 frames of room-static,
/// median): on the Cortex-A53 (QEMU) 117.8 M separate, 88.9 M fused; on x86-64 (callgrind)
/// 95.8 M separate, 113.6 M fused. On the Cortex-M7 fused is 3.5% fewer (`docs/decisions.md`).
const FUSED_ROWS: bool = !cfg!(target_arch = "x86_64");

/// The level tracker for a window `side` samples wide. With vectors: rows of 8, 16 or 24
/// samples (whole vectors), the fewest that hold the window, and templates one vector wider,
/// for the gradients' neighbours. On scalar cores (Cortex-M) every lane is an instruction, so
/// the embedded profile's 7x7 window gets rows of exactly 7 samples and templates of 9 (the
/// window and its two neighbours), which compute the same values with less work: the padding
/// lanes only ever add zeros.
fn level_tracker(side: usize) -> LevelTracker {
    if side == 7 && !VECTOR_TARGET {
        return track_level::<7, 9, 7, 9>;
    }
    match side.div_ceil(8) {
        1 => track_level::<8, 16, 8, 10>,
        2 => track_level::<16, 24, 16, 18>,
        _ => track_level::<24, 32, MAX_WINDOW_ROWS, MAX_TEMPLATE_ROWS>,
    }
}

/// Tracks one point from `prev` to `next` starting at the level-0 estimate `guess`, without the
/// forward-backward check.
pub fn track_point<F: FrameAccess>(
    prev: &Pyramid<'_, F>,
    next: &Pyramid<'_, F>,
    cfg: &LkConfig,
    point: Point2,
    guess: Point2,
) -> TrackedPoint {
    let levels = prev.levels().min(next.levels());
    let scale = prev.scale();
    let lost = |status| TrackedPoint {
        position: guess,
        status,
    };
    let (p0x, p0y) = (point.x.to_bits(), point.y.to_bits());
    let level_tracker = level_tracker(2 * cfg.window_radius.min(MAX_LK_WINDOW_RADIUS) + 1);
    let mut nx = 0;
    let mut ny = 0;
    for l in (0..levels).rev() {
        let (Some(pi), Some(ni)) = (prev.level(l), next.level(l)) else {
            return lost(TrackStatus::OutOfImage);
        };
        let s = i64::from(level_scale_q16(scale, l));
        let (px, py) = (to_level(p0x, s), to_level(p0y, s));
        if l == levels - 1 {
            nx = to_level(guess.x.to_bits(), s);
            ny = to_level(guess.y.to_bits(), s);
        }
        // Above level 0 the estimate only has to land where the next level converges.
        let epsilon = if l > 0 {
            cfg.coarse_epsilon_px
        } else {
            cfg.epsilon_px
        };
        match level_tracker(&pi, &ni, px, py, nx, ny, cfg, epsilon) {
            LevelOutcome::Moved(x, y) => {
                nx = x;
                ny = y;
            }
            LevelOutcome::LowTexture if l == 0 => return lost(TrackStatus::LowTexture),
            LevelOutcome::LowTexture => {}
        }
        if l > 0 {
            let s_step = i64::from(scale.to_bits());
            nx = to_finer(nx, s_step);
            ny = to_finer(ny, s_step);
        }
    }
    let Some(base) = next.level(0) else {
        return lost(TrackStatus::OutOfImage);
    };
    let (w, h) = (
        i64::try_from(base.width()).unwrap_or(0) << 16,
        i64::try_from(base.height()).unwrap_or(0) << 16,
    );
    let half = 1 << 15;
    let inside = |v: i32, lim: i64| i64::from(v) >= -half && i64::from(v) < lim - half;
    if !inside(nx, w) || !inside(ny, h) {
        return lost(TrackStatus::OutOfImage);
    }
    TrackedPoint {
        position: Point2::new(I16F16::from_bits(nx), I16F16::from_bits(ny)),
        status: TrackStatus::Tracked,
    }
}

/// Tracks `points` from `prev` to `next`, writing one result per point into `out`, and returns
/// how many were tracked. `guesses`, when given, are the starting estimates (for example a
/// constant-velocity prediction); otherwise each point starts where it was. Every tracked point
/// passes the forward-backward check unless `cfg.forward_backward_px` is 0.
///
/// Fails when `out` (or `guesses`) is shorter than `points`, or the pyramids differ in size.
pub fn track_points<F: FrameAccess>(
    prev: &Pyramid<'_, F>,
    next: &Pyramid<'_, F>,
    cfg: &LkConfig,
    points: &[Point2],
    guesses: Option<&[Point2]>,
    out: &mut [TrackedPoint],
) -> Result<usize, Error> {
    if out.len() < points.len() || guesses.is_some_and(|g| g.len() < points.len()) {
        return Err(Error::BadParameter(
            "track_points: output or guesses shorter than points",
        ));
    }
    if prev.level_size(0) != next.level_size(0) {
        return Err(Error::SizeMismatch);
    }
    if cfg.window_radius == 0 || cfg.window_radius > MAX_LK_WINDOW_RADIUS {
        return Err(Error::BadParameter("lk.window_radius must be in 1..=10"));
    }
    let fb = i64::from(cfg.forward_backward_px.to_bits().max(0));
    let mut tracked = 0;
    for (i, (p, o)) in points.iter().zip(out.iter_mut()).enumerate() {
        let guess = guesses.and_then(|g| g.get(i)).copied().unwrap_or(*p);
        let mut t = track_point(prev, next, cfg, *p, guess);
        if t.status == TrackStatus::Tracked && fb > 0 {
            let back = track_point(next, prev, cfg, t.position, *p);
            let dx = i64::from(back.position.x.to_bits()) - i64::from(p.x.to_bits());
            let dy = i64::from(back.position.y.to_bits()) - i64::from(p.y.to_bits());
            // |dx|, |dy| < 2^32: the squared distance can pass i64::MAX (see squared_length).
            if back.status != TrackStatus::Tracked
                || squared_length(dx, dy) > fb.unsigned_abs().pow(2)
            {
                t.status = TrackStatus::ForwardBackward;
            }
        }
        if t.status == TrackStatus::Tracked {
            tracked += 1;
        }
        *o = t;
    }
    Ok(tracked)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(o: LevelOutcome) -> Option<(i32, i32)> {
        match o {
            LevelOutcome::Moved(x, y) => Some((x, y)),
            LevelOutcome::LowTexture => None,
        }
    }

    /// The fused row pass against the three row kernels, on every window width, inside the
    /// image and where the window crosses its border (both take the border path there).
    #[test]
    fn fused_and_separate_mismatch_agree() {
        const W: usize = 64;
        const H: usize = 48;
        let a: [u8; W * H] = core::array::from_fn(|i| ((i * 7919) % 251) as u8);
        let img = ImageView::new(&a, W, H, W).expect("view");
        fn rows<const N: usize>(seed: i16) -> [[i16; N]; MAX_WINDOW_ROWS] {
            core::array::from_fn(|r| {
                core::array::from_fn(|i| ((i as i16 + 3 * r as i16) * seed) % 4081 - 2040)
            })
        }
        fn check<const N: usize>(img: &ImageView<'_>, r: usize) {
            let side = 2 * r + 1;
            let (t, gx, gy) = (rows::<N>(173), rows::<N>(331), rows::<N>(59));
            let t = t.map(|row| row.map(|v| v.abs()));
            let win = (&t[..side], &gx[..side], &gy[..side]);
            for k in 0..400i32 {
                let (x, y) = (
                    (k * 40_503) % (70 << 16) - (3 << 16),
                    (k * 65_521) % (54 << 16) - (3 << 16),
                );
                let fused = mismatch(img, (x, y), r, win, true);
                let separate = mismatch(img, (x, y), r, win, false);
                assert_eq!(fused, separate, "N {N} r {r} at ({x}, {y})");
            }
        }
        check::<7>(&img, 3);
        check::<8>(&img, 3);
        check::<16>(&img, 7);
        check::<24>(&img, 10);
    }

    /// The scalar cores' exact 7x7 rows (7 samples, templates of 9) against the vector rows
    /// (8 and 16): the same estimates, bit for bit, inside the image, across its borders and
    /// for every fraction class, on a textured image pair shifted by a sub-pixel motion.
    #[test]
    fn exact_width_rows_match_vector_rows() {
        const W: usize = 64;
        const H: usize = 48;
        let texture = |x: usize, y: usize, dx: f32, dy: f32| -> u8 {
            let (xf, yf) = (x as f32 - dx, y as f32 - dy);
            let v = 128.0
                + 60.0 * (xf * 0.45).sin() * (yf * 0.31).cos()
                + 40.0 * ((xf + 2.0 * yf) * 0.17).sin();
            v.clamp(0.0, 255.0) as u8
        };
        let a: [u8; W * H] = core::array::from_fn(|i| texture(i % W, i / W, 0.0, 0.0));
        let b: [u8; W * H] = core::array::from_fn(|i| texture(i % W, i / W, 1.3, -0.7));
        let prev = ImageView::new(&a, W, H, W).expect("view");
        let next = ImageView::new(&b, W, H, W).expect("view");
        let cfg = LkConfig {
            window_radius: 3,
            ..LkConfig::default()
        };
        let (mut moved, mut compared) = (0, 0);
        for y in (0..H).step_by(3) {
            for x in (0..W).step_by(3) {
                let frac = i32::try_from((x * 7919 + y * 104_729) % 65_536).expect("frac");
                let px = (i32::try_from(x).expect("x") << 16) + frac;
                let py = (i32::try_from(y).expect("y") << 16) + (frac ^ 0x5a5a);
                let run = |level: LevelTracker| {
                    outcome(level(&prev, &next, px, py, px, py, &cfg, cfg.epsilon_px))
                };
                let exact = run(track_level::<7, 9, 7, 9>);
                let vector = run(track_level::<8, 16, 8, 10>);
                assert_eq!(exact, vector, "point ({x}, {y})");
                compared += 1;
                moved += usize::from(exact.is_some_and(|e| e != (px, py)));
            }
        }
        assert!(
            compared > 300 && moved > compared / 2,
            "{moved} of {compared} moved"
        );
    }

    /// The squared lengths that the iteration and the forward-backward check compare: exact
    /// where `i64` arithmetic overflowed (debug builds panicked there, release builds wrapped
    /// to a negative length, which passed every `<` test).
    #[test]
    fn squared_length_does_not_overflow() {
        assert_eq!(squared_length(3, -4), 25);
        assert_eq!(squared_length(0, 0), 0);
        // Two clamped steps of 2^30 in the same direction on both axes.
        let s = 1i64 << 31;
        assert_eq!(squared_length(s, -s), 1u64 << 63);
        assert!(squared_length(s, s) > 655 * 655);
        // The largest difference of two Q16 positions, on both axes: saturates.
        let d = i64::from(i32::MAX) - i64::from(i32::MIN);
        assert_eq!(squared_length(d, 0), (d as u64) * (d as u64));
        assert_eq!(squared_length(d, d), u64::MAX);
        assert!(squared_length(d, -d) > (1u64 << 62));
    }
}
