//! Plane homographies: the normalised direct linear transform (Hartley) and RANSAC over
//! 4-point samples, as used to cull tracked points that disagree with the dominant motion.
//!
//! A homography maps the image of a plane (or of any scene under a pure rotation) exactly; a
//! general 3-D scene under translation fits it only approximately, so the threshold must allow
//! for parallax.
//!
//! The fit fixes `h33 = 1` after Hartley normalisation (centroid at the origin, mean distance
//! `sqrt(2)`) and solves the 8 unknowns by least squares on the normal equations: exactly for a
//! minimal sample of 4, in the least-squares sense for a refit on all inliers. RANSAC draws
//! samples with a seeded xorshift generator, so results are the same on every run and target,
//! skips samples with three nearly collinear points, scores by the number of points whose
//! forward transfer error `|H x - x'|` is under the threshold (as OpenCV's `findHomography`),
//! stops adaptively at the requested confidence, and refits on the inliers of the best model.
// Index loops over small fixed-size matrices read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use crate::geometry::linalg::solve;
use crate::geometry::point::Point2;
use crate::geometry::ransac::{hartley_normaliser, ransac_loop};
use crate::Error;

/// A 3x3 homography, row-major, mapping `(x, y, 1)` to `(u, v, w)`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Homography(pub [[f32; 3]; 3]);

impl Homography {
    /// The identity.
    pub const IDENTITY: Homography =
        Homography([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);

    /// Maps a point; `None` when it lands at infinity.
    pub fn apply(&self, p: (f32, f32)) -> Option<(f32, f32)> {
        let h = &self.0;
        let w = h[2][0] * p.0 + h[2][1] * p.1 + h[2][2];
        if w.abs() < 1e-12 || !w.is_finite() {
            return None;
        }
        let u = (h[0][0] * p.0 + h[0][1] * p.1 + h[0][2]) / w;
        let v = (h[1][0] * p.0 + h[1][1] * p.1 + h[1][2]) / w;
        (u.is_finite() && v.is_finite()).then_some((u, v))
    }
}

/// RANSAC parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RansacConfig {
    /// Inlier threshold on the transfer error, in pixels. Default 3.0 (OpenCV's
    /// `ransacReprojThreshold`).
    pub threshold_px: f32,
    /// Largest number of samples. Default 200.
    pub max_iterations: u32,
    /// Stop once a sample of inliers has been drawn with this probability. Default 0.99.
    pub confidence: f32,
    /// Seed of the sample generator. Default 1.
    pub seed: u32,
}

impl Default for RansacConfig {
    fn default() -> Self {
        Self {
            threshold_px: 3.0,
            max_iterations: 200,
            confidence: 0.99,
            seed: 1,
        }
    }
}

/// Least-squares homography with `h33 = 1` from the correspondences `src[i] -> dst[i]` selected
/// by `use_point` (at least 4), after Hartley normalisation.
pub fn fit_dlt(
    src: &[Point2],
    dst: &[Point2],
    use_point: impl Fn(usize) -> bool,
) -> Option<Homography> {
    fit_dlt_pairs(
        src.iter()
            .zip(dst)
            .enumerate()
            .filter(|(i, _)| use_point(*i))
            .map(|(_, (a, b))| (xy(a), xy(b))),
    )
}

/// Least-squares homography with `h33 = 1` from correspondences `(x, y) -> (u, v)` in pixels
/// (at least 4), after Hartley normalisation. The RANSAC hypotheses pass their 4 sample pairs
/// here directly, so a hypothesis costs 4 points, not a pass over the whole set.
// Not inlined: inlined into `ransac_homography`, rustc 1.95.0 (LLVM 22.1.2) at opt-level 3
// miscompiled this fit (LLVM's vector-combine pass after SLP); see docs/decisions.md,
// "A miscompiled homography fit".
#[inline(never)]
pub fn fit_dlt_pairs(
    pairs: impl Iterator<Item = ((f32, f32), (f32, f32))> + Clone,
) -> Option<Homography> {
    let pairs = || pairs.clone();
    let (s1, c1x, c1y) = hartley_normaliser(pairs().map(|(a, _)| a))?;
    let (s2, c2x, c2y) = hartley_normaliser(pairs().map(|(_, b)| b))?;
    let mut ata = [[0f32; 8]; 8];
    let mut atb = [0f32; 8];
    let mut count = 0;
    for (a, b) in pairs() {
        let (x, y) = (s1 * (a.0 - c1x), s1 * (a.1 - c1y));
        let (u, v) = (s2 * (b.0 - c2x), s2 * (b.1 - c2y));
        let rows = [
            ([x, y, 1.0, 0.0, 0.0, 0.0, -x * u, -y * u], u),
            ([0.0, 0.0, 0.0, x, y, 1.0, -x * v, -y * v], v),
        ];
        for (r, rhs) in rows {
            for i in 0..8 {
                atb[i] += r[i] * rhs;
                for j in 0..8 {
                    ata[i][j] += r[i] * r[j];
                }
            }
        }
        count += 1;
    }
    if count < 4 {
        return None;
    }
    let h = solve(ata, atb)?;
    let hn = [[h[0], h[1], h[2]], [h[3], h[4], h[5]], [h[6], h[7], 1.0]];
    // H = T2^-1 * Hn * T1 with T = [[s, 0, -s cx], [0, s, -s cy], [0, 0, 1]].
    let t1 = [[s1, 0.0, -s1 * c1x], [0.0, s1, -s1 * c1y], [0.0, 0.0, 1.0]];
    let t2inv = [[1.0 / s2, 0.0, c2x], [0.0, 1.0 / s2, c2y], [0.0, 0.0, 1.0]];
    let m = mul3(&mul3(&t2inv, &hn), &t1);
    let scale = m[2][2];
    if scale.abs() < 1e-12 || !scale.is_finite() {
        return None;
    }
    let mut out = [[0f32; 3]; 3];
    for (o, r) in out.iter_mut().zip(m.iter()) {
        for (oi, ri) in o.iter_mut().zip(r.iter()) {
            *oi = ri / scale;
        }
    }
    Some(Homography(out))
}

fn mul3(a: &[[f32; 3]; 3], b: &[[f32; 3]; 3]) -> [[f32; 3]; 3] {
    let mut m = [[0f32; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    m
}

/// A pixel as the `(x, y)` pair the floating-point fits work on.
fn xy(p: &Point2) -> (f32, f32) {
    let [x, y] = p.to_f32();
    (x, y)
}

/// Twice the area of the triangle `a b c`.
fn area2(a: (f32, f32), b: (f32, f32), c: (f32, f32)) -> f32 {
    ((b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0)).abs()
}

/// The exact homography of one RANSAC sample of 4 correspondences, fitted from those 4 pairs
/// alone; `None` when an index is out of range or when three of the points, in either image,
/// are nearly collinear.
fn sample_hypothesis(src: &[Point2], dst: &[Point2], idx: &[usize; 4]) -> Option<Homography> {
    let mut sample = [((0.0, 0.0), (0.0, 0.0)); 4];
    for (s, &i) in sample.iter_mut().zip(idx) {
        *s = (xy(src.get(i)?), xy(dst.get(i)?));
    }
    // The four triangles, each leaving one point out.
    for skip in 0..4 {
        let mut tri = sample
            .iter()
            .enumerate()
            .filter(|&(k, _)| k != skip)
            .map(|(_, s)| *s);
        let (Some(a), Some(b), Some(c)) = (tri.next(), tri.next(), tri.next()) else {
            return None;
        };
        if area2(a.0, b.0, c.0) < 1e-3 || area2(a.1, b.1, c.1) < 1e-3 {
            return None;
        }
    }
    fit_dlt_pairs(sample.iter().copied())
}

/// Number of points whose transfer error under `h` is below the threshold; marks them.
fn score(h: &Homography, src: &[Point2], dst: &[Point2], t2: f32, mask: &mut [bool]) -> usize {
    let mut n = 0;
    for ((s, d), m) in src.iter().zip(dst).zip(mask.iter_mut()) {
        let d = xy(d);
        *m = h
            .apply(xy(s))
            .is_some_and(|p| (p.0 - d.0) * (p.0 - d.0) + (p.1 - d.1) * (p.1 - d.1) < t2);
        n += usize::from(*m);
    }
    n
}

/// RANSAC homography from `src[i] -> dst[i]`. On success returns the model refitted on the
/// inliers and their number, with `inliers[i]` set for each. Returns `Ok(None)` when no model
/// can be found (fewer than 4 points, or every sample degenerate).
///
/// Fails when `dst` or `inliers` is shorter than `src`.
pub fn ransac_homography(
    src: &[Point2],
    dst: &[Point2],
    cfg: &RansacConfig,
    inliers: &mut [bool],
) -> Result<Option<(Homography, usize)>, Error> {
    let n = src.len();
    if dst.len() < n || inliers.len() < n {
        return Err(Error::BadParameter(
            "ransac_homography: dst or inliers shorter than src",
        ));
    }
    let inliers = &mut inliers[..n];
    inliers.fill(false);
    if n < 4 {
        return Ok(None);
    }
    let t2 = cfg.threshold_px * cfg.threshold_px;
    Ok(ransac_loop(
        n,
        cfg,
        |idx: &[usize; 4]| sample_hypothesis(src, dst, idx),
        |h: &Homography, mask: &mut [bool]| score(h, src, dst, t2, mask),
        |mask: &[bool]| fit_dlt(src, dst, |i| mask.get(i).copied().unwrap_or(false)),
        inliers,
    ))
}
