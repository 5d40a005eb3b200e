//! The pose metric between consecutive poses (the "second seed's" metric), with jumps
//! and time gaps flagged.
//!
//! For every consecutive pair of estimated poses `(P_k, P_k+1)`:
//!
//! - `dt` is the stamp difference, seconds;
//! - the increment is `P_k^-1 P_k+1`, its translation multiplied by `scale` (the Sim(3) scale
//!   of monocular runs, so that it is in the ground truth's metres); `trans` is the norm of its
//!   translation (equal to `|t_k+1 - t_k|` times `scale`) and `rot` its rotation angle
//!   (`2 atan2(|v|, |w|)` of the quaternion);
//! - when both stamps associate with ground-truth poses `Q_a`, `Q_b` (as for the ATE:
//!   `associate.py` within `max_difference` after `offset`), the increment error is
//!   `E = (Q_a^-1 Q_b)^-1 (P_k^-1 P_k+1)` (the RPE's, over one frame): `trans_err = |trans(E)|`
//!   and `rot_err = angle(rot(E))`;
//! - the pair is a **jump** when `trans > jump_trans` or `rot > jump_rot`, and a **time gap**
//!   when `dt > gap_factor * median(dt)`;
//! - the **pose jump (AirSim study metric)** of the pair, from the synthetic-evaluation study
//!   of ORB-SLAM3 on AirSim sequences, is
//!   `J = scale * |p_k+1 - p_k| + min(|q_k+1 - q_k|, |q_k+1 + q_k|)`, where `p` are the
//!   estimated camera positions (metres, the translations of the camera-to-world poses) and `q`
//!   their orientations as unit quaternions read as 4-vectors `(x, y, z, w)`. The `min` makes
//!   it blind to the sign of a quaternion (`q` and `-q` are the same rotation); for a rotation
//!   of angle `a` between the two poses the quaternion term is `2 sin(a / 4)`. A pair is a
//!   **pose jump** when `J > pose_jump_threshold` (0.07 by default, the study's value). `J`
//!   mixes metres with a unitless quaternion distance as the study does; it is not changed by
//!   the alignment's rotation (left-multiplying both quaternions by one unit quaternion keeps
//!   their distance), only by its scale.
//!
//! The separate translation and angle limits (`jump`) are the plain frame-to-frame reading of
//! "pose metric between consecutive poses"; the pose jump is the study's single number. Both
//! are kept, and counted apart.

use nalgebra::Isometry3;

use crate::dataset::associate::{associate, DEFAULT_MAX_DIFFERENCE};
use crate::error::{Error, Result};
use crate::eval::stats::{median, Stats};
use crate::trajectory::Trajectory;

/// Options of [`increments`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IncrementOptions {
    /// A pair whose translation increment exceeds this is a jump, metres.
    pub jump_trans: f64,
    /// A pair whose rotation increment exceeds this is a jump, radians.
    pub jump_rot: f64,
    /// A pair whose `dt` exceeds this many times the median `dt` is a time gap.
    pub gap_factor: f64,
    /// Largest stamp difference of a ground-truth association, seconds (as the ATE's).
    pub max_difference: f64,
    /// Added to the estimate's stamps before association, seconds.
    pub offset: f64,
    /// Multiplies the estimate's increments' translations (the Sim(3) scale).
    pub scale: f64,
    /// A pair whose pose jump (AirSim study metric) exceeds this is a pose jump.
    pub pose_jump_threshold: f64,
}

/// The AirSim study's threshold of its pose-jump metric.
pub const DEFAULT_POSE_JUMP_THRESHOLD: f64 = 0.07;

impl Default for IncrementOptions {
    /// 10 cm or 10 degrees per frame for a jump, twice the median interval for a gap, and
    /// [`DEFAULT_POSE_JUMP_THRESHOLD`] for a pose jump.
    fn default() -> Self {
        IncrementOptions {
            jump_trans: 0.10,
            jump_rot: 10f64.to_radians(),
            gap_factor: 2.0,
            max_difference: DEFAULT_MAX_DIFFERENCE,
            offset: 0.0,
            scale: 1.0,
            pose_jump_threshold: DEFAULT_POSE_JUMP_THRESHOLD,
        }
    }
}

/// The increment between estimated poses `index` and `index + 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Increment {
    /// Zero-based index of the first pose in the estimate (sorted by stamp).
    pub index: usize,
    /// Stamps of the two poses.
    pub stamps: (f64, f64),
    /// Stamp difference, seconds.
    pub dt: f64,
    /// Translation increment, metres (after `scale`).
    pub trans: f64,
    /// Rotation increment, radians.
    pub rot: f64,
    /// Translation error against the ground-truth increment, metres, when both poses associate.
    pub trans_err: Option<f64>,
    /// Rotation error against the ground-truth increment, radians, when both poses associate.
    pub rot_err: Option<f64>,
    /// The increment exceeds a jump threshold.
    pub jump: bool,
    /// `dt` exceeds `gap_factor` times the median.
    pub gap: bool,
    /// The pose jump (AirSim study metric) `scale |dp| + min(|dq|, |q1 + q2|)`.
    pub pose_jump: f64,
    /// `pose_jump` exceeds `pose_jump_threshold`.
    pub pose_jump_flag: bool,
}

/// The result of [`increments`].
#[derive(Debug, Clone, PartialEq)]
pub struct IncrementsResult {
    /// The options used.
    pub options: IncrementOptions,
    /// Median stamp difference, seconds.
    pub median_dt: f64,
    /// Translation increment statistics, metres.
    pub trans: Stats,
    /// Rotation increment statistics, radians.
    pub rot: Stats,
    /// Translation error statistics over the pairs with ground truth, metres.
    pub trans_err: Option<Stats>,
    /// Rotation error statistics over the pairs with ground truth, radians.
    pub rot_err: Option<Stats>,
    /// Number of jumps.
    pub jumps: usize,
    /// Number of time gaps.
    pub gaps: usize,
    /// Pose jump (AirSim study metric) statistics over every pair.
    pub pose_jump: Stats,
    /// Number of pairs whose pose jump exceeds `pose_jump_threshold`.
    pub pose_jumps: usize,
    /// Every consecutive pair, in order.
    pub rows: Vec<Increment>,
}

impl IncrementsResult {
    /// The pairs flagged as a jump, a time gap or both.
    pub fn flagged(&self) -> impl Iterator<Item = &Increment> {
        self.rows.iter().filter(|r| r.jump || r.gap)
    }

    /// The pairs whose pose jump (AirSim study metric) exceeds the threshold.
    pub fn pose_jumps_flagged(&self) -> impl Iterator<Item = &Increment> {
        self.rows.iter().filter(|r| r.pose_jump_flag)
    }
}

/// The pose jump (AirSim study metric) between two camera-to-world poses:
/// `scale |p_b - p_a| + min(|q_b - q_a|, |q_b + q_a|)`, quaternions as 4-vectors.
pub fn pose_jump(a: &Isometry3<f64>, b: &Isometry3<f64>, scale: f64) -> f64 {
    let dp = (b.translation.vector - a.translation.vector).norm();
    let (qa, qb) = (
        a.rotation.quaternion().coords,
        b.rotation.quaternion().coords,
    );
    scale * dp + (qb - qa).norm().min((qb + qa).norm())
}

fn angle(t: &Isometry3<f64>) -> f64 {
    let q = t.rotation.quaternion();
    2.0 * q.imag().norm().atan2(q.w.abs())
}

fn check_positive(name: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::data(format!(
            "{name} must be a positive number, not {v}"
        )))
    }
}

/// Computes the consecutive-pose increments of `est`, with their errors against `gt` when given.
///
/// Errors when `est` has fewer than two poses or a threshold is not a positive number.
pub fn increments(
    gt: Option<&Trajectory>,
    est: &Trajectory,
    options: &IncrementOptions,
) -> Result<IncrementsResult> {
    check_positive("the jump translation threshold (m)", options.jump_trans)?;
    check_positive(
        "the jump rotation threshold (deg)",
        options.jump_rot.to_degrees(),
    )?;
    check_positive("the time gap factor", options.gap_factor)?;
    check_positive("the increment scale", options.scale)?;
    check_positive("the pose jump threshold", options.pose_jump_threshold)?;
    if est.len() < 2 {
        return Err(Error::data(format!(
            "consecutive-pose increments need at least 2 estimated poses, found {}",
            est.len()
        )));
    }
    // The ground-truth pose index of each estimated pose, when it associates.
    let mut gt_of: Vec<Option<usize>> = vec![None; est.len()];
    if let Some(gt) = gt {
        for (g, e) in associate(
            &gt.stamps(),
            &est.stamps(),
            options.offset,
            options.max_difference,
        ) {
            gt_of[e] = Some(g);
        }
    }
    let dts: Vec<f64> = est
        .poses
        .windows(2)
        .map(|w| w[1].stamp - w[0].stamp)
        .collect();
    let median_dt = median(&dts).unwrap_or(0.0);
    let gap_limit = options.gap_factor * median_dt;

    let mut rows = Vec::with_capacity(dts.len());
    for (k, w) in est.poses.windows(2).enumerate() {
        let mut inc = w[0].pose.inverse() * w[1].pose;
        inc.translation.vector *= options.scale;
        let trans = inc.translation.vector.norm();
        let rot = angle(&inc);
        let jump_value = pose_jump(&w[0].pose, &w[1].pose, options.scale);
        let err = match (gt, gt_of[k], gt_of[k + 1]) {
            (Some(gt), Some(a), Some(b)) => {
                let e = (gt.poses[a].pose.inverse() * gt.poses[b].pose).inverse() * inc;
                Some((e.translation.vector.norm(), angle(&e)))
            }
            _ => None,
        };
        rows.push(Increment {
            index: k,
            stamps: (w[0].stamp, w[1].stamp),
            dt: dts[k],
            trans,
            rot,
            trans_err: err.map(|e| e.0),
            rot_err: err.map(|e| e.1),
            jump: trans > options.jump_trans || rot > options.jump_rot,
            gap: dts[k] > gap_limit,
            pose_jump: jump_value,
            pose_jump_flag: jump_value > options.pose_jump_threshold,
        });
    }
    let of = |f: &dyn Fn(&Increment) -> Option<f64>| {
        let v: Vec<f64> = rows.iter().filter_map(f).collect();
        Stats::of(&v)
    };
    let trans = of(&|r| Some(r.trans)).ok_or_else(|| Error::data("no increment"))?;
    let rot = of(&|r| Some(r.rot)).ok_or_else(|| Error::data("no increment"))?;
    let pose_jump = of(&|r| Some(r.pose_jump)).ok_or_else(|| Error::data("no increment"))?;
    let trans_err = of(&|r| r.trans_err);
    let rot_err = of(&|r| r.rot_err);
    Ok(IncrementsResult {
        options: *options,
        median_dt,
        trans,
        rot,
        trans_err,
        rot_err,
        jumps: rows.iter().filter(|r| r.jump).count(),
        gaps: rows.iter().filter(|r| r.gap).count(),
        pose_jump,
        pose_jumps: rows.iter().filter(|r| r.pose_jump_flag).count(),
        rows,
    })
}

#[cfg(test)]
mod tests {
    use nalgebra::{Quaternion, Translation3, UnitQuaternion, Vector3};

    use super::*;
    use crate::trajectory::StampedPose;

    /// A pose at `p` turned `yaw_deg` about z; `flip` stores the quaternion as `-q`.
    fn pose(k: usize, p: [f64; 3], yaw_deg: f64, flip: bool) -> StampedPose {
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians());
        let q = if flip {
            UnitQuaternion::new_unchecked(-*q.quaternion())
        } else {
            q
        };
        StampedPose {
            stamp: k as f64 / 30.0,
            pose: Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), q),
        }
    }

    /// Steps of 3 cm and 9 degrees, then 5 cm (3 along x, 4 along y) and 2 degrees with the
    /// second quaternion stored as `-q`, then nothing (the same pose, stored as `+q` again).
    fn steps() -> Trajectory {
        Trajectory::from_poses(vec![
            pose(0, [0.0, 0.0, 0.0], 0.0, false),
            pose(1, [0.03, 0.0, 0.0], 9.0, false),
            pose(2, [0.06, 0.04, 0.0], 11.0, true),
            pose(3, [0.06, 0.04, 0.0], 11.0, false),
        ])
    }

    #[test]
    fn pose_jump_is_the_airsim_metric_whatever_the_quaternion_sign() {
        // Hand-computed: for yaws a and b, |q_b - q_a| = 2 sin(|b - a| / 4).
        let qterm = |deg: f64| 2.0 * (deg.to_radians() / 4.0).sin();
        let expected = [0.03 + qterm(9.0), 0.05 + qterm(2.0), 0.0];
        assert!(expected[0] > 0.07 && expected[1] < 0.07);
        let r = increments(None, &steps(), &IncrementOptions::default()).unwrap();
        for (row, e) in r.rows.iter().zip(expected) {
            assert!((row.pose_jump - e).abs() < 1e-12, "{row:?} against {e}");
        }
        // Without the min over the sign, pair 1 would measure |q2 + q1| = 2 cos(0.5 deg).
        assert_eq!(r.pose_jumps, 1);
        assert_eq!(
            r.pose_jumps_flagged().map(|x| x.index).collect::<Vec<_>>(),
            vec![0]
        );
        assert!((r.pose_jump.max - expected[0]).abs() < 1e-12);
        // The separate limits (10 cm, 10 degrees) flag none of them.
        assert_eq!(r.jumps, 0);
    }

    #[test]
    fn pose_jump_scales_the_position_term_and_its_threshold_is_a_flag() {
        let qterm = |deg: f64| 2.0 * (deg.to_radians() / 4.0).sin();
        let scaled = IncrementOptions {
            scale: 2.0,
            ..IncrementOptions::default()
        };
        let r = increments(None, &steps(), &scaled).unwrap();
        assert!((r.rows[0].pose_jump - (0.06 + qterm(9.0))).abs() < 1e-12);
        assert!((r.rows[1].pose_jump - (0.10 + qterm(2.0))).abs() < 1e-12);
        assert_eq!(r.pose_jumps, 2);
        let high = IncrementOptions {
            pose_jump_threshold: 0.12,
            ..IncrementOptions::default()
        };
        assert_eq!(increments(None, &steps(), &high).unwrap().pose_jumps, 0);
        let bad = IncrementOptions {
            pose_jump_threshold: -1.0,
            ..IncrementOptions::default()
        };
        let e = increments(None, &steps(), &bad).unwrap_err().to_string();
        assert!(e.contains("pose jump threshold"), "{e}");
    }

    #[test]
    fn pose_jump_of_an_arbitrary_pair_matches_the_formula_term_by_term() {
        // A generic rotation pair, and the quaternion distance by hand from the 4-vectors.
        let a = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_quaternion(Quaternion::new(0.9, 0.1, -0.3, 0.2)),
        );
        let b = Isometry3::from_parts(
            Translation3::new(1.1, 1.9, 3.2),
            UnitQuaternion::from_quaternion(Quaternion::new(-0.8, -0.2, 0.35, -0.1)),
        );
        let n = |w: f64, x: f64, y: f64, z: f64| {
            let l = (w * w + x * x + y * y + z * z).sqrt();
            [w / l, x / l, y / l, z / l]
        };
        let qa = n(0.9, 0.1, -0.3, 0.2);
        let qb = n(-0.8, -0.2, 0.35, -0.1);
        let dist = |s: f64| {
            (0..4)
                .map(|i| (qb[i] - s * qa[i]).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let dp = (0.01f64 + 0.01 + 0.04).sqrt();
        let expected = 1.5 * dp + dist(1.0).min(dist(-1.0));
        assert!((pose_jump(&a, &b, 1.5) - expected).abs() < 1e-12);
        assert!(dist(-1.0) < dist(1.0), "the case exercises the sign flip");
    }
}
