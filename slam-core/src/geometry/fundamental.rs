//! The fundamental matrix: the normalised 8-point algorithm (Hartley) and RANSAC over
//! 8-point samples, an alternative to the homography gate that fits a general 3-D scene
//! (any static point satisfies `x'^T F x = 0`), at the price of only constraining a point to
//! its epipolar line.
//!
//! The fit normalises both point sets (centroid at the origin, mean distance `sqrt(2)`),
//! solves `A f = 0` in the least-squares sense as the eigenvector of `A^T A` with the smallest
//! eigenvalue (nalgebra's symmetric eigen-decomposition), forces rank 2 by zeroing the
//! smallest singular value, and undoes the normalisation. Points are scored by the Sampson
//! distance (the first-order geometric distance to the epipolar geometry, in pixels).
//! Sampling uses the seeded xorshift generator, so results are reproducible.
// Index loops over small fixed-size matrices read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Matrix3, SMatrix, SymmetricEigen, Vector3};

use crate::geometry::point::Point2;
use crate::geometry::random::XorShift32;
use crate::geometry::ransac::{hartley_normaliser, ransac_loop, ransac_loop_sampled, RansacRun};
use crate::geometry::RansacConfig;
use crate::Error;

/// A fundamental matrix, `x'^T F x = 0` for `x` in the first image and `x'` in the second.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fundamental(pub Matrix3<f32>);

impl Fundamental {
    /// Sampson distance of the correspondence `a -> b`, in pixels (`None` when undefined).
    pub fn sampson(&self, a: (f32, f32), b: (f32, f32)) -> Option<f32> {
        let x = Vector3::new(a.0, a.1, 1.0);
        let y = Vector3::new(b.0, b.1, 1.0);
        let fx = self.0 * x;
        let fty = self.0.transpose() * y;
        let e = y.dot(&fx);
        let d = fx.x * fx.x + fx.y * fx.y + fty.x * fty.x + fty.y * fty.y;
        (d > 1e-20 && d.is_finite()).then(|| crate::arch::sqrt_f32(e * e / d))
    }

    /// Distance of `b` (second image) from the epipolar line `F a` of `a` (first image), in
    /// pixels: `|b^T F a| / sqrt(l_x^2 + l_y^2)` with `l = F a` (`None` when the line is
    /// undefined).
    pub fn epipolar_distance(&self, a: (f32, f32), b: (f32, f32)) -> Option<f32> {
        let l = self.0 * Vector3::new(a.0, a.1, 1.0);
        let d = l.x * l.x + l.y * l.y;
        let e = b.0 * l.x + b.1 * l.y + l.z;
        (d > 1e-20 && d.is_finite()).then(|| e.abs() / crate::arch::sqrt_f32(d))
    }
}

/// The 8-point fit of one RANSAC sample, from its 8 pairs (`None` when an index is out of
/// range).
fn fit_sample(src: &[Point2], dst: &[Point2], idx: &[usize; 8]) -> Option<Fundamental> {
    let mut sample = [((0.0, 0.0), (0.0, 0.0)); 8];
    for (s, &i) in sample.iter_mut().zip(idx) {
        *s = (xy(src.get(i)?), xy(dst.get(i)?));
    }
    fit_eight_point_pairs(sample.iter().copied())
}

/// The normalising similarity of a point set as a matrix (see [`hartley_normaliser`]).
fn normaliser(pts: impl Iterator<Item = (f32, f32)> + Clone) -> Option<Matrix3<f32>> {
    let (s, cx, cy) = hartley_normaliser(pts)?;
    Some(Matrix3::new(
        s,
        0.0,
        -s * cx,
        0.0,
        s,
        -s * cy,
        0.0,
        0.0,
        1.0,
    ))
}

/// Least-squares fundamental matrix from the correspondences `src[i] -> dst[i]` selected by
/// `use_point` (at least 8), normalised 8-point algorithm with rank 2 enforced.
pub fn fit_eight_point(
    src: &[Point2],
    dst: &[Point2],
    use_point: impl Fn(usize) -> bool,
) -> Option<Fundamental> {
    fit_eight_point_pairs(
        src.iter()
            .zip(dst)
            .enumerate()
            .filter(|(i, _)| use_point(*i))
            .map(|(_, (a, b))| (xy(a), xy(b))),
    )
}

/// Least-squares fundamental matrix from correspondences `(x, y) -> (u, v)` in pixels (at
/// least 8), normalised 8-point algorithm with rank 2 enforced. The RANSAC hypotheses pass
/// their 8 sample pairs here directly.
// Not inlined: inlined into `ransac_homography`, rustc 1.95.0 (LLVM 22.1.2) at opt-level 3
// miscompiled this fit (LLVM's vector-combine pass after SLP); see docs/decisions.md,
// "A miscompiled homography fit".
#[inline(never)]
pub fn fit_eight_point_pairs(
    pairs: impl Iterator<Item = ((f32, f32), (f32, f32))> + Clone,
) -> Option<Fundamental> {
    let pairs = || pairs.clone();
    let t1 = normaliser(pairs().map(|(a, _)| a))?;
    let t2 = normaliser(pairs().map(|(_, b)| b))?;
    // Accumulate A^T A in f64: the entries are products of four coordinates.
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    let mut count = 0;
    for (a, b) in pairs() {
        let p = t1 * Vector3::new(a.0, a.1, 1.0);
        let q = t2 * Vector3::new(b.0, b.1, 1.0);
        let (x, y, u, v) = (
            f64::from(p.x),
            f64::from(p.y),
            f64::from(q.x),
            f64::from(q.y),
        );
        let row = [u * x, u * y, u, v * x, v * y, v, x, y, 1.0];
        for i in 0..9 {
            for j in 0..9 {
                ata[(i, j)] += row[i] * row[j];
            }
        }
        count += 1;
    }
    if count < 8 {
        return None;
    }
    let eig = SymmetricEigen::new(ata);
    let (mut k, mut best) = (0, f64::INFINITY);
    for (i, &l) in eig.eigenvalues.iter().enumerate() {
        if l < best {
            best = l;
            k = i;
        }
    }
    let f = eig.eigenvectors.column(k);
    let fm = Matrix3::new(
        f[0] as f32,
        f[1] as f32,
        f[2] as f32,
        f[3] as f32,
        f[4] as f32,
        f[5] as f32,
        f[6] as f32,
        f[7] as f32,
        f[8] as f32,
    );
    // Rank 2: zero the smallest singular value.
    let svd = fm.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut s = svd.singular_values;
    let mut smallest = 0;
    for i in 1..3 {
        if s[i] < s[smallest] {
            smallest = i;
        }
    }
    s[smallest] = 0.0;
    let f2 = u * Matrix3::from_diagonal(&s) * vt;
    let full = t2.transpose() * f2 * t1;
    let norm = full.norm();
    (norm > 1e-20 && norm.is_finite()).then(|| Fundamental(full / norm))
}

/// A pixel as the `(x, y)` pair the floating-point fit works on.
fn xy(p: &Point2) -> (f32, f32) {
    let [x, y] = p.to_f32();
    (x, y)
}

/// Marks in `mask` the correspondences whose Sampson distance under `f` is below `t` pixels;
/// returns how many.
fn score(f: &Fundamental, src: &[Point2], dst: &[Point2], t: f32, mask: &mut [bool]) -> usize {
    let mut n = 0;
    for ((a, b), m) in src.iter().zip(dst).zip(mask.iter_mut()) {
        *m = f.sampson(xy(a), xy(b)).is_some_and(|d| d < t);
        n += usize::from(*m);
    }
    n
}

/// RANSAC fundamental matrix from `src[i] -> dst[i]` with `cfg.threshold_px` on the Sampson
/// distance. Returns the model refitted on the inliers and their number, marking them in
/// `inliers`; `Ok(None)` with fewer than 8 points or no model. Fails when `dst` or `inliers`
/// is shorter than `src`.
pub fn ransac_fundamental(
    src: &[Point2],
    dst: &[Point2],
    cfg: &RansacConfig,
    inliers: &mut [bool],
) -> Result<Option<(Fundamental, usize)>, Error> {
    let n = src.len();
    if dst.len() < n || inliers.len() < n {
        return Err(Error::BadParameter(
            "ransac_fundamental: dst or inliers shorter than src",
        ));
    }
    let inliers = &mut inliers[..n];
    inliers.fill(false);
    if n < 8 {
        return Ok(None);
    }
    let t = cfg.threshold_px;
    Ok(ransac_loop(
        n,
        cfg,
        |idx: &[usize; 8]| fit_sample(src, dst, idx),
        |f: &Fundamental, mask: &mut [bool]| score(f, src, dst, t, mask),
        |mask: &[bool]| fit_eight_point(src, dst, |i| mask.get(i).copied().unwrap_or(false)),
        inliers,
    ))
}

/// RANSAC fundamental matrix as [`ransac_fundamental`], with the 8-point samples drawn by
/// `sample` (for example one point from each cell of an image grid) and the adaptive number
/// of samples set by `inlier_ratio`, the inlier ratio of the population `sample` draws from,
/// given a hypothesis's inlier count over all points and its mask. Every point is scored.
/// Returns the refitted model, its inliers (marked in `inliers`) and the samples drawn;
/// `Ok(None)` with fewer than 8 points or no model. Fails when `dst` or `inliers` is shorter
/// than `src`.
pub fn ransac_fundamental_sampled(
    src: &[Point2],
    dst: &[Point2],
    cfg: &RansacConfig,
    sample: impl FnMut(&mut XorShift32) -> Option<[usize; 8]>,
    inlier_ratio: impl Fn(usize, &[bool]) -> f32,
    inliers: &mut [bool],
) -> Result<Option<RansacRun<Fundamental>>, Error> {
    let n = src.len();
    if dst.len() < n || inliers.len() < n {
        return Err(Error::BadParameter(
            "ransac_fundamental_sampled: dst or inliers shorter than src",
        ));
    }
    let inliers = &mut inliers[..n];
    inliers.fill(false);
    if n < 8 {
        return Ok(None);
    }
    let t = cfg.threshold_px;
    Ok(ransac_loop_sampled(
        cfg,
        sample,
        inlier_ratio,
        |idx: &[usize; 8]| fit_sample(src, dst, idx),
        |f: &Fundamental, mask: &mut [bool]| score(f, src, dst, t, mask),
        |mask: &[bool]| fit_eight_point(src, dst, |i| mask.get(i).copied().unwrap_or(false)),
        inliers,
    ))
}
