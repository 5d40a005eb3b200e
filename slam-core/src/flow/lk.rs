//! Pyramidal Lucas-Kanade point tracking (Bouguet's pyramidal scheme, as in OpenCV's
//! `calcOpticalFlowPyrLK`), in fixed point.
//!
//! For each point, coarse to fine over the levels both pyramids share: the template window of
//! the previous frame is sampled once per level around the point, with bilinear weights in Q8
//! and intensities kept in Q4 (1/16 grey level) as `i16`; its Scharr gradients (also Q4, `i16`)
//! give the 2x2 normal matrix `G`. Then up to `max_iterations` Gauss-Newton steps: sample the
//! next frame's window at the current estimate, accumulate the mismatch vector
//! `b = sum (T - J) * grad T` (row sums in `i32`, totals in `i64`), and move by `G^-1 b`
//! (solved exactly in `i128`, the result in Q16 pixels). Iteration stops when the step is
//! shorter than `epsilon_px`, or when a step undoes the previous one (then half of it is taken
//! back, as OpenCV does). The estimate moves to the next finer level by
//! `x_{l-1} = (x_l + 0.5) / s - 0.5`.
//!
//! Window pixels outside the image replicate the border. A point is lost when its window's
//! smaller gradient eigenvalue per pixel is under `min_eigen_per_px` at level 0, when it
//! leaves the image, or when the forward-backward check fails: the point tracked back from
//! its new position must land within `forward_backward_px` of where it started.
//!
//! The parameters and their defaults are in [`LkConfig`].

use fixed::types::I16F16;

use crate::config::{LkConfig, MAX_LK_WINDOW_RADIUS};
use crate::geometry::Point2;
use crate::image::pyramid::level_scale_q16;
use crate::image::{ImageView, Pyramid};
use crate::Error;

/// Side of the largest template (window plus one pixel for the gradients).
const MAX_TEMPLATE_SIDE: usize = 2 * MAX_LK_WINDOW_RADIUS + 3;
/// Side of the largest window.
const MAX_WINDOW_SIDE: usize = 2 * MAX_LK_WINDOW_RADIUS + 1;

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

/// Bilinear weights (Q8 each, products sum to 65536) for a Q16 position's fraction.
#[inline]
fn weights(x_q16: i32, y_q16: i32) -> [u32; 4] {
    let fx = ((x_q16 & 0xFFFF) >> 8).unsigned_abs();
    let fy = ((y_q16 & 0xFFFF) >> 8).unsigned_abs();
    [
        (256 - fx) * (256 - fy),
        fx * (256 - fy),
        (256 - fx) * fy,
        fx * fy,
    ]
}

/// Samples a `(2h + 1)^2` window centred on the Q16 position `(x, y)` into `out` (row-major,
/// Q4 intensities). Pixels outside the image replicate the border.
fn sample_window(img: &ImageView<'_>, x_q16: i32, y_q16: i32, h: usize, out: &mut [i16]) {
    let side = 2 * h + 1;
    let w = weights(x_q16, y_q16);
    let hi = i32::try_from(h).unwrap_or(0);
    let x0 = (x_q16 >> 16) - hi;
    let y0 = (y_q16 >> 16) - hi;
    let (iw, ih) = (
        i32::try_from(img.width()).unwrap_or(0),
        i32::try_from(img.height()).unwrap_or(0),
    );
    let side_i = i32::try_from(side).unwrap_or(0);
    let inside = x0 >= 0 && y0 >= 0 && x0 + side_i < iw && y0 + side_i < ih;
    for (r, dst) in out.chunks_exact_mut(side).take(side).enumerate() {
        let y = y0 + i32::try_from(r).unwrap_or(0);
        if inside {
            // Both rows and side + 1 columns are inside: contiguous, vectorisable.
            let (xs, ys) = (x0.unsigned_abs() as usize, y.unsigned_abs() as usize);
            let (Some(r0), Some(r1)) = (
                img.row(ys).and_then(|r| r.get(xs..xs + side + 1)),
                img.row(ys + 1).and_then(|r| r.get(xs..xs + side + 1)),
            ) else {
                continue;
            };
            for ((((d, &a), &b), &c), &e) in dst
                .iter_mut()
                .zip(&r0[..side])
                .zip(&r0[1..])
                .zip(&r1[..side])
                .zip(&r1[1..])
            {
                let v = w[0] * u32::from(a)
                    + w[1] * u32::from(b)
                    + w[2] * u32::from(c)
                    + w[3] * u32::from(e);
                *d = ((v + (1 << 11)) >> 12) as i16; // Q4, at most 4080
            }
        } else {
            let cy = |y: i32| y.clamp(0, ih - 1).unsigned_abs() as usize;
            let (r0, r1) = match (img.row(cy(y)), img.row(cy(y + 1))) {
                (Some(a), Some(b)) => (a, b),
                _ => continue,
            };
            for (i, d) in dst.iter_mut().enumerate() {
                let x = x0 + i32::try_from(i).unwrap_or(0);
                let cx = |x: i32| x.clamp(0, iw - 1).unsigned_abs() as usize;
                let px = |row: &[u8], x: usize| u32::from(row.get(x).copied().unwrap_or(0));
                let v = w[0] * px(r0, cx(x))
                    + w[1] * px(r0, cx(x + 1))
                    + w[2] * px(r1, cx(x))
                    + w[3] * px(r1, cx(x + 1));
                *d = ((v + (1 << 11)) >> 12) as i16;
            }
        }
    }
}

/// The mismatch vector `b = sum (T - J) * (gx, gy)` from a sampled window `j`.
fn mismatch(j: &[i16], t: &[i16], gx: &[i16], gy: &[i16], side: usize) -> (i64, i64) {
    let (mut bx, mut by) = (0i64, 0i64);
    for ((jr, tr), (gxr, gyr)) in j
        .chunks_exact(side)
        .zip(t.chunks_exact(side))
        .zip(gx.chunks_exact(side).zip(gy.chunks_exact(side)))
    {
        let (mut sx, mut sy) = (0i32, 0i32);
        for (((&jv, &tv), &gxv), &gyv) in jr.iter().zip(tr).zip(gxr).zip(gyr) {
            let d = i32::from(tv) - i32::from(jv);
            sx += d * i32::from(gxv);
            sy += d * i32::from(gyv);
        }
        bx += i64::from(sx);
        by += i64::from(sy);
    }
    (bx, by)
}

/// [`mismatch`] with the next frame's window sampled on the fly, when the window (plus one
/// pixel for the interpolation) lies inside the image; `None` otherwise. One pass per row
/// over contiguous slices, so it vectorises.
fn mismatch_inside(
    img: &ImageView<'_>,
    x_q16: i32,
    y_q16: i32,
    r: usize,
    t: &[i16],
    gx: &[i16],
    gy: &[i16],
) -> Option<(i64, i64)> {
    let side = 2 * r + 1;
    let ri = i32::try_from(r).ok()?;
    let x0 = usize::try_from((x_q16 >> 16) - ri).ok()?;
    let y0 = usize::try_from((y_q16 >> 16) - ri).ok()?;
    if x0 + side + 1 > img.width() || y0 + side + 1 > img.height() {
        return None;
    }
    let w = weights(x_q16, y_q16);
    let (w0, w1, w2, w3) = (w[0], w[1], w[2], w[3]);
    let (mut bx, mut by) = (0i64, 0i64);
    for (k, ((tr, gxr), gyr)) in t
        .chunks_exact(side)
        .zip(gx.chunks_exact(side))
        .zip(gy.chunks_exact(side))
        .enumerate()
    {
        let r0 = img.row(y0 + k)?.get(x0..x0 + side + 1)?;
        let r1 = img.row(y0 + k + 1)?.get(x0..x0 + side + 1)?;
        let (mut sx, mut sy) = (0i32, 0i32);
        for ((((((&a, &b), &c), &e), &tv), &gxv), &gyv) in r0[..side]
            .iter()
            .zip(&r0[1..])
            .zip(&r1[..side])
            .zip(&r1[1..])
            .zip(tr)
            .zip(gxr)
            .zip(gyr)
        {
            let v = w0 * u32::from(a) + w1 * u32::from(b) + w2 * u32::from(c) + w3 * u32::from(e);
            let j = ((v + (1 << 11)) >> 12) as i32; // Q4, at most 4080
            let d = i32::from(tv) - j;
            sx += d * i32::from(gxv);
            sy += d * i32::from(gyv);
        }
        bx += i64::from(sx);
        by += i64::from(sy);
    }
    Some((bx, by))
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

/// Result of tracking on one level.
enum LevelOutcome {
    /// The estimate after iterating.
    Moved(i32, i32),
    /// Too little texture: the estimate is left as it was.
    LowTexture,
}

/// Iterates Lucas-Kanade on one level: template around `(px, py)` in `prev`, estimate starting
/// at `(nx, ny)` in `next` (all Q16 level pixels).
#[allow(clippy::too_many_arguments)]
fn track_level(
    prev: &ImageView<'_>,
    next: &ImageView<'_>,
    px: i32,
    py: i32,
    mut nx: i32,
    mut ny: i32,
    cfg: &LkConfig,
) -> LevelOutcome {
    let r = cfg.window_radius.min(MAX_LK_WINDOW_RADIUS);
    let side = 2 * r + 1;
    let tside = side + 2;
    let n = side * side;
    let mut template = [0i16; MAX_TEMPLATE_SIDE * MAX_TEMPLATE_SIDE];
    sample_window(prev, px, py, r + 1, &mut template[..tside * tside]);
    // Scharr gradients of the template over the window (Q4: the kernel sums to 32).
    let mut gx = [0i16; MAX_WINDOW_SIDE * MAX_WINDOW_SIDE];
    let mut gy = [0i16; MAX_WINDOW_SIDE * MAX_WINDOW_SIDE];
    let mut t_win = [0i16; MAX_WINDOW_SIDE * MAX_WINDOW_SIDE];
    let (mut a, mut b, mut c) = (0i64, 0i64, 0i64);
    for y in 0..side {
        let (Some(up), Some(mid), Some(down)) = (
            template.get(y * tside..(y + 1) * tside),
            template.get((y + 1) * tside..(y + 2) * tside),
            template.get((y + 2) * tside..(y + 3) * tside),
        ) else {
            return LevelOutcome::LowTexture;
        };
        let row = y * side..(y + 1) * side;
        let (Some(gxr), Some(gyr), Some(tr)) = (
            gx.get_mut(row.clone()),
            gy.get_mut(row.clone()),
            t_win.get_mut(row),
        ) else {
            return LevelOutcome::LowTexture;
        };
        let (mut ra, mut rb, mut rc) = (0i32, 0i32, 0i32);
        for x in 0..side {
            let (u0, u1, u2) = (i32::from(up[x]), i32::from(up[x + 1]), i32::from(up[x + 2]));
            let (m0, m2) = (i32::from(mid[x]), i32::from(mid[x + 2]));
            let (d0, d1, d2) = (
                i32::from(down[x]),
                i32::from(down[x + 1]),
                i32::from(down[x + 2]),
            );
            let dx = (3 * (u2 - u0) + 10 * (m2 - m0) + 3 * (d2 - d0)) >> 5;
            let dy = (3 * (d0 - u0) + 10 * (d1 - u1) + 3 * (d2 - u2)) >> 5;
            gxr[x] = dx as i16; // |dx| <= 4080
            gyr[x] = dy as i16;
            tr[x] = mid[x + 1];
            ra += dx * dx;
            rb += dx * dy;
            rc += dy * dy;
        }
        a += i64::from(ra);
        b += i64::from(rb);
        c += i64::from(rc);
    }
    // Smaller eigenvalue of G (gradients in Q4, so G is in Q8 grey^2 / px^2).
    let disc = ((a - c) * (a - c) + 4 * b * b).unsigned_abs().isqrt();
    let lambda_min_x2 = (a + c) - i64::try_from(disc).unwrap_or(i64::MAX);
    // lambda_min / 256 / n < threshold  <=>  lambda_min_x2 * 128 < threshold_bits * n
    let thr = i64::from(cfg.min_eigen_per_px.to_bits().max(0));
    let n64 = i64::try_from(n).unwrap_or(i64::MAX);
    if lambda_min_x2.saturating_mul(128) < thr.saturating_mul(n64) {
        return LevelOutcome::LowTexture;
    }
    let det = i128::from(a) * i128::from(c) - i128::from(b) * i128::from(b);
    if det <= 0 {
        return LevelOutcome::LowTexture;
    }
    let eps = i64::from(cfg.epsilon_px.to_bits().max(0));
    let eps2 = eps * eps;
    let mut j_win = [0i16; MAX_WINDOW_SIDE * MAX_WINDOW_SIDE];
    let mut prev_step = (0i64, 0i64);
    for it in 0..cfg.max_iterations {
        let (bx, by) = match mismatch_inside(next, nx, ny, r, &t_win[..n], &gx[..n], &gy[..n]) {
            Some(b) => b,
            None => {
                sample_window(next, nx, ny, r, &mut j_win[..n]);
                mismatch(&j_win[..n], &t_win[..n], &gx[..n], &gy[..n], side)
            }
        };
        // Step in Q16 pixels: G^-1 b.
        let sx = (i128::from(c) * i128::from(bx) - i128::from(b) * i128::from(by)) * 65_536 / det;
        let sy = (i128::from(a) * i128::from(by) - i128::from(b) * i128::from(bx)) * 65_536 / det;
        let (sx, sy) = (
            i64::try_from(sx).unwrap_or(0).clamp(-(1 << 30), 1 << 30),
            i64::try_from(sy).unwrap_or(0).clamp(-(1 << 30), 1 << 30),
        );
        nx = nx.saturating_add(i32::try_from(sx).unwrap_or(0));
        ny = ny.saturating_add(i32::try_from(sy).unwrap_or(0));
        if sx * sx + sy * sy < eps2 {
            break;
        }
        // A step that undoes the previous one: settle in the middle and stop.
        let (ux, uy) = (sx + prev_step.0, sy + prev_step.1);
        if it > 0 && ux * ux + uy * uy < eps2 {
            nx = nx.saturating_sub(i32::try_from(sx / 2).unwrap_or(0));
            ny = ny.saturating_sub(i32::try_from(sy / 2).unwrap_or(0));
            break;
        }
        prev_step = (sx, sy);
    }
    LevelOutcome::Moved(nx, ny)
}

/// Tracks one point from `prev` to `next` starting at the level-0 estimate `guess`, without the
/// forward-backward check.
pub fn track_point(
    prev: &Pyramid<'_>,
    next: &Pyramid<'_>,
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
        match track_level(&pi, &ni, px, py, nx, ny, cfg) {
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
pub fn track_points(
    prev: &Pyramid<'_>,
    next: &Pyramid<'_>,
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
            if back.status != TrackStatus::Tracked || dx * dx + dy * dy > fb * fb {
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
