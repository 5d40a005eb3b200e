//! Relative pose drift per distance travelled (RPD), modelled on the KITTI odometry benchmark's
//! metric (`evaluate_odometry.cpp` of the KITTI devkit: relative errors over path segments of
//! 100, 200, ..., 800 m, divided by the segment length).
//!
//! It is named "drift per distance (KITTI segments)" in the output. It is not the AGH study's
//! RPD (its Eq. 10, the error of each consecutive step over the step's length), which
//! [`mod@crate::eval::rpd_consecutive`] computes; the two are kept apart. Defined exactly as
//! follows.
//!
//! 1. The estimate is associated with the ground truth as for the ATE (`associate.py`: pairs
//!    within `max_difference` after `offset`), giving pairs `k = 0..n` sorted by stamp, each a
//!    ground-truth pose `Q_k` and an estimated pose `P_k`.
//! 2. `s(k)` is the length of the ground-truth path up to pair k, summed over **every**
//!    ground-truth pose (not only the associated ones), so that a gap in the estimate does not
//!    shorten the path to a chord.
//! 3. For each distance `D` and each start pair `i`, the end pair `j` is the first with
//!    `s(j) - s(i) >= D` (up to a relative rounding tolerance of 1e-9); starts with no such `j`
//!    are skipped. `d = s(j) - s(i)` is the distance actually travelled.
//! 4. The relative error is `E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)` (the RPE's, with the estimate's
//!    relative translation multiplied by `scale` for Sim(3) runs); the drift of the pair is
//!    `100 |trans(E)| / d` in percent and `angle(rot(E)) / d` in degrees per metre.
//!
//! Departures from KITTI: every associated pose starts a segment (KITTI takes every 10th
//! frame); the end is the first pose at or past `D` (KITTI: strictly past) and the error is
//! divided by the distance `d` actually travelled (KITTI divides by the nominal `D`), so that a
//! trajectory drifting at a constant rate gives exactly that rate. The rotation angle is
//! `2 atan2(|v|, |w|)` of the quaternion (KITTI: `acos` of the trace, which loses precision
//! near 0). KITTI's single summary number is the mean over all segments of all lengths; here
//! that is [`RpdResult::all`]'s mean.

use nalgebra::Isometry3;

use crate::dataset::associate::{associate, DEFAULT_MAX_DIFFERENCE};
use crate::error::{Error, Result};
use crate::eval::stats::Stats;
use crate::trajectory::Trajectory;

/// KITTI's segment lengths, metres.
pub const KITTI_DISTANCES: [f64; 8] = [100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0];

/// Options of [`rpd`].
#[derive(Debug, Clone, PartialEq)]
pub struct RpdOptions {
    /// Segment lengths `D`, metres; empty means [`default_distances`] of the ground-truth path.
    pub distances: Vec<f64>,
    /// Largest stamp difference of an associated pair, seconds (as the ATE's).
    pub max_difference: f64,
    /// Added to the estimate's stamps before association, seconds.
    pub offset: f64,
    /// Multiplies the estimate's relative translations (the Sim(3) scale for monocular runs).
    pub scale: f64,
}

impl Default for RpdOptions {
    fn default() -> Self {
        RpdOptions {
            distances: Vec::new(),
            max_difference: DEFAULT_MAX_DIFFERENCE,
            offset: 0.0,
            scale: 1.0,
        }
    }
}

/// One compared segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RpdPair {
    /// Ground-truth stamps of the segment's first and last pose.
    pub gt_stamps: (f64, f64),
    /// Ground-truth path length actually travelled between them, metres (at least `D`).
    pub length: f64,
    /// Translational drift, percent of `length`.
    pub trans_percent: f64,
    /// Rotational drift, degrees per metre.
    pub rot_deg_per_m: f64,
}

/// The drift over one segment length.
#[derive(Debug, Clone, PartialEq)]
pub struct RpdSegment {
    /// The segment length `D`, metres.
    pub distance: f64,
    /// Translational drift statistics, percent; `None` when no segment was that long.
    pub trans_percent: Option<Stats>,
    /// Rotational drift statistics, degrees per metre; `None` when no segment was that long.
    pub rot_deg_per_m: Option<Stats>,
    /// The compared segments.
    pub pairs: Vec<RpdPair>,
}

/// The result of [`rpd`].
#[derive(Debug, Clone, PartialEq)]
pub struct RpdResult {
    /// Number of associated pose pairs.
    pub associated: usize,
    /// Ground-truth path length from the first to the last associated pose, metres.
    pub path_length: f64,
    /// One entry per distance, in the order asked for.
    pub segments: Vec<RpdSegment>,
    /// Translational drift over all segments of all lengths, percent (KITTI's summary is its
    /// mean); `None` when there is no segment.
    pub all_trans_percent: Option<Stats>,
    /// Rotational drift over all segments of all lengths, degrees per metre.
    pub all_rot_deg_per_m: Option<Stats>,
}

impl RpdResult {
    /// Total number of compared segments.
    pub fn count(&self) -> usize {
        self.segments.iter().map(|s| s.pairs.len()).sum()
    }

    /// `(translation %, rotation deg/m)` statistics over all segments, when there is any.
    pub fn all(&self) -> Option<(Stats, Stats)> {
        Some((self.all_trans_percent?, self.all_rot_deg_per_m?))
    }
}

/// KITTI's eight lengths scaled by a power of ten so that the longest fits the path: `k * step`
/// for `k = 1..=8` with `step = 10^floor(log10(path / 8))` (100..800 m for paths of 800 m to
/// 8 km, 1..8 m for 8 to 80 m, 0.1..0.8 m for 0.8 to 8 m). Empty for paths under 1 mm.
pub fn default_distances(path_length: f64) -> Vec<f64> {
    if !(path_length.is_finite() && path_length >= 1e-3) {
        return Vec::new();
    }
    let exponent = (path_length / 8.0).log10().floor() as i32;
    // Rounded so that 0.1 * 3 prints as 0.3.
    let step = 10f64.powi(exponent);
    (1..=8)
        .map(|k| {
            let d = k as f64 * step;
            if exponent < 0 {
                let f = 10f64.powi(-exponent);
                (d * f).round() / f
            } else {
                d
            }
        })
        .collect()
}

/// The rotation angle of a rigid transform, radians (`2 atan2(|v|, |w|)`).
fn angle(t: &Isometry3<f64>) -> f64 {
    let q = t.rotation.quaternion();
    2.0 * q.imag().norm().atan2(q.w.abs())
}

/// Computes the relative pose drift of `est` against `gt` (see the module documentation).
///
/// Errors when fewer than two poses associate or a distance is not a positive number; a
/// distance longer than the path gives a segment entry without pairs.
pub fn rpd(gt: &Trajectory, est: &Trajectory, options: &RpdOptions) -> Result<RpdResult> {
    if let Some(bad) = options
        .distances
        .iter()
        .find(|d| !(d.is_finite() && **d > 0.0))
    {
        return Err(Error::data(format!(
            "RPD distances must be positive numbers of metres, not {bad}"
        )));
    }
    if !(options.scale.is_finite() && options.scale > 0.0) {
        return Err(Error::data(format!(
            "RPD scale must be a positive number, not {}",
            options.scale
        )));
    }
    let matches = associate(
        &gt.stamps(),
        &est.stamps(),
        options.offset,
        options.max_difference,
    );
    if matches.len() < 2 {
        return Err(Error::data(format!(
            "RPD: only {} matching timestamp pairs between the ground truth and the estimate \
             within {} s: need at least 2",
            matches.len(),
            options.max_difference
        )));
    }
    // Path length along every ground-truth pose.
    let mut along = Vec::with_capacity(gt.len());
    let mut s = 0.0;
    for (k, p) in gt.poses.iter().enumerate() {
        if k > 0 {
            s += (p.pose.translation.vector - gt.poses[k - 1].pose.translation.vector).norm();
        }
        along.push(s);
    }
    let s_of: Vec<f64> = matches.iter().map(|&(g, _)| along[g]).collect();
    let path_length = s_of[s_of.len() - 1] - s_of[0];
    let distances = if options.distances.is_empty() {
        default_distances(path_length)
    } else {
        options.distances.clone()
    };

    let mut all_t = Vec::new();
    let mut all_r = Vec::new();
    let mut segments = Vec::with_capacity(distances.len());
    for &distance in &distances {
        let tolerance = 1e-9 * distance.max(1.0);
        let mut pairs = Vec::new();
        for i in 0..matches.len() {
            let target = s_of[i] + distance - tolerance;
            // `s_of` never decreases: the first pair at or past the target.
            let j = i + s_of[i..].partition_point(|&v| v < target);
            if j >= matches.len() {
                break;
            }
            let (gi, ei) = matches[i];
            let (gj, ej) = matches[j];
            let (q0, q1) = (gt.poses[gi].pose, gt.poses[gj].pose);
            let (p0, p1) = (est.poses[ei].pose, est.poses[ej].pose);
            let mut rel_est = p0.inverse() * p1;
            rel_est.translation.vector *= options.scale;
            let e = (q0.inverse() * q1).inverse() * rel_est;
            let length = s_of[j] - s_of[i];
            pairs.push(RpdPair {
                gt_stamps: (gt.poses[gi].stamp, gt.poses[gj].stamp),
                length,
                trans_percent: 100.0 * e.translation.vector.norm() / length,
                rot_deg_per_m: angle(&e).to_degrees() / length,
            });
        }
        let t: Vec<f64> = pairs.iter().map(|p| p.trans_percent).collect();
        let r: Vec<f64> = pairs.iter().map(|p| p.rot_deg_per_m).collect();
        all_t.extend_from_slice(&t);
        all_r.extend_from_slice(&r);
        segments.push(RpdSegment {
            distance,
            trans_percent: Stats::of(&t),
            rot_deg_per_m: Stats::of(&r),
            pairs,
        });
    }
    Ok(RpdResult {
        associated: matches.len(),
        path_length,
        segments,
        all_trans_percent: Stats::of(&all_t),
        all_rot_deg_per_m: Stats::of(&all_r),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_distances_scale_kitti_lengths() {
        assert_eq!(default_distances(1000.0), KITTI_DISTANCES.to_vec());
        assert_eq!(default_distances(800.0), KITTI_DISTANCES.to_vec());
        assert_eq!(
            default_distances(20.0),
            vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]
        );
        assert_eq!(
            default_distances(7.0),
            vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]
        );
        assert!(default_distances(0.0).is_empty());
        assert!(default_distances(f64::NAN).is_empty());
    }
}
