//! The coarse filter of dynamic-point rejection: triangle side-length voting (the Xi'an
//! study's first stage).
//!
//! A rigid motion keeps the distance between any two static points: the side lengths of a
//! triangle of static points are the same in the keyframe and now. A side that changed
//! cannot say which of its ends moved, so every point of an inconsistent triangle gets a
//! vote (the study's two-way voting); a point on a moving object collects many votes, a
//! static one only those of the triangles it shares with moving points.
//!
//! - **Triangles.** Point `i` of the `n` in the set owns `triangles_per_point` tested
//!   triangles `(i, j, k)`, with `j` and `k` drawn from the seeded generator among all points
//!   (distinct, and not `i`; at most three draws per triangle, since a triangle may not be
//!   testable), so each point takes part in about three times as many. Triangles spanning
//!   the whole image make the vote of a point depend on the scene's static majority, not on
//!   its neighbours, which on a moving object are moving too (`docs/decisions.md`).
//! - **The 3-D test**, when the three points have depth in this frame (at the pixel nearest
//!   each, and only where its four neighbours agree, so not on a depth edge): each side's length in
//!   the keyframe (between the points' world positions, from the keyframe's depth) against its
//!   length between the points back-projected with this frame's depth. The two may differ by
//!   `side_sigmas` standard deviations of their difference, at least `min_tolerance_m`. A
//!   depth camera measures a point well across its ray (`z * pixel_noise_px / f`) and poorly
//!   along it (`depth_noise_m + depth_noise_per_m2 * z^2`), so each of the four points (two
//!   ends, in the keyframe and now) adds `s_across^2 + (s_along^2 - s_across^2) (u . r)^2` to
//!   the variance, `u` the side's direction and `r` the point's ray in that view. A triangle
//!   with a side whose tolerance exceeds `max_tolerance_m` is not tested (far points' depth is
//!   too noisy to tell a moving point), and does not count in the score.
//! - **The 2-D test** for frames without depth (the study's): the ratio of each side's pixel
//!   length now to
//!   its length in the keyframe; the triangle is inconsistent when the largest ratio exceeds
//!   the smallest by more than `ratio_tolerance` (a common scale change, from moving along
//!   the optical axis, is allowed). Triangles with a keyframe side shorter than
//!   `min_side_px` are not tested.
//! - **Score.** A point's score is the share of its tested triangles that were inconsistent,
//!   as a [`U0F8`] (255 = all). The threshold adapts to the scene: `m + threshold_fraction *
//!   (1 - m)`, `m` the median score, so that in a scene where many points move (and static
//!   points share more triangles with them) the bar rises with the static points' score. A
//!   point is removed when its score passes the threshold and it has at least `min_votes`
//!   votes. The score stays with the point as its dynamic score.

use fixed::types::U0F8;
use heapless::Vec;

use crate::geometry::camera::PinholeCamera;
use crate::geometry::random::XorShift32;
use crate::geometry::Point2;
use crate::image::DepthView;

/// Parameters of the triangle voting, each with its default.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct VotingConfig {
    /// Triangles each point owns. Default 8 (each point then takes part in about 24).
    pub triangles_per_point: usize,
    /// Depth noise along the ray, constant part, metres. Default 0.001.
    pub depth_noise_m: f32,
    /// Depth noise along the ray, the part that grows with the squared depth, per metre.
    /// Default 0.0025 (a Kinect's is about 0.0014, plus its disparity quantisation).
    pub depth_noise_per_m2: f32,
    /// Position noise across the ray, pixels. Default 0.5.
    pub pixel_noise_px: f32,
    /// Standard deviations of a side's length change that are accepted. Default 3.
    pub side_sigmas: f32,
    /// Smallest accepted change of a side's length, metres. Default 0.01.
    pub min_tolerance_m: f32,
    /// A triangle with a side whose tolerance exceeds this is not tested, metres. Default
    /// 0.12.
    pub max_tolerance_m: f32,
    /// 2-D test: the largest side ratio may exceed the smallest by this fraction. Default 0.15.
    pub ratio_tolerance: f32,
    /// 2-D test: triangles with a keyframe side shorter than this are not tested, pixels.
    /// Default 8.
    pub min_side_px: f32,
    /// Where between the median score and 1 the removal threshold lies. Default 0.3.
    pub threshold_fraction: f32,
    /// Fewest votes for a point to be removed. Default 3.
    pub min_votes: u16,
    /// Fewest points for the voting to run (with fewer, every point passes). Default 12.
    pub min_points: usize,
    /// Seed of the triangle draws. Default 7.
    pub seed: u32,
}

impl Default for VotingConfig {
    fn default() -> Self {
        Self {
            triangles_per_point: 8,
            depth_noise_m: 0.001,
            depth_noise_per_m2: 0.0025,
            pixel_noise_px: 0.5,
            side_sigmas: 3.0,
            min_tolerance_m: 0.01,
            max_tolerance_m: 0.12,
            ratio_tolerance: 0.15,
            min_side_px: 8.0,
            threshold_fraction: 0.3,
            min_votes: 3,
            min_points: 12,
            seed: 7,
        }
    }
}

/// What the voting did on one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct VotingSummary {
    /// Triangles tested with 3-D side lengths.
    pub tested_3d: usize,
    /// Triangles tested with 2-D side ratios.
    pub tested_2d: usize,
    /// Triangles found inconsistent.
    pub inconsistent: usize,
    /// The removal threshold (raw [`U0F8`] bits; 255 when the voting did not run).
    pub threshold: u8,
    /// Points removed.
    pub removed: usize,
}

/// The voting's per-point scratch, `N` points: each point's position now in camera
/// coordinates (with its depth, 0 when it has none), and its votes and tested triangles.
#[derive(Debug)]
pub struct VotingScratch<const N: usize> {
    current_cam: Vec<[f32; 3], N>,
    /// Each point's noise in the keyframe and now: its unit ray, its variance across the ray
    /// and the excess of the variance along it.
    keyframe_noise: Vec<PointNoise, N>,
    current_noise: Vec<PointNoise, N>,
    votes: Vec<u16, N>,
    seen: Vec<u16, N>,
    /// Indices of the points taking part.
    members: Vec<u16, N>,
    /// Indices of the points the second pass draws partners from.
    partners: Vec<u16, N>,
    /// Histogram of the scores, for their median.
    histogram: [u16; 256],
}

impl<const N: usize> Default for VotingScratch<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> VotingScratch<N> {
    /// Empty scratch.
    pub const fn new() -> Self {
        Self {
            current_cam: Vec::new(),
            keyframe_noise: Vec::new(),
            current_noise: Vec::new(),
            votes: Vec::new(),
            seen: Vec::new(),
            members: Vec::new(),
            partners: Vec::new(),
            histogram: [0; 256],
        }
    }
}

/// A point's position noise in one view: its unit ray, the variance across the ray and the
/// excess of the variance along it over that across.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PointNoise {
    /// Unit ray from the camera centre.
    pub ray: [f32; 3],
    /// Variance across the ray, m^2.
    pub across: f32,
    /// Variance along the ray minus `across`, m^2.
    pub along_excess: f32,
}

impl PointNoise {
    /// The noise of a point `p` seen from a camera centred at the origin, with `cfg`'s model
    /// and focal length `focal_px`.
    fn of(p: [f32; 3], cfg: &VotingConfig, focal_px: f32) -> Self {
        let range = crate::arch::sqrt_f32(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
        if range <= 0.0 || !range.is_finite() {
            return Self::default();
        }
        let ray = [p[0] / range, p[1] / range, p[2] / range];
        let along = cfg.depth_noise_m + cfg.depth_noise_per_m2 * range * range;
        let across = range * cfg.pixel_noise_px / focal_px.max(1.0);
        Self {
            ray,
            across: across * across,
            along_excess: (along * along - across * across).max(0.0),
        }
    }

    /// Its variance along the unit direction `u`.
    fn variance_along(&self, u: [f32; 3]) -> f32 {
        let c = u[0] * self.ray[0] + u[1] * self.ray[1] + u[2] * self.ray[2];
        self.across + self.along_excess * c * c
    }
}

/// The points the voting reads: for each, where the keyframe saw it (pixels), its world
/// position (from the keyframe's depth, metres), and where it is now (pixels).
#[derive(Debug, Clone, Copy)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct VotingInput<'a> {
    /// Keyframe pixels.
    pub keyframe_px: &'a [Point2],
    /// World positions, metres.
    pub world: &'a [[f32; 3]],
    /// Pixels now.
    pub current_px: &'a [Point2],
    /// This frame's depth, when there is one.
    pub depth: Option<&'a DepthView<'a>>,
    /// The camera (to back-project this frame's points).
    pub camera: &'a PinholeCamera,
    /// The keyframe camera's centre in the world, metres.
    pub keyframe_centre: [f32; 3],
    /// Depth accepted, metres (near, far).
    pub depth_range_m: (f32, f32),
}

/// Pixel distance of two points.
fn dist2(a: &Point2, b: &Point2) -> f32 {
    crate::arch::sqrt_f32(a.distance_sq(b))
}

/// Unit vector and length of `a - b` (`None` for coincident points).
fn direction(a: &[f32; 3], b: &[f32; 3]) -> Option<([f32; 3], f32)> {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let l = crate::arch::sqrt_f32(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    (l > 1e-6 && l.is_finite()).then(|| ([d[0] / l, d[1] / l, d[2] / l], l))
}

/// The per-point columns the triangle tests read.
struct Views<'a> {
    current_cam: &'a [[f32; 3]],
    keyframe_noise: &'a [PointNoise],
    current_noise: &'a [PointNoise],
}

/// One voting pass: each of `owners` gets up to `cfg.triangles_per_point` tested triangles
/// with two partners drawn from `partners`; the ends of each changed side get a vote in
/// `votes` and every end a count in `seen` (all three points when `owner_only` is false, the
/// owner alone otherwise).
#[allow(clippy::too_many_arguments)]
fn vote_pass(
    input: &VotingInput<'_>,
    views: &Views<'_>,
    cfg: &VotingConfig,
    owners: &[u16],
    partners: &[u16],
    owner_only: bool,
    rng: &mut XorShift32,
    votes: &mut [u16],
    seen: &mut [u16],
    summary: &mut VotingSummary,
) {
    votes.fill(0);
    seen.fill(0);
    let p32 = u32::try_from(partners.len()).unwrap_or(u32::MAX);
    for &i in owners {
        let i = usize::from(i);
        // Up to three draws per triangle, so that an owner among far points still gets its
        // tested triangles.
        let mut tested = 0;
        for _ in 0..cfg.triangles_per_point.saturating_mul(3) {
            if tested >= cfg.triangles_per_point {
                break;
            }
            let Some((j, k)) = draw_partners(rng, p32, partners, i) else {
                continue;
            };
            let t = [i, j, k];
            let Some((changed, three_d)) = triangle_consistent(input, views, cfg, t) else {
                continue;
            };
            tested += 1;
            if three_d {
                summary.tested_3d += 1;
            } else {
                summary.tested_2d += 1;
            }
            if changed.iter().any(|&c| c) {
                summary.inconsistent += 1;
            }
            // Each point is an end of two sides; each end of a changed side gets a vote.
            for (side, &c) in changed.iter().enumerate() {
                let (Some(&a), Some(&b)) = (t.get(side), t.get((side + 1) % 3)) else {
                    continue;
                };
                for v in [a, b] {
                    if owner_only && v != i {
                        continue;
                    }
                    if let Some(s) = seen.get_mut(v) {
                        *s = s.saturating_add(1);
                    }
                    if c {
                        if let Some(s) = votes.get_mut(v) {
                            *s = s.saturating_add(1);
                        }
                    }
                }
            }
        }
    }
}

/// Two distinct point indices from `partners` (`p32` of them), neither `i` (`None` after 16
/// draws without).
fn draw_partners(
    rng: &mut XorShift32,
    p32: u32,
    partners: &[u16],
    i: usize,
) -> Option<(usize, usize)> {
    for _ in 0..16 {
        let a = usize::try_from(rng.below(p32)).ok()?;
        let b = usize::try_from(rng.below(p32)).ok()?;
        let (j, k) = (
            usize::from(*partners.get(a)?),
            usize::from(*partners.get(b)?),
        );
        if j != i && k != i && j != k {
            return Some((j, k));
        }
    }
    None
}

/// Which sides of the triangle `t` (`t0-t1`, `t1-t2`, `t2-t0`) changed, and whether it was
/// tested in 3-D; `None` when it cannot be tested. The 2-D test judges the triangle as a whole:
/// all its sides changed or none.
fn triangle_consistent(
    input: &VotingInput<'_>,
    views: &Views<'_>,
    cfg: &VotingConfig,
    t: [usize; 3],
) -> Option<([bool; 3], bool)> {
    let sides = [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])];
    let cam = views.current_cam;
    let cur = |i: usize| cam.get(i).filter(|p| p[2] > 0.0);
    if t.iter().all(|&i| cur(i).is_some()) {
        let mut changed = [false; 3];
        for (side, (a, b)) in changed.iter_mut().zip(sides) {
            let (ua, la) = direction(input.world.get(a)?, input.world.get(b)?)?;
            let (ub, lb) = direction(cur(a)?, cur(b)?)?;
            let (ka, kb) = (views.keyframe_noise.get(a)?, views.keyframe_noise.get(b)?);
            let (ca, cb) = (views.current_noise.get(a)?, views.current_noise.get(b)?);
            let var = ka.variance_along(ua)
                + kb.variance_along(ua)
                + ca.variance_along(ub)
                + cb.variance_along(ub);
            let tol = (cfg.side_sigmas * crate::arch::sqrt_f32(var)).max(cfg.min_tolerance_m);
            if tol.is_nan() || tol > cfg.max_tolerance_m {
                return None;
            }
            *side = (la - lb).abs() > tol;
        }
        return Some((changed, true));
    }
    if input.depth.is_some() {
        // A frame with depth tests in 3-D only: the ratio test misreads the perspective change
        // of a translating camera as motion (`docs/decisions.md`).
        return None;
    }
    let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
    for (a, b) in sides {
        let before = dist2(input.keyframe_px.get(a)?, input.keyframe_px.get(b)?);
        if before.is_nan() || before < cfg.min_side_px {
            return None;
        }
        let ratio = dist2(input.current_px.get(a)?, input.current_px.get(b)?) / before;
        lo = lo.min(ratio);
        hi = hi.max(ratio);
    }
    let changed = hi > lo * (1.0 + cfg.ratio_tolerance);
    Some(([changed; 3], false))
}

/// Votes over the triangles of the points in `input` (all columns of one length `n`), writes
/// each point's score into `scores` and clears the status of the points removed. Points whose
/// `status` is already false take no part and keep it. Every point passes (score 0) when
/// fewer than `cfg.min_points` take part.
pub fn vote<const N: usize>(
    input: &VotingInput<'_>,
    cfg: &VotingConfig,
    scratch: &mut VotingScratch<N>,
    scores: &mut [U0F8],
    status: &mut [bool],
) -> VotingSummary {
    let n = input
        .current_px
        .len()
        .min(status.len())
        .min(scores.len())
        .min(N);
    let mut summary = VotingSummary {
        threshold: u8::MAX,
        ..VotingSummary::default()
    };
    scores.fill(U0F8::ZERO);
    // The points taking part, as indices into the columns: compacted into the scratch.
    scratch.current_cam.clear();
    scratch.keyframe_noise.clear();
    scratch.current_noise.clear();
    scratch.votes.clear();
    scratch.seen.clear();
    let (near, far) = input.depth_range_m;
    let focal = input.camera.fx;
    let c = input.keyframe_centre;
    for ((px, w), &s) in input
        .current_px
        .iter()
        .zip(input.world)
        .zip(status.iter())
        .take(n)
    {
        let mut p = [0.0f32; 3];
        if s {
            if let Some(d) = input.depth {
                let [x, y] = px.to_f32();
                if let Some(z) = smooth_depth(d, x, y).filter(|z| *z >= near && *z <= far) {
                    p = input.camera.unproject([x, y], z);
                }
            }
        }
        let from_keyframe = [w[0] - c[0], w[1] - c[1], w[2] - c[2]];
        // At most N points: the pushes fit.
        let _ = scratch
            .keyframe_noise
            .push(PointNoise::of(from_keyframe, cfg, focal));
        let _ = scratch.current_noise.push(PointNoise::of(p, cfg, focal));
        let _ = scratch.current_cam.push(p);
        let _ = scratch.votes.push(0);
        let _ = scratch.seen.push(0);
    }
    let taking_part = status.iter().take(n).filter(|&&s| s).count();
    if taking_part < cfg.min_points.max(3) {
        return summary;
    }
    // Pass 1: every point against every other; the points scoring above the median are
    // suspects. Pass 2: every point against the others (mostly static while fewer than half
    // the points move), owner only.
    scratch.members.clear();
    for (i, _) in status.iter().take(n).enumerate().filter(|(_, &s)| s) {
        let Ok(i) = u16::try_from(i) else { break };
        let _ = scratch.members.push(i);
    }
    let mut rng = XorShift32::new(cfg.seed);
    let views = Views {
        current_cam: &scratch.current_cam,
        keyframe_noise: &scratch.keyframe_noise,
        current_noise: &scratch.current_noise,
    };
    vote_pass(
        input,
        &views,
        cfg,
        &scratch.members,
        &scratch.members,
        false,
        &mut rng,
        &mut scratch.votes,
        &mut scratch.seen,
        &mut summary,
    );
    let pass1 = |i: u16| -> u8 {
        let v = scratch.votes.get(usize::from(i)).copied().unwrap_or(0);
        let s = scratch.seen.get(usize::from(i)).copied().unwrap_or(0);
        if s == 0 {
            return u8::MAX;
        }
        u8::try_from((u32::from(v) * 256 / u32::from(s)).min(255)).unwrap_or(u8::MAX)
    };
    let histogram = &mut scratch.histogram;
    histogram.fill(0);
    for &i in scratch.members.iter() {
        if let Some(h) = histogram.get_mut(usize::from(pass1(i))) {
            *h = h.saturating_add(1);
        }
    }
    let median1 = histogram_median(histogram, scratch.members.len());
    scratch.partners.clear();
    for &i in scratch.members.iter() {
        if pass1(i) <= median1 {
            let _ = scratch.partners.push(i);
        }
    }
    if scratch.partners.len() >= 3 {
        vote_pass(
            input,
            &views,
            cfg,
            &scratch.members,
            &scratch.partners,
            true,
            &mut rng,
            &mut scratch.votes,
            &mut scratch.seen,
            &mut summary,
        );
    }
    // Scores, and their histogram for the median.
    let histogram = &mut scratch.histogram;
    histogram.fill(0);
    for ((score, (&v, &s)), &st) in scores
        .iter_mut()
        .zip(scratch.votes.iter().zip(scratch.seen.iter()))
        .zip(status.iter())
    {
        if !st || s == 0 {
            continue;
        }
        let raw = (u32::from(v) * 256 / u32::from(s)).min(255);
        let raw = u8::try_from(raw).unwrap_or(u8::MAX);
        *score = U0F8::from_bits(raw);
        if let Some(h) = histogram.get_mut(usize::from(raw)) {
            *h = h.saturating_add(1);
        }
    }
    let median = histogram_median(histogram, taking_part);
    let fraction = cfg.threshold_fraction.clamp(0.0, 1.0);
    let threshold = f32::from(median) + fraction * (255.0 - f32::from(median));
    // In 0..=255 by the clamp above.
    let threshold = threshold.clamp(0.0, 255.0) as u8;
    summary.threshold = threshold;
    for ((st, score), &v) in status
        .iter_mut()
        .zip(scores.iter())
        .zip(scratch.votes.iter())
    {
        if *st && score.to_bits() > threshold && v >= cfg.min_votes {
            *st = false;
            summary.removed += 1;
        }
    }
    summary
}

/// The depth at the pixel nearest `(x, y)` when its four neighbours agree with it (within 3%
/// and 1 cm): a point on a depth edge, where a pixel's error in the flow would take the other
/// side's depth, has none.
fn smooth_depth(d: &DepthView<'_>, x: f32, y: f32) -> Option<f32> {
    let z = d.metres_at(x, y)?;
    let tol = 0.01 + 0.03 * z;
    [(-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0)]
        .iter()
        .all(|(dx, dy)| {
            d.metres_at(x + dx, y + dy)
                .is_some_and(|n| (n - z).abs() <= tol)
        })
        .then_some(z)
}

/// The median (lower middle) of `count` values given as a 256-bin histogram.
fn histogram_median(histogram: &[u16; 256], count: usize) -> u8 {
    let half = count.saturating_sub(1) / 2;
    let mut seen = 0usize;
    for (value, &h) in histogram.iter().enumerate() {
        seen += usize::from(h);
        if seen > half {
            return u8::try_from(value).unwrap_or(u8::MAX);
        }
    }
    0
}
