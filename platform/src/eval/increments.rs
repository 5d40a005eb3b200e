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
//!   when `dt > gap_factor * median(dt)`.
//!
//! The seed study's own definition was not available to check against; this is the plain
//! frame-to-frame reading of "pose metric between consecutive poses".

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
}

impl Default for IncrementOptions {
    /// 10 cm or 10 degrees per frame for a jump, twice the median interval for a gap.
    fn default() -> Self {
        IncrementOptions {
            jump_trans: 0.10,
            jump_rot: 10f64.to_radians(),
            gap_factor: 2.0,
            max_difference: DEFAULT_MAX_DIFFERENCE,
            offset: 0.0,
            scale: 1.0,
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
    /// Every consecutive pair, in order.
    pub rows: Vec<Increment>,
}

impl IncrementsResult {
    /// The pairs flagged as a jump, a time gap or both.
    pub fn flagged(&self) -> impl Iterator<Item = &Increment> {
        self.rows.iter().filter(|r| r.jump || r.gap)
    }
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
        });
    }
    let of = |f: &dyn Fn(&Increment) -> Option<f64>| {
        let v: Vec<f64> = rows.iter().filter_map(f).collect();
        Stats::of(&v)
    };
    let trans = of(&|r| Some(r.trans)).ok_or_else(|| Error::data("no increment"))?;
    let rot = of(&|r| Some(r.rot)).ok_or_else(|| Error::data("no increment"))?;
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
        rows,
    })
}
