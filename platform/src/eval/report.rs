//! ATE, RPE, the two RPDs (KITTI segments, AGH Eq. 10) and the consecutive-pose increments
//! (with the AirSim study's pose jumps) together, as `slam eval` prints them: a
//! table for people, JSON for machines.

use std::fmt;

use serde_json::{json, Value};

use crate::error::Result;
use crate::eval::ate::{ate, AteOptions, AteResult};
use crate::eval::increments::{increments, Increment, IncrementOptions, IncrementsResult};
use crate::eval::rpd::{rpd, RpdOptions, RpdResult};
use crate::eval::rpd_consecutive::{rpd_consecutive, RpdConsecutiveOptions, RpdConsecutiveResult};
use crate::eval::rpe::{rpe, DeltaUnit, RpeConvention, RpeOptions, RpeResult};
use crate::eval::stats::Stats;
use crate::trajectory::Trajectory;

/// Options of [`evaluate`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EvalOptions {
    /// ATE options (association and SE(3)/Sim(3)).
    pub ate: AteOptions,
    /// RPE options; with `ate.with_scale` the Sim(3) scale found by the ATE alignment replaces
    /// `rpe.scale`.
    pub rpe: RpeOptions,
    /// RPD options; their association (`max_difference`, `offset`) is replaced by the ATE's, and
    /// their `scale` by the ATE's Sim(3) scale (1 in SE(3)).
    pub rpd: RpdOptions,
    /// Consecutive-pose increment options; association and scale are taken from the ATE as for
    /// `rpd`.
    pub increments: IncrementOptions,
    /// RPD (AGH Eq. 10) options; association and scale are taken from the ATE as for `rpd`.
    pub rpd_consecutive: RpdConsecutiveOptions,
}

/// The ATE and RPE of one estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalReport {
    /// The options used (with the RPE scale actually applied).
    pub options: EvalOptions,
    /// Number of ground-truth poses.
    pub gt_poses: usize,
    /// Number of estimated poses.
    pub est_poses: usize,
    /// Absolute trajectory error.
    pub ate: AteResult,
    /// Relative pose error.
    pub rpe: RpeResult,
    /// Relative pose drift per distance travelled over path segments (KITTI style).
    pub rpd: RpdResult,
    /// RPD over consecutive poses, the AGH study's Eq. 10.
    pub rpd_consecutive: RpdConsecutiveResult,
    /// Increments between consecutive estimated poses, with jumps and time gaps flagged.
    pub increments: IncrementsResult,
}

/// Evaluates `est` against `gt`.
pub fn evaluate(gt: &Trajectory, est: &Trajectory, options: &EvalOptions) -> Result<EvalReport> {
    let ate_result = ate(gt, est, &options.ate)?;
    let mut used = options.clone();
    if options.ate.with_scale {
        used.rpe.scale = ate_result.alignment.scale;
    }
    let rpe_result = rpe(gt, est, &used.rpe)?;
    used.rpd.max_difference = options.ate.max_difference;
    used.rpd.offset = options.ate.offset;
    used.rpd.scale = ate_result.alignment.scale;
    used.increments.max_difference = options.ate.max_difference;
    used.increments.offset = options.ate.offset;
    used.increments.scale = ate_result.alignment.scale;
    used.rpd_consecutive.max_difference = options.ate.max_difference;
    used.rpd_consecutive.offset = options.ate.offset;
    used.rpd_consecutive.scale = ate_result.alignment.scale;
    let rpd_result = rpd(gt, est, &used.rpd)?;
    let rpd_consecutive_result = rpd_consecutive(gt, est, &used.rpd_consecutive)?;
    let increments_result = increments(Some(gt), est, &used.increments)?;
    Ok(EvalReport {
        options: used,
        gt_poses: gt.len(),
        est_poses: est.len(),
        ate: ate_result,
        rpe: rpe_result,
        rpd: rpd_result,
        rpd_consecutive: rpd_consecutive_result,
        increments: increments_result,
    })
}

fn stats_json(s: &Stats) -> Value {
    json!({
        "rmse": s.rmse, "mean": s.mean, "median": s.median, "std": s.std,
        "min": s.min, "max": s.max, "sse": s.sse, "count": s.count,
    })
}

fn opt_stats_json(s: &Option<Stats>, k: f64) -> Value {
    s.map_or(Value::Null, |s| stats_json(&s.scaled(k)))
}

const DEG: f64 = 180.0 / std::f64::consts::PI;

fn increment_json(r: &Increment) -> Value {
    json!({
        "index": r.index,
        "t0": r.stamps.0, "t1": r.stamps.1, "dt_s": r.dt,
        "trans_m": r.trans, "rot_deg": r.rot * DEG,
        "trans_err_m": r.trans_err, "rot_err_deg": r.rot_err.map(|v| v * DEG),
        "jump": r.jump, "gap": r.gap,
        "pose_jump": r.pose_jump, "pose_jump_flag": r.pose_jump_flag,
    })
}

fn rpd_json(r: &RpdResult) -> Value {
    json!({
        "definition": "drift per distance (KITTI segments): over ground-truth path segments of \
            length D, 100 |trans(E)| / d [%] and angle(E) / d [deg/m], \
            E = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j), j the first pose with path length d >= D from i; \
            not the AGH study's Eq. 10 (that is rpd_consecutive)",
        "associated": r.associated,
        "path_length_m": r.path_length,
        "pairs": r.count(),
        "segments": r.segments.iter().map(|s| json!({
            "distance_m": s.distance,
            "pairs": s.pairs.len(),
            "trans_percent": opt_stats_json(&s.trans_percent, 1.0),
            "rot_deg_per_m": opt_stats_json(&s.rot_deg_per_m, 1.0),
        })).collect::<Vec<_>>(),
        "all": {
            "trans_percent": opt_stats_json(&r.all_trans_percent, 1.0),
            "rot_deg_per_m": opt_stats_json(&r.all_rot_deg_per_m, 1.0),
        },
    })
}

fn rpd_consecutive_json(r: &RpdConsecutiveResult) -> Value {
    json!({
        "definition": "RPD (AGH Eq. 10): mean over consecutive estimated poses i, i+1 that both \
            associate of |trans((T_i^-1 T_i+1)^-1 (T*_i^-1 T*_i+1))| / d_i, d_i = \
            |trans(T*_i^-1 T*_i+1)| the ground-truth step; steps with d_i < min_step_m are skipped",
        "min_step_m": r.options.min_distance,
        "scale": r.options.scale,
        "steps": r.steps,
        "skipped": r.skipped,
        "ratio": opt_stats_json(&r.ratio, 1.0),
        "step_err_m": opt_stats_json(&r.error_m, 1.0),
    })
}

fn increments_json(r: &IncrementsResult) -> Value {
    let o = &r.options;
    json!({
        "pairs": r.rows.len(),
        "median_dt_s": r.median_dt,
        "jump_trans_m": o.jump_trans,
        "jump_rot_deg": o.jump_rot * DEG,
        "gap_factor": o.gap_factor,
        "jumps": r.jumps,
        "gaps": r.gaps,
        "trans_m": stats_json(&r.trans),
        "rot_deg": stats_json(&r.rot.scaled(DEG)),
        "trans_err_m": opt_stats_json(&r.trans_err, 1.0),
        "rot_err_deg": opt_stats_json(&r.rot_err, DEG),
        "flagged": r.flagged().map(increment_json).collect::<Vec<_>>(),
        "pose_jump": {
            "definition": "pose jump (AirSim study metric): scale |p_k+1 - p_k| + \
                min(|q_k+1 - q_k|, |q_k+1 + q_k|), quaternions as 4-vectors",
            "threshold": o.pose_jump_threshold,
            "flagged_count": r.pose_jumps,
            "stats": stats_json(&r.pose_jump),
            "flagged_pairs": r.pose_jumps_flagged().map(|x| x.index).collect::<Vec<_>>(),
        },
    })
}

/// Flagged increment rows printed in the table; the JSON holds all of them.
const TABLE_FLAGGED_ROWS: usize = 20;

impl EvalReport {
    /// The report as JSON: errors in metres, rotational errors in degrees.
    pub fn to_json(&self) -> Value {
        let a = &self.ate;
        let r = a.alignment.rotation.matrix();
        json!({
            "gt_poses": self.gt_poses,
            "est_poses": self.est_poses,
            "ate": {
                "alignment": if self.options.ate.with_scale { "sim3" } else { "se3" },
                "max_diff_s": self.options.ate.max_difference,
                "offset_s": self.options.ate.offset,
                "pairs": a.stats.count,
                "m": stats_json(&a.stats),
                "scale": a.alignment.scale,
                "rotation": [[r[(0,0)], r[(0,1)], r[(0,2)]], [r[(1,0)], r[(1,1)], r[(1,2)]], [r[(2,0)], r[(2,1)], r[(2,2)]]],
                "translation": [a.alignment.translation.x, a.alignment.translation.y, a.alignment.translation.z],
            },
            "rpe": {
                "delta": self.options.rpe.delta,
                "delta_unit": match self.options.rpe.unit { DeltaUnit::Frames => "frames", DeltaUnit::Seconds => "seconds" },
                "convention": match self.options.rpe.convention { RpeConvention::Paper => "paper", RpeConvention::TumScript => "tum-script" },
                "scale": self.options.rpe.scale,
                "pairs": self.rpe.trans.count,
                "trans_m": stats_json(&self.rpe.trans),
                "rot_deg": stats_json(&self.rpe.rot.scaled(180.0 / std::f64::consts::PI)),
            },
            "rpd": rpd_json(&self.rpd),
            "rpd_consecutive": rpd_consecutive_json(&self.rpd_consecutive),
            "increments": increments_json(&self.increments),
        })
    }
}

impl fmt::Display for EvalReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = &self.ate.stats;
        let t = &self.rpe.trans;
        let r = self.rpe.rot.scaled(180.0 / std::f64::consts::PI);
        let o = &self.options;
        writeln!(
            f,
            "ground truth {} poses, estimate {} poses",
            self.gt_poses, self.est_poses
        )?;
        writeln!(
            f,
            "ATE: {} pairs within {} s, {} alignment{}",
            a.count,
            o.ate.max_difference,
            if o.ate.with_scale { "Sim(3)" } else { "SE(3)" },
            if o.ate.with_scale {
                format!(", scale {:.6}", self.ate.alignment.scale)
            } else {
                String::new()
            }
        )?;
        writeln!(
            f,
            "RPE: {} pairs, delta {} {}",
            t.count,
            o.rpe.delta,
            match o.rpe.unit {
                DeltaUnit::Frames => "frames",
                DeltaUnit::Seconds => "s",
            }
        )?;
        writeln!(f)?;
        writeln!(
            f,
            "{:<14} {:>12} {:>12} {:>12} {:>12} {:>12} {:>12}",
            "", "rmse", "mean", "median", "std", "min", "max"
        )?;
        for (name, s) in [("ATE [m]", a), ("RPE trans [m]", t), ("RPE rot [deg]", &r)] {
            writeln!(
                f,
                "{:<14} {:>12.6} {:>12.6} {:>12.6} {:>12.6} {:>12.6} {:>12.6}",
                name, s.rmse, s.mean, s.median, s.std, s.min, s.max
            )?;
        }
        writeln!(f)?;
        write_rpd(f, &self.rpd)?;
        writeln!(f)?;
        write_rpd_consecutive(f, &self.rpd_consecutive)?;
        writeln!(f)?;
        write_increments(f, &self.increments)
    }
}

fn write_rpd(f: &mut fmt::Formatter<'_>, r: &RpdResult) -> fmt::Result {
    writeln!(
        f,
        "Drift per distance (KITTI segments): over ground-truth path segments of D m, \
         path {:.3} m",
        r.path_length
    )?;
    if r.segments.is_empty() {
        return writeln!(
            f,
            "  no segment: the ground-truth path is shorter than 1 mm"
        );
    }
    writeln!(
        f,
        "{:<14} {:>7} {:>12} {:>12} {:>12} {:>12} {:>12}",
        "D [m]", "pairs", "trans [%]", "median", "max", "rot [deg/m]", "max"
    )?;
    let rows = r
        .segments
        .iter()
        .map(|s| {
            (
                format!("{}", s.distance),
                s.pairs.len(),
                s.trans_percent,
                s.rot_deg_per_m,
            )
        })
        .chain(std::iter::once((
            "all".to_string(),
            r.count(),
            r.all_trans_percent,
            r.all_rot_deg_per_m,
        )));
    for (name, n, t, rot) in rows {
        match (t, rot) {
            (Some(t), Some(rot)) => writeln!(
                f,
                "{:<14} {:>7} {:>12.4} {:>12.4} {:>12.4} {:>12.6} {:>12.6}",
                name, n, t.mean, t.median, t.max, rot.mean, rot.max
            )?,
            _ => writeln!(f, "{name:<14} {n:>7}   (no segment that long)")?,
        }
    }
    writeln!(f, "(trans and rot are means over the segments)")
}

fn write_rpd_consecutive(f: &mut fmt::Formatter<'_>, r: &RpdConsecutiveResult) -> fmt::Result {
    let skipped = format!(
        "{} skipped (ground-truth step below {} m, or zero)",
        r.skipped, r.options.min_distance
    );
    match r.ratio {
        Some(s) => writeln!(
            f,
            "RPD (AGH Eq. 10): mean {:.6} ({:.3} %), median {:.6}, max {:.6} over {} consecutive \
             steps; {skipped}",
            s.mean,
            100.0 * s.mean,
            s.median,
            s.max,
            s.count
        ),
        None => writeln!(
            f,
            "RPD (AGH Eq. 10): no step to average ({} consecutive associated steps, {skipped})",
            r.steps
        ),
    }
}

fn write_increments(f: &mut fmt::Formatter<'_>, r: &IncrementsResult) -> fmt::Result {
    let o = &r.options;
    writeln!(
        f,
        "Consecutive poses: {} pairs, median dt {:.6} s; {} jumps (> {} m or > {} deg), \
         {} time gaps (dt > {} x median)",
        r.rows.len(),
        r.median_dt,
        r.jumps,
        o.jump_trans,
        o.jump_rot * DEG,
        r.gaps,
        o.gap_factor
    )?;
    writeln!(
        f,
        "{:<16} {:>12} {:>12} {:>12} {:>12} {:>12} {:>12}",
        "", "rmse", "mean", "median", "std", "min", "max"
    )?;
    let rows = [
        ("step [m]", Some(r.trans)),
        ("step [deg]", Some(r.rot.scaled(DEG))),
        ("step err [m]", r.trans_err),
        ("step err [deg]", r.rot_err.map(|s| s.scaled(DEG))),
    ];
    for (name, s) in rows {
        match s {
            Some(s) => writeln!(
                f,
                "{:<16} {:>12.6} {:>12.6} {:>12.6} {:>12.6} {:>12.6} {:>12.6}",
                name, s.rmse, s.mean, s.median, s.std, s.min, s.max
            )?,
            None => writeln!(f, "{name:<16} (no pair with ground truth)")?,
        }
    }
    writeln!(
        f,
        "Pose jumps (AirSim study metric, |dp| + min(|dq|, |q1 + q2|)): {} pairs > {}, \
         max {:.6}, median {:.6}",
        r.pose_jumps, o.pose_jump_threshold, r.pose_jump.max, r.pose_jump.median
    )?;
    let flagged = r.rows.iter().filter(|x| x.jump || x.gap).count();
    if flagged == 0 {
        return Ok(());
    }
    writeln!(
        f,
        "{:>7} {:>18} {:>18} {:>10} {:>10} {:>10} {:>10} {:>10}  flags",
        "pose", "t0", "t1", "dt [s]", "step [m]", "[deg]", "err [m]", "[deg]"
    )?;
    let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
    for x in r.flagged().take(TABLE_FLAGGED_ROWS) {
        let flags = match (x.jump, x.gap) {
            (true, true) => "jump gap",
            (true, false) => "jump",
            _ => "gap",
        };
        writeln!(
            f,
            "{:>7} {:>18.6} {:>18.6} {:>10.4} {:>10.4} {:>10.3} {:>10} {:>10}  {}",
            x.index,
            x.stamps.0,
            x.stamps.1,
            x.dt,
            x.trans,
            x.rot * DEG,
            opt(x.trans_err),
            opt(x.rot_err.map(|v| v * DEG)),
            flags
        )?;
    }
    if flagged > TABLE_FLAGGED_ROWS {
        writeln!(
            f,
            "... and {} more flagged pairs (all are in --json)",
            flagged - TABLE_FLAGGED_ROWS
        )?;
    }
    Ok(())
}
