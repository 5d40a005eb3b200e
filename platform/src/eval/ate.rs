//! Absolute trajectory error, as TUM's `evaluate_ate.py`: stamps associated as `associate.py`
//! does, the estimate aligned onto the ground truth with Horn/Umeyama (SE(3), or Sim(3) with
//! scale), and the statistics of the remaining position errors.

use nalgebra::Vector3;

use crate::dataset::associate::{associate, DEFAULT_MAX_DIFFERENCE};
use crate::error::{Error, Result};
use crate::eval::align::{umeyama, Alignment};
use crate::eval::stats::Stats;
use crate::trajectory::Trajectory;

/// Options of [`ate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AteOptions {
    /// Largest stamp difference of a pair, seconds (strict, as `associate.py`).
    pub max_difference: f64,
    /// Added to the estimate's stamps before association, seconds.
    pub offset: f64,
    /// Align in Sim(3) (with scale) instead of SE(3), for monocular estimates.
    pub with_scale: bool,
}

impl Default for AteOptions {
    fn default() -> Self {
        AteOptions {
            max_difference: DEFAULT_MAX_DIFFERENCE,
            offset: 0.0,
            with_scale: false,
        }
    }
}

/// One associated pair and its error after alignment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AtePair {
    /// Ground-truth stamp.
    pub gt_stamp: f64,
    /// Estimate stamp.
    pub est_stamp: f64,
    /// Position error after alignment, metres.
    pub error: f64,
}

/// The result of [`ate`].
#[derive(Debug, Clone, PartialEq)]
pub struct AteResult {
    /// Statistics of the position errors (metres); `stats.count` is the number of pairs.
    pub stats: Stats,
    /// The alignment applied to the estimate.
    pub alignment: Alignment,
    /// The pairs, sorted by ground-truth stamp.
    pub pairs: Vec<AtePair>,
}

/// Computes the absolute trajectory error of `est` against `gt`.
pub fn ate(gt: &Trajectory, est: &Trajectory, options: &AteOptions) -> Result<AteResult> {
    let matches = associate(
        &gt.stamps(),
        &est.stamps(),
        options.offset,
        options.max_difference,
    );
    if matches.len() < 2 {
        return Err(Error::data(format!(
            "only {} matching timestamp pairs between the ground truth ({} poses) and the estimate \
             ({} poses) within {} s: need at least 2 (is it the right sequence?)",
            matches.len(),
            gt.len(),
            est.len(),
            options.max_difference
        )));
    }
    let data: Vec<Vector3<f64>> = matches
        .iter()
        .map(|&(i, _)| gt.poses[i].pose.translation.vector)
        .collect();
    let model: Vec<Vector3<f64>> = matches
        .iter()
        .map(|&(_, j)| est.poses[j].pose.translation.vector)
        .collect();
    let alignment = umeyama(&model, &data, options.with_scale)?;
    let pairs: Vec<AtePair> = matches
        .iter()
        .zip(model.iter().zip(&data))
        .map(|(&(i, j), (m, d))| AtePair {
            gt_stamp: gt.poses[i].stamp,
            est_stamp: est.poses[j].stamp,
            error: (alignment.apply(m) - d).norm(),
        })
        .collect();
    let errors: Vec<f64> = pairs.iter().map(|p| p.error).collect();
    let stats = Stats::of(&errors).ok_or_else(|| Error::data("no pair"))?;
    Ok(AteResult {
        stats,
        alignment,
        pairs,
    })
}
