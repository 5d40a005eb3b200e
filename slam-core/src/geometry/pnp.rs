//! Camera pose from 2-D/3-D correspondences (PnP): RANSAC over minimal P3P samples, then robust
//! Levenberg-Marquardt refinement on SE(3).
//!
//! ## Method
//!
//! The inputs are world points (metres) and the *undistorted* pixels where the camera sees
//! them (undistort with [`crate::geometry::camera::Distortion::undistort_pixel`] first). The
//! estimate is `camera_from_world`: `p_camera = R p_world + t`.
//!
//! 1. **Prior.** When a prediction is given (in tracking, the constant-velocity one), it is
//!    scored first as a hypothesis; when it has at least [`PnpConfig::min_inliers`] inliers it
//!    is refined once on them (step 3) and scored again, since a prediction a few pixels off
//!    keeps only part of its inliers under the threshold. If the better of the two (by MSAC
//!    cost) has at least
//!    [`PnpConfig::prior_skip_ratio`] of the points as inliers, sampling is skipped; otherwise
//!    it competes with the samples and, through the adaptive stopping rule, shortens the
//!    search.
//! 2. **RANSAC.** Samples of four distinct correspondences are drawn with a seeded xorshift
//!    generator, so results are the same on every run and target. [`crate::geometry::p3p`]
//!    solves the first three; the fourth picks among the up-to-four solutions (smallest
//!    reprojection error) and must itself be within the threshold. A hypothesis is scored by its
//!    number of inliers (reprojection error below [`PnpConfig::threshold_px`], point in front of
//!    the camera), ties broken by the truncated quadratic (MSAC) cost. The search stops after
//!    `log(1 - confidence) / log(1 - w^4)` samples for the best inlier ratio `w` so far, or
//!    after [`PnpConfig::max_iterations`].
//! 3. **Refinement.** Levenberg-Marquardt on the inliers of the best hypothesis minimises the
//!    Huber cost of the pixel reprojection errors (iteratively reweighted least squares: weight 1
//!    within [`PnpConfig::huber_delta_px`], `delta / |e|` beyond). Steps are left perturbations
//!    `T <- exp(xi) T` with the analytic 2x6 Jacobian of the projection. The inliers are then
//!    classified again under the refined pose and the refinement runs once more on them. The
//!    refined pose is kept unless its MSAC cost over all points is higher than the
//!    hypothesis' (an inlier count would keep the unrefined prediction whenever refinement
//!    moves one point past the threshold: a third of the tracked frames did that, and the
//!    trajectory drifted with the motion model; see `docs/decisions.md`).
//!
//! The result reports the inlier count and the RMS reprojection error over the final inliers.
//! All arithmetic is `f32`.
// `!(x > eps)` is deliberate throughout: unlike `x <= eps` it is also true when `x` is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops over small fixed-size matrices read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use crate::geometry::camera::PinholeCamera;
use crate::geometry::linalg::solve;
use crate::geometry::p3p::p3p;
use crate::geometry::point::Point2;
use crate::geometry::random::XorShift32;
use crate::geometry::ransac::{needed_iterations, sample_distinct};
use crate::geometry::se3::Pose;
use crate::Error;
use nalgebra::Vector3;

/// PnP parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PnpConfig {
    /// Inlier threshold on the reprojection error, in pixels. Default 3.0: with Gaussian pixel
    /// noise of `sigma` per axis the error norm exceeds `3.0` with probability
    /// `exp(-4.5 / sigma^2)`, so it keeps 98.9% of the inliers at `sigma = 1` px (sub-pixel
    /// optical flow plus depth noise) and all but `1e-15` at `sigma = 0.5`, while gross
    /// mismatches (tens of pixels) are still rejected. The same value as
    /// [`crate::geometry::RansacConfig`]'s homography threshold. Must be positive.
    pub threshold_px: f32,
    /// Largest number of RANSAC samples. Default 100: at 50% outliers the adaptive rule needs
    /// 72 samples for 99% confidence. 0 scores only the prior.
    pub max_iterations: u32,
    /// Stop sampling once a sample of inliers has been drawn with this probability. Default
    /// 0.99; must be in `(0, 1)`.
    pub confidence: f32,
    /// Seed of the sample generator. Default 1.
    pub seed: u32,
    /// Huber threshold of the refinement, in pixels: errors below it count quadratically,
    /// errors above it linearly. Default 1.0, about 1.345 `sigma` (95% efficiency of the
    /// Huber estimator for Gaussian noise) at the 0.5 to 1 px noise of tracked points. Must be
    /// positive.
    pub huber_delta_px: f32,
    /// Largest number of Levenberg-Marquardt iterations of each refinement pass. Default 10;
    /// a pass stops earlier once every step component is below `1e-6` (m or rad) or the cost
    /// falls by less than `1e-5` of itself.
    pub refine_iterations: u32,
    /// Fewest inliers for a pose to be returned. Default 10; at least 4.
    pub min_inliers: usize,
    /// When the prior alone has at least this fraction of the points as inliers (and at least
    /// [`PnpConfig::min_inliers`]), RANSAC sampling is skipped. Default 0.5: a wrong pose that
    /// agrees with half of the tracked points within the threshold is implausible, and
    /// refinement with re-classification recovers inliers the prior missed. Values above 1
    /// never skip.
    pub prior_skip_ratio: f32,
}

impl Default for PnpConfig {
    fn default() -> Self {
        Self {
            threshold_px: 3.0,
            max_iterations: 100,
            confidence: 0.99,
            seed: 1,
            huber_delta_px: 1.0,
            refine_iterations: 10,
            min_inliers: 10,
            prior_skip_ratio: 0.5,
        }
    }
}

impl PnpConfig {
    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.threshold_px > 0.0) || !self.threshold_px.is_finite() {
            return Err(Error::BadParameter("PnpConfig::threshold_px"));
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(Error::BadParameter("PnpConfig::confidence"));
        }
        if !(self.huber_delta_px > 0.0) || !self.huber_delta_px.is_finite() {
            return Err(Error::BadParameter("PnpConfig::huber_delta_px"));
        }
        if self.min_inliers < 4 {
            return Err(Error::BadParameter("PnpConfig::min_inliers"));
        }
        if self.prior_skip_ratio.is_nan() {
            return Err(Error::BadParameter("PnpConfig::prior_skip_ratio"));
        }
        Ok(())
    }
}

/// A PnP estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PnpResult {
    /// The camera pose: maps world points into the camera frame.
    pub camera_from_world: Pose,
    /// Number of inliers under the final pose.
    pub inliers: usize,
    /// RMS reprojection error over the final inliers, in pixels.
    pub rms_px: f32,
    /// Number of RANSAC samples drawn (0 when the prior was good enough to skip sampling).
    pub samples: u32,
    /// True when the hypothesis that went into refinement was the prior.
    pub from_prior: bool,
}

/// A scored hypothesis.
#[derive(Clone, Copy)]
struct Hypothesis {
    pose: Pose,
    count: usize,
    cost: f32,
}

/// Squared reprojection error of `world -> pixel` under `pose`; `None` behind the camera.
fn error_sq(pose: &Pose, camera: &PinholeCamera, world: [f32; 3], pixel: [f32; 2]) -> Option<f32> {
    let uv = camera.project(pose.transform_array(world))?;
    let (du, dv) = (uv[0] - pixel[0], uv[1] - pixel[1]);
    let e2 = du * du + dv * dv;
    e2.is_finite().then_some(e2)
}

/// Inlier count and MSAC cost of `pose`; marks the inliers in `mask`.
fn score(
    pose: &Pose,
    world: &[[f32; 3]],
    pixels: &[Point2],
    camera: &PinholeCamera,
    t2: f32,
    mask: &mut [bool],
) -> (usize, f32) {
    let mut count = 0;
    let mut cost = 0f32;
    for ((w, p), m) in world.iter().zip(pixels).zip(mask.iter_mut()) {
        match error_sq(pose, camera, *w, p.to_f32()) {
            Some(e2) if e2 < t2 => {
                *m = true;
                count += 1;
                cost += e2;
            }
            _ => {
                *m = false;
                cost += t2;
            }
        }
    }
    (count, cost)
}

/// True when `a` is a better hypothesis than `b`.
fn better(a: &Hypothesis, b: &Option<Hypothesis>) -> bool {
    match b {
        None => true,
        Some(b) => a.count > b.count || (a.count == b.count && a.cost < b.cost),
    }
}

/// Huber cost of a reprojection error norm `e` with threshold `delta`.
fn huber(e: f32, delta: f32) -> f32 {
    if e <= delta {
        0.5 * e * e
    } else {
        delta * (e - 0.5 * delta)
    }
}

/// Total Huber cost of the masked correspondences under `pose`. A masked point behind the
/// camera costs as much as a 1000 px error, so that steps which push inliers behind the camera
/// are rejected.
fn robust_cost(
    pose: &Pose,
    world: &[[f32; 3]],
    pixels: &[Point2],
    camera: &PinholeCamera,
    mask: &[bool],
    delta: f32,
) -> f32 {
    let mut cost = 0f32;
    for ((w, p), m) in world.iter().zip(pixels).zip(mask) {
        if !*m {
            continue;
        }
        let e = match error_sq(pose, camera, *w, p.to_f32()) {
            Some(e2) => crate::arch::sqrt_f32(e2),
            None => 1000.0,
        };
        cost += huber(e, delta);
    }
    cost
}

/// Levenberg-Marquardt with Huber IRLS weights on the masked correspondences, from `pose`.
fn refine(
    mut pose: Pose,
    world: &[[f32; 3]],
    pixels: &[Point2],
    camera: &PinholeCamera,
    mask: &[bool],
    cfg: &PnpConfig,
) -> Pose {
    let delta = cfg.huber_delta_px;
    let mut cost = robust_cost(&pose, world, pixels, camera, mask, delta);
    let mut damping = 1e-3f32;
    for _ in 0..cfg.refine_iterations {
        let mut h = [[0f32; 6]; 6];
        let mut g = [0f32; 6];
        let mut used = 0usize;
        for ((w, p), m) in world.iter().zip(pixels).zip(mask) {
            if !*m {
                continue;
            }
            let pc = pose.transform(&Vector3::from(*w));
            let (x, y, z) = (pc.x, pc.y, pc.z);
            if !(z > crate::geometry::camera::MIN_PROJECT_DEPTH_M) {
                continue;
            }
            let iz = 1.0 / z;
            let (xn, yn) = (x * iz, y * iz);
            let [px, py] = p.to_f32();
            let ru = camera.fx * xn + camera.cx - px;
            let rv = camera.fy * yn + camera.cy - py;
            let e = crate::arch::sqrt_f32(ru * ru + rv * rv);
            if !e.is_finite() {
                continue;
            }
            let wt = if e <= delta { 1.0 } else { delta / e };
            // d(u, v) / d(rho, omega) for the left perturbation exp(xi) T.
            let (fx, fy) = (camera.fx, camera.fy);
            let ju = [
                fx * iz,
                0.0,
                -fx * xn * iz,
                -fx * xn * yn,
                fx * (1.0 + xn * xn),
                -fx * yn,
            ];
            let jv = [
                0.0,
                fy * iz,
                -fy * yn * iz,
                -fy * (1.0 + yn * yn),
                fy * xn * yn,
                fy * xn,
            ];
            for i in 0..6 {
                g[i] += wt * (ju[i] * ru + jv[i] * rv);
                for j in i..6 {
                    h[i][j] += wt * (ju[i] * ju[j] + jv[i] * jv[j]);
                }
            }
            used += 1;
        }
        if used < 3 {
            break;
        }
        for i in 0..6 {
            for j in 0..i {
                h[i][j] = h[j][i];
            }
        }
        // Up to a few damping increases per iteration until the cost drops.
        let mut accepted = false;
        let mut converged = false;
        for _ in 0..6 {
            let mut a = h;
            for i in 0..6 {
                a[i][i] += damping * h[i][i].max(1e-6);
            }
            let Some(step) = solve(a, g.map(|v| -v)) else {
                damping *= 10.0;
                continue;
            };
            let next = Pose::exp(&step).compose(&pose);
            let next_cost = robust_cost(&next, world, pixels, camera, mask, delta);
            if next.is_finite() && next_cost <= cost {
                // Converged: a step under a micrometre / microradian, or a cost decrease
                // at the level of f32 rounding of the sum.
                let small = step.iter().all(|v| v.abs() < 1e-6) || cost - next_cost <= 1e-5 * cost;
                pose = next;
                cost = next_cost;
                damping = (damping * 0.1).max(1e-7);
                accepted = true;
                converged = small;
                break;
            }
            damping *= 10.0;
        }
        if !accepted || converged {
            break;
        }
    }
    pose.renormalised()
}

/// Estimates `camera_from_world` from `world[i] -> pixels[i]` (undistorted pixels of `camera`)
/// by RANSAC over P3P samples and robust refinement (see the module documentation). `prior`,
/// when given, is scored first. On success `inliers[i]` marks the final inliers.
///
/// Returns `Ok(None)` (all `inliers` false) when no pose has [`PnpConfig::min_inliers`]
/// inliers: too few points, all outliers, or every sample degenerate. Fails when `pixels` and
/// `world` differ in length, `inliers` is shorter, the camera is not valid
/// ([`PinholeCamera::is_valid`]) or `cfg` is out of range ([`PnpConfig::validate`]).
pub fn solve_pnp_ransac(
    world: &[[f32; 3]],
    pixels: &[Point2],
    camera: &PinholeCamera,
    prior: Option<Pose>,
    cfg: &PnpConfig,
    inliers: &mut [bool],
) -> Result<Option<PnpResult>, Error> {
    let n = world.len();
    if pixels.len() != n {
        return Err(Error::BadParameter(
            "solve_pnp_ransac: pixels and world differ in length",
        ));
    }
    if inliers.len() < n {
        return Err(Error::BadParameter(
            "solve_pnp_ransac: inliers shorter than world",
        ));
    }
    if !camera.is_valid() {
        return Err(Error::BadParameter("solve_pnp_ransac: camera"));
    }
    cfg.validate()?;
    let inliers = &mut inliers[..n];
    inliers.fill(false);
    if n < cfg.min_inliers {
        return Ok(None);
    }
    let t2 = cfg.threshold_px * cfg.threshold_px;
    let max_samples = cfg.max_iterations;

    let mut best: Option<Hypothesis> = None;
    let mut from_prior = false;
    let mut needed = max_samples;
    let update_needed =
        |count: usize| needed_iterations(count as f32 / n as f32, 4, cfg.confidence, max_samples);

    if let Some(prior) = prior.filter(Pose::is_finite) {
        let (count, cost) = score(&prior, world, pixels, camera, t2, inliers);
        let mut hyp = Hypothesis {
            pose: prior,
            count,
            cost,
        };
        // A prediction a few pixels off keeps only part of its inliers under the threshold;
        // one refinement on them recovers the rest before the skip test.
        if count >= cfg.min_inliers {
            let refined = refine(prior, world, pixels, camera, inliers, cfg);
            let (count, cost) = score(&refined, world, pixels, camera, t2, inliers);
            let candidate = Hypothesis {
                pose: refined,
                count,
                cost,
            };
            // The refinement is judged by the robust (MSAC) cost, not by the inlier count:
            // a better pose often has one or two fewer points just under the threshold.
            if candidate.cost <= hyp.cost {
                hyp = candidate;
            }
        }
        best = Some(hyp);
        from_prior = true;
        needed = update_needed(hyp.count);
        if hyp.count >= cfg.min_inliers && hyp.count as f32 >= cfg.prior_skip_ratio * n as f32 {
            needed = 0;
        }
    }

    let mut rng = XorShift32::new(cfg.seed);
    let mut samples = 0u32;
    while samples < needed.min(max_samples) {
        samples += 1;
        let Some(idx) = sample_distinct::<4>(&mut rng, n) else {
            continue;
        };
        let (Some(w), Some(p)) = (
            gather::<4, 3>(world, &idx),
            gather_pixels::<4>(pixels, &idx),
        ) else {
            continue;
        };
        let bearings = [
            camera.bearing(p[0]),
            camera.bearing(p[1]),
            camera.bearing(p[2]),
        ];
        let mut chosen: Option<(Pose, f32)> = None;
        for pose in p3p(&bearings, &[w[0], w[1], w[2]]) {
            if let Some(e2) = error_sq(&pose, camera, w[3], p[3]) {
                if chosen.is_none_or(|(_, e)| e2 < e) {
                    chosen = Some((pose, e2));
                }
            }
        }
        let Some((pose, e2)) = chosen else {
            continue;
        };
        if !(e2 < t2) {
            continue;
        }
        let (count, cost) = score(&pose, world, pixels, camera, t2, inliers);
        let hyp = Hypothesis { pose, count, cost };
        if better(&hyp, &best) {
            best = Some(hyp);
            from_prior = false;
            needed = update_needed(count);
        }
    }

    let Some(hyp) = best else {
        inliers.fill(false);
        return Ok(None);
    };
    if hyp.count < cfg.min_inliers {
        inliers.fill(false);
        return Ok(None);
    }

    // Refine on the hypothesis' inliers, re-classify, refine again.
    score(&hyp.pose, world, pixels, camera, t2, inliers);
    let mut pose = refine(hyp.pose, world, pixels, camera, inliers, cfg);
    score(&pose, world, pixels, camera, t2, inliers);
    pose = refine(pose, world, pixels, camera, inliers, cfg);
    let (mut count, cost) = score(&pose, world, pixels, camera, t2, inliers);
    if !(cost <= hyp.cost) {
        pose = hyp.pose;
        count = score(&pose, world, pixels, camera, t2, inliers).0;
    }
    if count < cfg.min_inliers {
        inliers.fill(false);
        return Ok(None);
    }
    let mut sum = 0f32;
    for ((w, p), m) in world.iter().zip(pixels).zip(inliers.iter()) {
        if *m {
            sum += error_sq(&pose, camera, *w, p.to_f32()).unwrap_or(0.0);
        }
    }
    let rms_px = crate::arch::sqrt_f32(sum / count as f32);
    Ok(Some(PnpResult {
        camera_from_world: pose,
        inliers: count,
        rms_px,
        samples,
        from_prior,
    }))
}

/// The entries of `data` at `idx`, or `None` when an index is out of range.
/// The pixels at `idx` as `f32` pairs; `None` when an index is out of range.
fn gather_pixels<const K: usize>(data: &[Point2], idx: &[usize; K]) -> Option<[[f32; 2]; K]> {
    let mut out = [[0f32; 2]; K];
    for (o, &i) in out.iter_mut().zip(idx) {
        *o = data.get(i)?.to_f32();
    }
    Some(out)
}

fn gather<const K: usize, const D: usize>(
    data: &[[f32; D]],
    idx: &[usize; K],
) -> Option<[[f32; D]; K]> {
    let mut out = [[0f32; D]; K];
    for (o, &i) in out.iter_mut().zip(idx) {
        *o = *data.get(i)?;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::se3::exp_so3;
    use std::vec::Vec;

    const CAM: PinholeCamera = PinholeCamera::TUM_FR1;

    struct Scene {
        world: Vec<[f32; 3]>,
        pixels: Vec<Point2>,
        outlier: Vec<bool>,
        pose: Pose,
    }

    fn uniform(rng: &mut XorShift32, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (f64::from(rng.next_u32()) / f64::from(u32::MAX))
    }

    fn gaussian(rng: &mut XorShift32) -> f64 {
        let u1 = uniform(rng, 1e-12, 1.0);
        let u2 = uniform(rng, 0.0, 1.0);
        (-2.0 * u1.ln()).sqrt() * (2.0 * core::f64::consts::PI * u2).cos()
    }

    /// `n` points over the 640x480 image at 0.8 to 4 m (indoor RGB-D depths), seen from a
    /// random pose; pixel noise `sigma` per axis; a fraction `outliers` replaced by uniform
    /// random pixels.
    fn scene(seed: u32, n: usize, sigma: f64, outliers: f64) -> Scene {
        let mut rng = XorShift32::new(seed);
        let axis = Vector3::new(
            uniform(&mut rng, -1.0, 1.0),
            uniform(&mut rng, -1.0, 1.0),
            uniform(&mut rng, -1.0, 1.0),
        )
        .normalize();
        let angle = uniform(&mut rng, 0.0, 0.8);
        let rotation = exp_so3(&(axis * angle).cast::<f32>());
        let translation = Vector3::new(
            uniform(&mut rng, -1.0, 1.0),
            uniform(&mut rng, -1.0, 1.0),
            uniform(&mut rng, -1.0, 1.0),
        )
        .cast::<f32>();
        let pose = Pose::new(rotation, translation);
        let inv = pose.inverse();
        let mut s = Scene {
            world: Vec::new(),
            pixels: Vec::new(),
            outlier: Vec::new(),
            pose,
        };
        for _ in 0..n {
            let px = [
                uniform(&mut rng, 0.0, 640.0) as f32,
                uniform(&mut rng, 0.0, 480.0) as f32,
            ];
            let depth = uniform(&mut rng, 0.8, 4.0) as f32;
            let pw = inv.transform_array(CAM.unproject(px, depth));
            // Observation from the (f32) pose, so that the true pose fits exactly at zero noise.
            let uv = CAM.project(pose.transform_array(pw)).unwrap();
            let is_outlier = uniform(&mut rng, 0.0, 1.0) < outliers;
            let obs = if is_outlier {
                [
                    uniform(&mut rng, 0.0, 640.0) as f32,
                    uniform(&mut rng, 0.0, 480.0) as f32,
                ]
            } else {
                [
                    uv[0] + (sigma * gaussian(&mut rng)) as f32,
                    uv[1] + (sigma * gaussian(&mut rng)) as f32,
                ]
            };
            s.world.push(pw);
            s.pixels.push(Point2::from_f32(obs[0], obs[1]));
            s.outlier.push(is_outlier);
        }
        s
    }

    /// (camera position error in metres, rotation error in degrees) of `est` against `truth`,
    /// both `camera_from_world`.
    fn pose_errors(est: &Pose, truth: &Pose) -> (f32, f32) {
        let dt = (est.inverse().translation - truth.inverse().translation).norm();
        let dr = est.compose(&truth.inverse()).angle().to_degrees();
        (dt, dr)
    }

    fn run(s: &Scene, prior: Option<Pose>, cfg: &PnpConfig) -> (PnpResult, Vec<bool>) {
        let mut mask = std::vec![false; s.world.len()];
        let r = solve_pnp_ransac(&s.world, &s.pixels, &CAM, prior, cfg, &mut mask)
            .unwrap()
            .expect("a pose");
        (r, mask)
    }

    /// Runs `trials` scenes and returns the worst (position, rotation) errors and the largest
    /// sample count, after checking the inlier flags.
    fn accuracy(trials: u32, sigma: f64, outliers: f64) -> (f32, f32, f32, u32) {
        let cfg = PnpConfig::default();
        let (mut worst_t, mut worst_r, mut worst_rms, mut most_samples) = (0f32, 0f32, 0f32, 0);
        for seed in 1..=trials {
            let s = scene(seed, 200, sigma, outliers);
            let (r, mask) = run(&s, None, &cfg);
            let (dt, dr) = pose_errors(&r.camera_from_world, &s.pose);
            worst_t = worst_t.max(dt);
            worst_r = worst_r.max(dr);
            worst_rms = worst_rms.max(r.rms_px);
            most_samples = most_samples.max(r.samples);
            let true_in = s.outlier.iter().filter(|o| !**o).count();
            let kept = mask
                .iter()
                .zip(&s.outlier)
                .filter(|(m, o)| **m && !**o)
                .count();
            let wrong = mask
                .iter()
                .zip(&s.outlier)
                .filter(|(m, o)| **m && **o)
                .count();
            assert!(
                kept * 100 >= true_in * 97,
                "seed {seed}: kept {kept}/{true_in}"
            );
            assert!(wrong <= 2, "seed {seed}: {wrong} outliers accepted");
            assert_eq!(r.inliers, mask.iter().filter(|m| **m).count());
            assert!(!r.from_prior);
        }
        (worst_t, worst_r, worst_rms, most_samples)
    }

    #[test]
    fn recovers_pose_with_half_pixel_noise_and_30_percent_outliers() {
        let (dt, dr, rms, samples) = accuracy(50, 0.5, 0.3);
        std::println!(
            "pnp sigma 0.5 px, 30% outliers, 200 points, 50 scenes: worst position error \
             {:.3} mm, rotation {dr:.4} deg, rms {rms:.3} px, at most {samples} samples",
            dt * 1e3
        );
        assert!(dt < 1.5e-3 && dr < 0.05, "{dt} m, {dr} deg");
    }

    #[test]
    fn recovers_pose_to_a_millimetre_at_low_noise() {
        let (dt, dr, rms, samples) = accuracy(50, 0.1, 0.3);
        std::println!(
            "pnp sigma 0.1 px, 30% outliers, 200 points, 50 scenes: worst position error \
             {:.3} mm, rotation {dr:.4} deg, rms {rms:.3} px, at most {samples} samples",
            dt * 1e3
        );
        assert!(dt < 1e-3 && dr < 0.05, "{dt} m, {dr} deg");
    }

    #[test]
    fn good_prior_skips_sampling() {
        let s = scene(77, 200, 0.5, 0.3);
        // A constant-velocity prediction that is off by 1 cm and 0.3 degrees.
        let nudge = Pose::exp(&[0.01, -0.005, 0.003, 0.003, -0.002, 0.004]);
        let prior = nudge.compose(&s.pose);
        let (r, _) = run(&s, Some(prior), &PnpConfig::default());
        assert_eq!(r.samples, 0);
        assert!(r.from_prior);
        let (dt, dr) = pose_errors(&r.camera_from_world, &s.pose);
        std::println!("pnp prior only: {:.3} mm, {dr:.4} deg", dt * 1e3);
        assert!(dt < 1.5e-3 && dr < 0.05, "{dt} m, {dr} deg");
        // With sampling disabled the prior alone still gives the pose.
        let cfg = PnpConfig {
            max_iterations: 0,
            prior_skip_ratio: 2.0,
            ..PnpConfig::default()
        };
        let (r, _) = run(&s, Some(prior), &cfg);
        assert_eq!(r.samples, 0);
        assert!(pose_errors(&r.camera_from_world, &s.pose).0 < 1.5e-3);
    }

    #[test]
    fn prior_never_lengthens_the_search_and_bad_prior_falls_back() {
        let never_skip = PnpConfig {
            prior_skip_ratio: 2.0,
            ..PnpConfig::default()
        };
        let (mut with_total, mut without_total) = (0, 0);
        for seed in 100..120 {
            let s = scene(seed, 200, 0.5, 0.5);
            let (with_prior, _) = run(&s, Some(s.pose), &never_skip);
            let (without, _) = run(&s, None, &never_skip);
            // The same samples are drawn; the prior only raises the best count earlier.
            assert!(with_prior.samples <= without.samples);
            with_total += with_prior.samples;
            without_total += without.samples;
        }
        std::println!(
            "pnp samples over 20 scenes at 50% outliers, exact prior but never skipping: \
             {with_total}, without prior: {without_total}"
        );
        let s = scene(78, 200, 0.5, 0.3);
        // A prediction far off (a jump): sampling finds the pose anyway.
        let wrong = Pose::exp(&[0.5, 0.3, -0.4, 0.3, 0.2, -0.1]).compose(&s.pose);
        let (r, _) = run(&s, Some(wrong), &PnpConfig::default());
        assert!(r.samples > 0 && !r.from_prior);
        let (dt, dr) = pose_errors(&r.camera_from_world, &s.pose);
        assert!(dt < 1.5e-3 && dr < 0.05, "{dt} m, {dr} deg");
    }

    #[test]
    fn too_few_points_or_all_outliers_give_none() {
        let cfg = PnpConfig::default();
        let mut mask = [true; 200];
        let s = scene(5, 9, 0.0, 0.0);
        let r = solve_pnp_ransac(&s.world, &s.pixels, &CAM, None, &cfg, &mut mask).unwrap();
        assert!(r.is_none());
        assert!(mask.iter().take(9).all(|m| !*m));
        let r = solve_pnp_ransac(&[], &[], &CAM, None, &cfg, &mut mask).unwrap();
        assert!(r.is_none());
        let s = scene(6, 200, 0.0, 1.0);
        let r = solve_pnp_ransac(&s.world, &s.pixels, &CAM, Some(s.pose), &cfg, &mut mask);
        assert_eq!(r, Ok(None));
        assert!(mask.iter().all(|m| !*m));
        // Every point the same: every sample is degenerate.
        let world = [[0.1f32, 0.2, 2.0]; 50];
        let pixels = [Point2::from_f32(300.0, 200.0); 50];
        let r = solve_pnp_ransac(&world, &pixels, &CAM, None, &cfg, &mut mask).unwrap();
        assert!(r.is_none());
    }

    #[test]
    fn bad_input_is_an_error() {
        let cfg = PnpConfig::default();
        let s = scene(7, 50, 0.5, 0.0);
        let mut mask = [false; 50];
        let bad = |r: Result<Option<PnpResult>, Error>| matches!(r, Err(Error::BadParameter(_)));
        assert!(bad(solve_pnp_ransac(
            &s.world,
            &s.pixels[..49],
            &CAM,
            None,
            &cfg,
            &mut mask
        )));
        assert!(bad(solve_pnp_ransac(
            &s.world,
            &s.pixels,
            &CAM,
            None,
            &cfg,
            &mut mask[..49]
        )));
        let flat = PinholeCamera::new(0.0, 500.0, 320.0, 240.0);
        assert!(bad(solve_pnp_ransac(
            &s.world, &s.pixels, &flat, None, &cfg, &mut mask
        )));
        for broken in [
            PnpConfig {
                threshold_px: 0.0,
                ..cfg
            },
            PnpConfig {
                threshold_px: f32::NAN,
                ..cfg
            },
            PnpConfig {
                confidence: 1.0,
                ..cfg
            },
            PnpConfig {
                huber_delta_px: -1.0,
                ..cfg
            },
            PnpConfig {
                min_inliers: 3,
                ..cfg
            },
            PnpConfig {
                prior_skip_ratio: f32::NAN,
                ..cfg
            },
        ] {
            assert!(bad(solve_pnp_ransac(
                &s.world, &s.pixels, &CAM, None, &broken, &mut mask
            )));
        }
    }

    #[test]
    fn non_finite_and_far_correspondences_are_outliers() {
        let mut s = scene(8, 200, 0.5, 0.2);
        for i in (0..200).step_by(10) {
            s.world[i][i % 3] = f32::NAN;
            // The farthest a pixel can be (a fixed-point pixel is never infinite).
            s.pixels[i + 5].x = fixed::types::I16F16::MAX;
        }
        let bad_prior = Pose::new(s.pose.rotation, Vector3::new(f32::NAN, 0.0, 0.0));
        let (r, mask) = run(&s, Some(bad_prior), &PnpConfig::default());
        for i in (0..200).step_by(10) {
            assert!(!mask[i] && !mask[i + 5]);
        }
        assert!(r.camera_from_world.is_finite() && r.rms_px.is_finite());
        let (dt, dr) = pose_errors(&r.camera_from_world, &s.pose);
        assert!(dt < 2e-3 && dr < 0.1, "{dt} m, {dr} deg");
    }

    #[test]
    fn same_seed_same_result() {
        let s = scene(9, 150, 0.5, 0.3);
        let (a, _) = run(&s, None, &PnpConfig::default());
        let (b, _) = run(&s, None, &PnpConfig::default());
        assert_eq!(a, b);
    }
}
