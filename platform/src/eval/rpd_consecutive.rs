//! RPD as the AGH study (Budzyński and Dziuba) defines it in its Eq. 10: the translational error
//! of each consecutive relative pose divided by the ground-truth distance of that step, averaged
//! over the steps. It is a different number from the segment-based drift of
//! [`mod@crate::eval::rpd`] (KITTI style, over path segments of a given length); the two are
//! kept and named apart: "RPD (AGH Eq. 10)" here, "drift per distance (KITTI segments)" there.
//!
//! Defined exactly as follows.
//!
//! 1. The estimate is associated with the ground truth as for the ATE (`associate.py`: pairs
//!    within `max_difference` after `offset`). A **step** is a pair of consecutive estimated
//!    poses `(T_i, T_i+1)` (sorted by stamp) that both associate, with ground-truth poses
//!    `T*_i` and `T*_i+1`. Poses that do not associate break the chain: no step spans them.
//! 2. The relative motions are `A = T_i^-1 T_i+1` (its translation multiplied by `scale`, the
//!    Sim(3) scale of monocular runs, as [`mod@crate::eval::increments`] does) and
//!    `B = T*_i^-1 T*_i+1`; the error of the step is `e_i = |trans(A^-1 B)|`, metres. (Its norm
//!    is `|trans(B) - trans(A)|` whatever the order of the product, so `e_i` is the `step err`
//!    of the consecutive-pose increments.)
//! 3. `d_i = |trans(B)|` is the ground-truth distance between the two poses, metres.
//! 4. A step with `d_i < min_distance` (or `d_i = 0`) is **skipped** and counted: when the
//!    camera stands still the ratio is undefined (`d = 0`), and when it barely moves the ratio
//!    is the estimate's per-frame noise (or the ground truth's) divided by almost nothing, and
//!    a few such steps decide the mean. The default is [`DEFAULT_MIN_DISTANCE`], 1 mm.
//! 5. `RPD = mean over the kept steps of e_i / d_i` (a ratio, m/m; times 100 in percent). The
//!    median and maximum are reported beside the study's mean.

use crate::dataset::associate::{associate, DEFAULT_MAX_DIFFERENCE};
use crate::error::{Error, Result};
use crate::eval::stats::Stats;
use crate::trajectory::Trajectory;

/// The default smallest ground-truth distance of a counted step: 1 mm.
pub const DEFAULT_MIN_DISTANCE: f64 = 1e-3;

/// Options of [`rpd_consecutive`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RpdConsecutiveOptions {
    /// Steps whose ground-truth distance is below this are skipped, metres.
    pub min_distance: f64,
    /// Largest stamp difference of an associated pair, seconds (as the ATE's).
    pub max_difference: f64,
    /// Added to the estimate's stamps before association, seconds.
    pub offset: f64,
    /// Multiplies the estimate's relative translations (the Sim(3) scale for monocular runs).
    pub scale: f64,
}

impl Default for RpdConsecutiveOptions {
    /// [`DEFAULT_MIN_DISTANCE`], the ATE's association, scale 1.
    fn default() -> Self {
        RpdConsecutiveOptions {
            min_distance: DEFAULT_MIN_DISTANCE,
            max_difference: DEFAULT_MAX_DIFFERENCE,
            offset: 0.0,
            scale: 1.0,
        }
    }
}

/// The result of [`rpd_consecutive`].
#[derive(Debug, Clone, PartialEq)]
pub struct RpdConsecutiveResult {
    /// The options used.
    pub options: RpdConsecutiveOptions,
    /// Steps whose two poses both associate (kept and skipped).
    pub steps: usize,
    /// Steps skipped because their ground-truth distance is below `min_distance`.
    pub skipped: usize,
    /// Statistics of `e_i / d_i` over the kept steps (the mean is the study's RPD); `None`
    /// when no step was kept.
    pub ratio: Option<Stats>,
    /// Statistics of the step errors `e_i` over the kept steps, metres.
    pub error_m: Option<Stats>,
}

/// Computes the AGH study's RPD (Eq. 10) of `est` against `gt` (see the module documentation).
///
/// Errors when `min_distance` is negative or not a number or `scale` is not positive. When no
/// step has both poses associated (`steps == 0`), or every step is skipped, the result has no
/// statistics (an estimate at 30 Hz against a 10 Hz ground truth has no step at 20 ms).
pub fn rpd_consecutive(
    gt: &Trajectory,
    est: &Trajectory,
    options: &RpdConsecutiveOptions,
) -> Result<RpdConsecutiveResult> {
    if !(options.min_distance.is_finite() && options.min_distance >= 0.0) {
        return Err(Error::data(format!(
            "the RPD (AGH Eq. 10) minimum step distance must be a number of metres >= 0, not {}",
            options.min_distance
        )));
    }
    if !(options.scale.is_finite() && options.scale > 0.0) {
        return Err(Error::data(format!(
            "the RPD (AGH Eq. 10) scale must be a positive number, not {}",
            options.scale
        )));
    }
    let mut gt_of: Vec<Option<usize>> = vec![None; est.len()];
    for (g, e) in associate(
        &gt.stamps(),
        &est.stamps(),
        options.offset,
        options.max_difference,
    ) {
        gt_of[e] = Some(g);
    }
    let mut steps = 0;
    let mut skipped = 0;
    let mut ratios = Vec::new();
    let mut errors = Vec::new();
    for k in 0..est.len().saturating_sub(1) {
        let (Some(a), Some(b)) = (gt_of[k], gt_of[k + 1]) else {
            continue;
        };
        steps += 1;
        let mut rel_est = est.poses[k].pose.inverse() * est.poses[k + 1].pose;
        rel_est.translation.vector *= options.scale;
        let rel_gt = gt.poses[a].pose.inverse() * gt.poses[b].pose;
        let d = rel_gt.translation.vector.norm();
        if d < options.min_distance || d == 0.0 {
            skipped += 1;
            continue;
        }
        let e = (rel_est.inverse() * rel_gt).translation.vector.norm();
        errors.push(e);
        ratios.push(e / d);
    }
    Ok(RpdConsecutiveResult {
        options: *options,
        steps,
        skipped,
        ratio: Stats::of(&ratios),
        error_m: Stats::of(&errors),
    })
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

    use super::*;
    use crate::trajectory::StampedPose;

    fn at(k: usize, p: [f64; 3], yaw_deg: f64) -> StampedPose {
        StampedPose {
            stamp: k as f64 / 30.0,
            pose: Isometry3::from_parts(
                Translation3::new(p[0], p[1], p[2]),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians()),
            ),
        }
    }

    /// Ground truth: 10 cm steps along x, then one step standing still, then 20 cm.
    fn gt() -> Trajectory {
        Trajectory::from_poses(vec![
            at(0, [0.0, 0.0, 0.0], 0.0),
            at(1, [0.1, 0.0, 0.0], 0.0),
            at(2, [0.2, 0.0, 0.0], 0.0),
            at(3, [0.2, 0.0, 0.0], 0.0),
            at(4, [0.4, 0.0, 0.0], 0.0),
        ])
    }

    #[test]
    fn hand_computed_steps_with_a_still_pair_skipped() {
        // Step 0: 11 cm for 10 -> 0.1. Step 1: exact -> 0. Step 2: GT still, estimate moves
        // 1 cm -> skipped. Step 3: 20 cm along x by the estimate's heading of 90 degrees, which
        // the ground truth makes along its own x: the relative translations are (0, -0.2, 0)
        // and (0.2, 0, 0), |difference| = 0.2 sqrt(2), over 0.2 m -> sqrt(2).
        let est = Trajectory::from_poses(vec![
            at(0, [0.0, 0.0, 0.0], 0.0),
            at(1, [0.11, 0.0, 0.0], 0.0),
            at(2, [0.21, 0.0, 0.0], 0.0),
            at(3, [0.22, 0.0, 0.0], 90.0),
            at(4, [0.42, 0.0, 0.0], 90.0),
        ]);
        let r = rpd_consecutive(&gt(), &est, &RpdConsecutiveOptions::default()).unwrap();
        assert_eq!((r.steps, r.skipped), (4, 1));
        let s = r.ratio.unwrap();
        assert_eq!(s.count, 3);
        let expected = (0.1 + 0.0 + 2f64.sqrt()) / 3.0;
        assert!(
            (s.mean - expected).abs() < 1e-12,
            "{} vs {expected}",
            s.mean
        );
        assert!((s.max - 2f64.sqrt()).abs() < 1e-12);
        assert!((r.error_m.unwrap().max - 0.2 * 2f64.sqrt()).abs() < 1e-12);
        // With no minimum the still pair is still skipped (the ratio is undefined)...
        let zero = RpdConsecutiveOptions {
            min_distance: 0.0,
            ..RpdConsecutiveOptions::default()
        };
        assert_eq!(rpd_consecutive(&gt(), &est, &zero).unwrap().skipped, 1);
        // ... and a minimum of 15 cm also skips the 10 cm steps.
        let long = RpdConsecutiveOptions {
            min_distance: 0.15,
            ..RpdConsecutiveOptions::default()
        };
        let r = rpd_consecutive(&gt(), &est, &long).unwrap();
        assert_eq!((r.steps, r.skipped), (4, 3));
        assert!((r.ratio.unwrap().mean - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn the_sim3_scale_multiplies_the_estimate_before_the_ratio() {
        // The estimate is the ground truth at half size: exact with scale 2, and at scale 1
        // every step is half its length short, a ratio of 0.5.
        let half = Trajectory::from_poses(
            gt().poses
                .iter()
                .map(|p| {
                    let mut p = *p;
                    p.pose.translation.vector *= 0.5;
                    p
                })
                .collect(),
        );
        let r = rpd_consecutive(&gt(), &half, &RpdConsecutiveOptions::default()).unwrap();
        assert!((r.ratio.unwrap().mean - 0.5).abs() < 1e-12);
        let scaled = RpdConsecutiveOptions {
            scale: 2.0,
            ..RpdConsecutiveOptions::default()
        };
        let r = rpd_consecutive(&gt(), &half, &scaled).unwrap();
        assert!(r.ratio.unwrap().max < 1e-12);
    }

    #[test]
    fn unassociated_poses_break_the_chain_and_bad_options_are_errors() {
        // Estimated pose 2 is 0.5 s off: steps 1-2 and 2-3 do not exist, 0-1 and 3-4 do.
        let mut poses = gt().poses;
        poses[2].stamp += 0.5;
        let est = Trajectory::from_poses(poses);
        let r = rpd_consecutive(&gt(), &est, &RpdConsecutiveOptions::default()).unwrap();
        // Sorted by stamp the estimate is 0, 1, 3, 4, (2 late): steps 0-1, 1-3 (GT 0.1 m, exact),
        // 3-4; pose 2 matches nothing.
        assert_eq!((r.steps, r.skipped), (3, 0));
        assert!(r.ratio.unwrap().max < 1e-12);
        let bad = RpdConsecutiveOptions {
            min_distance: f64::NAN,
            ..RpdConsecutiveOptions::default()
        };
        assert!(rpd_consecutive(&gt(), &est, &bad).is_err());
        let far = Trajectory::from_poses(vec![at(100, [0.0; 3], 0.0), at(101, [0.0; 3], 0.0)]);
        let r = rpd_consecutive(&gt(), &far, &RpdConsecutiveOptions::default()).unwrap();
        assert_eq!((r.steps, r.skipped, r.ratio), (0, 0, None));
    }
}
