//! Relative pose error over a fixed delta, in two conventions.
//!
//! The delta is a whole number of poses of the estimate ([`DeltaUnit::Frames`], at least 1 and
//! less than the estimate's length) or a time in seconds ([`DeltaUnit::Seconds`], positive and
//! at most the estimate's duration); anything else is an error, as is a result without a pair.
//! A pose is never paired with itself: pairs whose second estimate pose, or second matched
//! ground-truth pose, is not after the first are skipped.
//!
//! Each estimate stamp is matched to the closest ground-truth stamp (after `offset`), and a pair
//! is skipped when either match is further than twice the median ground-truth interval. With Q
//! the ground truth and P the estimate, i and j the two poses of a pair:
//!
//! - [`RpeConvention::Paper`] (the default) is the TUM paper's definition as evo computes it
//!   (`evo_rpe tum GT EST --delta N --delta_unit f --all_pairs`): the pairs are every
//!   `(i, i + N)` with `i + N` a pose of the estimate, the last one included, and the error is
//!   `E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`. In seconds, j is the pose closest in time to
//!   `t_i + delta`, and the pair is kept when that pose is within one median estimate interval
//!   of it (so no pair near the end, or across a gap, is shorter or longer than asked).
//! - [`RpeConvention::TumScript`] is TUM's `evaluate_rpe.py --fixed_delta` step for step: j is
//!   the pose closest to `index[i] + delta` (index = frame number or stamp) by the script's own
//!   binary search, every pair whose j is the last pose is dropped (so an error in the last
//!   pose never shows, and a two-pose estimate has no pair), and the error is the script's
//!   literal product `E = (P_j^-1 P_i)^-1 (Q_j^-1 Q_i)`: the same rotation angle as the
//!   paper's, and a translation that differs whenever the relative rotations differ. The script
//!   subsamples to 10000 random pairs; here every pair is used.
//!
//! The translational error is `|trans(E)|` and the rotational error the angle of `rot(E)`.

use nalgebra::Isometry3;

use crate::error::{Error, Result};
use crate::eval::stats::{median, Stats};
use crate::trajectory::Trajectory;

/// What `delta` counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeltaUnit {
    /// Poses of the estimate.
    Frames,
    /// Seconds of the estimate's stamps.
    Seconds,
}

/// Which pairs are compared and how the relative error is multiplied out (see the module
/// documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RpeConvention {
    /// Every pair `(i, i + delta)`, the last pose included, and
    /// `E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`: the TUM paper's definition, as evo's `--all_pairs`.
    Paper,
    /// `evaluate_rpe.py` step for step: pairs ending at the last pose dropped, and its literal
    /// product `(P_j^-1 P_i)^-1 (Q_j^-1 Q_i)`.
    TumScript,
}

/// Options of [`rpe`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RpeOptions {
    /// The delta between the two poses of a pair.
    pub delta: f64,
    /// Its unit.
    pub unit: DeltaUnit,
    /// Added to the estimate's stamps before matching to the ground truth, seconds.
    pub offset: f64,
    /// Multiplies the estimate's relative translations (the Sim(3) scale for monocular runs).
    pub scale: f64,
    /// How the error is multiplied out.
    pub convention: RpeConvention,
}

impl Default for RpeOptions {
    fn default() -> Self {
        RpeOptions {
            delta: 1.0,
            unit: DeltaUnit::Frames,
            offset: 0.0,
            scale: 1.0,
            convention: RpeConvention::Paper,
        }
    }
}

/// One compared pose pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RpePair {
    /// Estimate stamps of the pair.
    pub est_stamps: (f64, f64),
    /// The ground-truth stamps they were matched to.
    pub gt_stamps: (f64, f64),
    /// Translational error, metres.
    pub trans: f64,
    /// Rotational error, radians.
    pub rot: f64,
}

/// The result of [`rpe`].
#[derive(Debug, Clone, PartialEq)]
pub struct RpeResult {
    /// Translational error statistics, metres.
    pub trans: Stats,
    /// Rotational error statistics, radians.
    pub rot: Stats,
    /// The compared pairs.
    pub pairs: Vec<RpePair>,
}

/// `evaluate_rpe.py`'s `find_closest_index`, step for step (a binary search that keeps the
/// closest probe).
pub fn find_closest_index(list: &[f64], t: f64) -> usize {
    let mut beginning = 0;
    let mut difference = (list[0] - t).abs();
    let mut best = 0;
    let mut end = list.len();
    while beginning < end {
        let middle = (end + beginning) / 2;
        if (list[middle] - t).abs() < difference {
            difference = (list[middle] - t).abs();
            best = middle;
        }
        if t == list[middle] {
            return middle;
        } else if list[middle] > t {
            end = middle;
        } else {
            beginning = middle + 1;
        }
    }
    best
}

/// The rotation angle of a rigid transform in radians, `2 atan2(|v|, |w|)` of its quaternion:
/// accurate near 0, where `acos` of the trace loses half the digits.
fn angle(t: &Isometry3<f64>) -> f64 {
    let q = t.rotation.quaternion();
    2.0 * q.imag().norm().atan2(q.w.abs())
}

/// The unit of a delta, as `--delta-unit` spells it.
fn unit_name(unit: DeltaUnit) -> &'static str {
    match unit {
        DeltaUnit::Frames => "frames",
        DeltaUnit::Seconds => "seconds",
    }
}

/// A delta in frames must be a whole number from 1 to one less than the estimate's poses; in
/// seconds, positive and at most the estimate's duration.
fn check_delta(options: &RpeOptions, stamps: &[f64]) -> Result<()> {
    let d = options.delta;
    let n = stamps.len();
    match options.unit {
        DeltaUnit::Frames => {
            if !(d.is_finite() && d >= 1.0 && d.fract() == 0.0) {
                return Err(Error::data(format!(
                    "RPE --delta {d} frames: expected a whole number of frames of at least 1 \
                     (or --delta-unit seconds)"
                )));
            }
            if d >= n as f64 {
                return Err(Error::data(format!(
                    "RPE --delta {d} frames is longer than the estimate: it has {n} poses, so \
                     the delta is at most {} frames",
                    n - 1
                )));
            }
        }
        DeltaUnit::Seconds => {
            if !(d.is_finite() && d > 0.0) {
                return Err(Error::data(format!(
                    "RPE --delta {d} seconds: expected a positive number of seconds"
                )));
            }
            let duration = stamps[n - 1] - stamps[0];
            if d > duration {
                return Err(Error::data(format!(
                    "RPE --delta {d} seconds is longer than the estimate: its {n} poses span \
                     {duration:.3} s"
                )));
            }
        }
    }
    Ok(())
}

/// The candidate pairs `(i, j)` of estimate poses (see the module documentation); `j` may not
/// be after `i`, which the caller skips.
fn pair_indices(options: &RpeOptions, stamps: &[f64]) -> Vec<(usize, usize)> {
    let n = stamps.len();
    match (options.convention, options.unit) {
        (RpeConvention::Paper, DeltaUnit::Frames) => {
            // check_delta made it a whole number below n.
            let d = options.delta as usize;
            (0..n.saturating_sub(d)).map(|i| (i, i + d)).collect()
        }
        (RpeConvention::Paper, DeltaUnit::Seconds) => {
            let intervals: Vec<f64> = stamps.windows(2).map(|w| w[1] - w[0]).collect();
            let tolerance = median(&intervals).unwrap_or(0.0);
            (0..n)
                .filter_map(|i| {
                    let target = stamps[i] + options.delta;
                    let j = find_closest_index(stamps, target);
                    ((stamps[j] - target).abs() <= tolerance).then_some((i, j))
                })
                .collect()
        }
        (RpeConvention::TumScript, unit) => {
            let index: Vec<f64> = match unit {
                DeltaUnit::Frames => (0..n).map(|i| i as f64).collect(),
                DeltaUnit::Seconds => stamps.to_vec(),
            };
            (0..n)
                .map(|i| (i, find_closest_index(&index, index[i] + options.delta)))
                .filter(|&(_, j)| j != n - 1)
                .collect()
        }
    }
}

fn scaled(mut t: Isometry3<f64>, s: f64) -> Isometry3<f64> {
    t.translation.vector *= s;
    t
}

/// Computes the relative pose error of `est` against `gt`.
pub fn rpe(gt: &Trajectory, est: &Trajectory, options: &RpeOptions) -> Result<RpeResult> {
    if gt.len() < 2 || est.len() < 2 {
        return Err(Error::data(format!(
            "RPE needs at least 2 poses in each trajectory (ground truth {}, estimate {})",
            gt.len(),
            est.len()
        )));
    }
    let stamps_gt = gt.stamps();
    let stamps_est = est.stamps();
    let off = options.offset;
    let n = est.len();
    check_delta(options, &stamps_est)?;

    let mut returned: Vec<usize> = stamps_est
        .iter()
        .map(|&t| {
            let g = stamps_gt[find_closest_index(&stamps_gt, t + off)];
            find_closest_index(&stamps_est, g - off)
        })
        .collect();
    returned.sort_unstable();
    returned.dedup();
    if returned.len() < 2 {
        return Err(Error::data(
            "the timestamps of the ground truth and the estimate hardly overlap (is it the right sequence?)",
        ));
    }

    let gt_intervals: Vec<f64> = stamps_gt.windows(2).map(|w| w[1] - w[0]).collect();
    let max_dt = 2.0 * median(&gt_intervals).unwrap_or(0.0);

    let mut pairs = Vec::new();
    for (i, j) in pair_indices(options, &stamps_est) {
        // Never a pose with itself (a delta shorter than the poses' spacing).
        if j <= i {
            continue;
        }
        let (e0, e1) = (stamps_est[i], stamps_est[j]);
        let g0 = find_closest_index(&stamps_gt, e0 + off);
        let g1 = find_closest_index(&stamps_gt, e1 + off);
        if g1 <= g0
            || (stamps_gt[g0] - (e0 + off)).abs() > max_dt
            || (stamps_gt[g1] - (e1 + off)).abs() > max_dt
        {
            continue;
        }
        let (p0, p1) = (est.poses[i].pose, est.poses[j].pose);
        let (q0, q1) = (gt.poses[g0].pose, gt.poses[g1].pose);
        let e = match options.convention {
            RpeConvention::Paper => {
                (q0.inverse() * q1).inverse() * scaled(p0.inverse() * p1, options.scale)
            }
            RpeConvention::TumScript => {
                scaled(p1.inverse() * p0, options.scale).inverse() * (q1.inverse() * q0)
            }
        };
        pairs.push(RpePair {
            est_stamps: (e0, e1),
            gt_stamps: (stamps_gt[g0], stamps_gt[g1]),
            trans: e.translation.vector.norm(),
            rot: angle(&e),
        });
    }
    if pairs.is_empty() {
        let hint = match options.convention {
            RpeConvention::TumScript => {
                "; the tum-script convention drops every pair that ends at the last pose"
            }
            RpeConvention::Paper => "",
        };
        return Err(Error::data(format!(
            "no pose pair to compare for RPE (--delta {} {}, estimate of {n} poses, ground truth \
             of {}){hint}",
            options.delta,
            unit_name(options.unit),
            gt.len()
        )));
    }
    let trans: Vec<f64> = pairs.iter().map(|p| p.trans).collect();
    let rot: Vec<f64> = pairs.iter().map(|p| p.rot).collect();
    Ok(RpeResult {
        trans: Stats::of(&trans).ok_or_else(|| Error::data("no pair"))?,
        rot: Stats::of(&rot).ok_or_else(|| Error::data("no pair"))?,
        pairs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::{evaluate, EvalOptions};
    use crate::trajectory::StampedPose;
    use nalgebra::{Translation3, UnitQuaternion};

    /// `n` poses at 30 Hz along a gentle curve; `last_jump` metres added to the last pose's x.
    fn path(n: usize, last_jump: f64) -> Trajectory {
        Trajectory::from_poses(
            (0..n)
                .map(|i| {
                    let t = i as f64 / 30.0;
                    let x = 0.1 * t + if i + 1 == n { last_jump } else { 0.0 };
                    StampedPose {
                        stamp: 100.0 + t,
                        pose: Isometry3::from_parts(
                            Translation3::new(x, 0.05 * t * t, 0.02 * t),
                            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3 * t),
                        ),
                    }
                })
                .collect(),
        )
    }

    fn options(delta: f64, unit: DeltaUnit) -> RpeOptions {
        RpeOptions {
            delta,
            unit,
            ..RpeOptions::default()
        }
    }

    #[test]
    fn a_jump_of_the_last_pose_shows_except_in_the_script_convention() {
        let gt = path(20, 0.0);
        let est = path(20, 0.05);
        let r = rpe(&gt, &est, &RpeOptions::default()).unwrap();
        assert_eq!(r.pairs.len(), 19);
        assert!((r.trans.max - 0.05).abs() < 1e-9, "{}", r.trans.max);
        assert_eq!(r.pairs.last().unwrap().est_stamps.1, est.poses[19].stamp);
        let script = RpeOptions {
            convention: RpeConvention::TumScript,
            ..RpeOptions::default()
        };
        let s = rpe(&gt, &est, &script).unwrap();
        assert_eq!(s.pairs.len(), 18);
        assert!(s.trans.max < 1e-9, "{}", s.trans.max);
    }

    #[test]
    fn a_two_pose_estimate_has_one_pair_and_an_ate() {
        let gt = path(20, 0.0);
        let est = Trajectory::from_poses(gt.poses[5..7].to_vec());
        let r = rpe(&gt, &est, &RpeOptions::default()).unwrap();
        assert_eq!(r.pairs.len(), 1);
        let report = evaluate(&gt, &est, &EvalOptions::default()).unwrap();
        assert_eq!(report.ate.stats.count, 2);
        assert!(report.ate.stats.rmse < 1e-9);
        let script = RpeOptions {
            convention: RpeConvention::TumScript,
            ..RpeOptions::default()
        };
        let e = rpe(&gt, &est, &script).unwrap_err().to_string();
        assert!(
            e.contains("drops every pair that ends at the last pose"),
            "{e}"
        );
    }

    #[test]
    fn fractional_and_too_long_deltas_are_errors_naming_the_length() {
        let t = path(20, 0.0);
        for d in [0.5, 1.5, 0.0, -1.0, f64::NAN] {
            let e = rpe(&t, &t, &options(d, DeltaUnit::Frames))
                .unwrap_err()
                .to_string();
            assert!(e.contains("expected a whole number of frames"), "{d}: {e}");
        }
        let e = rpe(&t, &t, &options(20.0, DeltaUnit::Frames))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("it has 20 poses, so the delta is at most 19"),
            "{e}"
        );
        let e = rpe(&t, &t, &options(5e14, DeltaUnit::Seconds))
            .unwrap_err()
            .to_string();
        assert!(e.contains("its 20 poses span 0.633 s"), "{e}");
        assert!(rpe(&t, &t, &options(19.0, DeltaUnit::Frames)).is_ok());
    }

    #[test]
    fn no_pose_is_paired_with_itself() {
        let gt = path(20, 0.0);
        let est = path(20, 0.05);
        // A delta far below the 1/30 s spacing: the closest pose is the pose itself.
        for convention in [RpeConvention::Paper, RpeConvention::TumScript] {
            let o = RpeOptions {
                convention,
                ..options(0.001, DeltaUnit::Seconds)
            };
            let e = rpe(&gt, &est, &o).unwrap_err().to_string();
            assert!(e.contains("no pose pair"), "{e}");
        }
        // A whole second less a little: every pair spans about the delta, the last pose
        // included.
        let r = rpe(&gt, &est, &options(0.6, DeltaUnit::Seconds)).unwrap();
        for p in &r.pairs {
            assert!(p.est_stamps.1 > p.est_stamps.0);
            assert!(((p.est_stamps.1 - p.est_stamps.0) - 0.6).abs() < 1.0 / 30.0);
        }
        assert!(r
            .pairs
            .iter()
            .any(|p| p.est_stamps.1 == est.poses[19].stamp));
    }

    #[test]
    fn closest_index_matches_the_script() {
        let l = [0.0, 1.0, 2.0, 3.0, 4.0];
        assert_eq!(find_closest_index(&l, 2.2), 2);
        assert_eq!(find_closest_index(&l, 2.6), 3);
        assert_eq!(find_closest_index(&l, -5.0), 0);
        assert_eq!(find_closest_index(&l, 9.0), 4);
        assert_eq!(find_closest_index(&l, 3.0), 3);
    }
}
