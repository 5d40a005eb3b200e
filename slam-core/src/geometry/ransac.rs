//! Pieces shared by the RANSAC estimators (homography, fundamental matrix, PnP): drawing a
//! sample of distinct indices from the seeded generator, the adaptive number of samples, the
//! Hartley normalisation of point sets, and the sample-score-refit loop of the 2-D models.
//!
//! Logarithms and square roots in the geometry use nalgebra's `ComplexField` (libm on
//! no_std targets), not micromath's fast approximations: micromath's `ln(0.9375)` is far
//! enough off to stop RANSAC after 40 samples where 72 are needed.

use crate::geometry::random::XorShift32;
use crate::geometry::RansacConfig;

/// `K` distinct indices below `n`, drawn from `rng` (at most `16 K` draws); `None` when
/// `n < K` or the draws keep repeating.
pub fn sample_distinct<const K: usize>(rng: &mut XorShift32, n: usize) -> Option<[usize; K]> {
    if n < K {
        return None;
    }
    let n32 = u32::try_from(n).unwrap_or(u32::MAX);
    let mut idx = [0usize; K];
    let mut k = 0;
    let mut draws = 0;
    while k < K && draws < 16 * K {
        draws += 1;
        let c = usize::try_from(rng.below(n32)).unwrap_or(0);
        if !idx[..k].contains(&c) {
            idx[k] = c;
            k += 1;
        }
    }
    (k == K).then_some(idx)
}

/// Samples needed to draw one all-inlier sample of `sample_size` points with probability
/// `confidence` when a fraction `inlier_ratio` of the points are inliers:
/// `ceil(ln(1 - confidence) / ln(1 - w^s))`, at least 1 and at most `max`.
pub fn needed_iterations(inlier_ratio: f32, sample_size: u32, confidence: f32, max: u32) -> u32 {
    let mut ws = 1.0f32;
    for _ in 0..sample_size {
        ws *= inlier_ratio.clamp(0.0, 1.0);
    }
    if ws >= 1.0 - 1e-6 {
        return 1;
    }
    let num = nalgebra::ComplexField::ln(1.0 - confidence.clamp(0.0, 0.999_999));
    let den = nalgebra::ComplexField::ln(1.0 - ws);
    let est = num / den;
    if est.is_finite() && est >= 0.0 && est < max as f32 {
        // In range by the test above, so the conversion cannot wrap.
        (nalgebra::ComplexField::ceil(est) as u32).max(1)
    } else {
        max
    }
}

/// Hartley's normalising similarity of a point set: centroid to the origin, mean distance
/// `sqrt(2)`. Returns `(scale, cx, cy)`, so that `p' = scale * (p - c)`; `None` for an empty
/// set or coincident points.
pub fn hartley_normaliser(
    pts: impl Iterator<Item = (f32, f32)> + Clone,
) -> Option<(f32, f32, f32)> {
    let mut n = 0f32;
    let (mut sx, mut sy) = (0f32, 0f32);
    for (x, y) in pts.clone() {
        sx += x;
        sy += y;
        n += 1.0;
    }
    if n < 1.0 {
        return None;
    }
    let (cx, cy) = (sx / n, sy / n);
    let mut d = 0f32;
    for (x, y) in pts {
        d += crate::arch::sqrt_f32((x - cx) * (x - cx) + (y - cy) * (y - cy));
    }
    let mean = d / n;
    (mean > 1e-9).then(|| (core::f32::consts::SQRT_2 / mean, cx, cy))
}

/// The RANSAC loop of a model fitted from `K`-point samples of `n` correspondences: draw a
/// sample, build a `hypothesis` from it (or skip it), `score` it (marking its inliers), keep
/// the one with the most inliers (at least one), stop adaptively at `cfg.confidence`, then
/// `refit` on the best model's inliers and score again. Returns the model and its inlier
/// count, with `inliers` marked, or `None` when no hypothesis has an inlier.
pub fn ransac_loop<M: Copy, const K: usize>(
    n: usize,
    cfg: &RansacConfig,
    hypothesis: impl FnMut(&[usize; K]) -> Option<M>,
    score: impl FnMut(&M, &mut [bool]) -> usize,
    refit: impl Fn(&[bool]) -> Option<M>,
    inliers: &mut [bool],
) -> Option<(M, usize)> {
    let sampler = |rng: &mut XorShift32| sample_distinct::<K>(rng, n);
    let ratio = |count: usize, _: &[bool]| count as f32 / n as f32;
    ransac_loop_sampled(cfg, sampler, ratio, hypothesis, score, refit, inliers)
        .map(|r| (r.model, r.inliers))
}

/// What [`ransac_loop_sampled`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RansacRun<M> {
    /// The model refitted on the best hypothesis's inliers.
    pub model: M,
    /// Its inlier count.
    pub inliers: usize,
    /// Samples drawn.
    pub iterations: u32,
}

/// The RANSAC loop of [`ransac_loop`] with the sampling left to the caller: `sample` draws
/// the `K` indices of one hypothesis from the seeded generator (`None` skips the draw), and
/// `inlier_ratio` gives, from a hypothesis's inlier count and mask, the inlier ratio of the
/// population `sample` draws from, which sets the adaptive number of samples.
pub fn ransac_loop_sampled<M: Copy, const K: usize>(
    cfg: &RansacConfig,
    mut sample: impl FnMut(&mut XorShift32) -> Option<[usize; K]>,
    inlier_ratio: impl Fn(usize, &[bool]) -> f32,
    mut hypothesis: impl FnMut(&[usize; K]) -> Option<M>,
    mut score: impl FnMut(&M, &mut [bool]) -> usize,
    refit: impl Fn(&[bool]) -> Option<M>,
    inliers: &mut [bool],
) -> Option<RansacRun<M>> {
    let mut rng = XorShift32::new(cfg.seed);
    let sample_size = u32::try_from(K).unwrap_or(u32::MAX);
    let mut best: Option<(M, usize)> = None;
    let mut needed = cfg.max_iterations;
    let mut it = 0;
    while it < needed.min(cfg.max_iterations) {
        it += 1;
        let Some(idx) = sample(&mut rng) else {
            continue;
        };
        let Some(model) = hypothesis(&idx) else {
            continue;
        };
        let count = score(&model, inliers);
        if count > best.map_or(0, |(_, c)| c) {
            best = Some((model, count));
            needed = needed_iterations(
                inlier_ratio(count, inliers),
                sample_size,
                cfg.confidence,
                cfg.max_iterations,
            );
        }
    }
    let (model, _) = best?;
    score(&model, inliers);
    let refit = refit(inliers).unwrap_or(model);
    let count = score(&refit, inliers);
    Some(RansacRun {
        model: refit,
        inliers: count,
        iterations: it,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iterations_follow_the_formula() {
        // w = 0.5, s = 4, p = 0.99: ln(0.01) / ln(1 - 1/16) = 71.4 -> 72.
        assert_eq!(needed_iterations(0.5, 4, 0.99, 1000), 72);
        assert_eq!(needed_iterations(1.0, 4, 0.99, 1000), 1);
        assert_eq!(needed_iterations(0.0, 4, 0.99, 200), 200);
        assert_eq!(needed_iterations(0.1, 8, 0.99, 500), 500);
    }

    #[test]
    fn samples_are_distinct_and_in_range() {
        let mut rng = XorShift32::new(5);
        for _ in 0..100 {
            let s = sample_distinct::<4>(&mut rng, 10).unwrap();
            for (i, a) in s.iter().enumerate() {
                assert!(*a < 10);
                assert!(!s[..i].contains(a));
            }
        }
        assert!(sample_distinct::<8>(&mut rng, 5).is_none());
    }
}
