//! Relative pose error over a fixed delta, with the pair selection of TUM's `evaluate_rpe.py`
//! (`--fixed_delta`).
//!
//! For each estimate pose i, j is the pose closest to `index[i] + delta` (index = frame number
//! or stamp), found with the script's own binary search; as in the script, pairs whose j is the
//! last pose are dropped. Each estimate stamp is matched to the closest ground-truth stamp (after
//! `offset`), and a pair is skipped when either match is further than twice the median
//! ground-truth interval. With Q the ground truth and P the estimate, the error is
//!
//! `E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)` ([`RpeConvention::Paper`], the TUM paper and evo),
//!
//! the translational error is `|trans(E)|` and the rotational error the angle of `rot(E)`.
//! [`RpeConvention::TumScript`] reproduces the script's literal product instead,
//! `E = (P_j^-1 P_i)^-1 (Q_j^-1 Q_i)`: it has the same rotation angle, and a translation that
//! differs from the paper's whenever the relative rotations differ. The script subsamples to
//! 10000 random pairs; here every pair is used.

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

/// How the relative error is multiplied out (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RpeConvention {
    /// `E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`, as in the TUM paper and evo.
    Paper,
    /// The literal product of `evaluate_rpe.py`, `(P_j^-1 P_i)^-1 (Q_j^-1 Q_i)`.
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
    if !(options.delta.is_finite() && options.delta > 0.0) {
        return Err(Error::data(format!(
            "RPE delta must be positive, not {}",
            options.delta
        )));
    }
    let stamps_gt = gt.stamps();
    let stamps_est = est.stamps();
    let off = options.offset;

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

    let n = est.len();
    let index: Vec<f64> = match options.unit {
        DeltaUnit::Frames => (0..n).map(|i| i as f64).collect(),
        DeltaUnit::Seconds => stamps_est.clone(),
    };
    let gt_intervals: Vec<f64> = stamps_gt.windows(2).map(|w| w[1] - w[0]).collect();
    let max_dt = 2.0 * median(&gt_intervals).unwrap_or(0.0);

    let mut pairs = Vec::new();
    for i in 0..n {
        let j = find_closest_index(&index, index[i] + options.delta);
        if j == n - 1 {
            continue;
        }
        let (e0, e1) = (stamps_est[i], stamps_est[j]);
        let g0 = find_closest_index(&stamps_gt, e0 + off);
        let g1 = find_closest_index(&stamps_gt, e1 + off);
        if (stamps_gt[g0] - (e0 + off)).abs() > max_dt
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
    if pairs.len() < 2 {
        return Err(Error::data(format!(
            "only {} pose pairs to compare for RPE (delta {} {:?}): need at least 2",
            pairs.len(),
            options.delta,
            options.unit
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
