//! ATE and RPE together, as `slam eval` prints them: a table for people, JSON for machines.

use std::fmt;

use serde_json::{json, Value};

use crate::error::Result;
use crate::eval::ate::{ate, AteOptions, AteResult};
use crate::eval::rpe::{rpe, DeltaUnit, RpeConvention, RpeOptions, RpeResult};
use crate::eval::stats::Stats;
use crate::trajectory::Trajectory;

/// Options of [`evaluate`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EvalOptions {
    /// ATE options (association and SE(3)/Sim(3)).
    pub ate: AteOptions,
    /// RPE options; with `ate.with_scale` the Sim(3) scale found by the ATE alignment replaces
    /// `rpe.scale`.
    pub rpe: RpeOptions,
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
}

/// Evaluates `est` against `gt`.
pub fn evaluate(gt: &Trajectory, est: &Trajectory, options: &EvalOptions) -> Result<EvalReport> {
    let ate_result = ate(gt, est, &options.ate)?;
    let mut used = *options;
    if options.ate.with_scale {
        used.rpe.scale = ate_result.alignment.scale;
    }
    let rpe_result = rpe(gt, est, &used.rpe)?;
    Ok(EvalReport {
        options: used,
        gt_poses: gt.len(),
        est_poses: est.len(),
        ate: ate_result,
        rpe: rpe_result,
    })
}

fn stats_json(s: &Stats) -> Value {
    json!({
        "rmse": s.rmse, "mean": s.mean, "median": s.median, "std": s.std,
        "min": s.min, "max": s.max, "sse": s.sse, "count": s.count,
    })
}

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
        Ok(())
    }
}
