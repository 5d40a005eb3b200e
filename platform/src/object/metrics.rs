//! The OTB metrics (Wu, Lim and Yang, "Online Object Tracking: A Benchmark", CVPR 2013) of
//! tracked boxes against ground truth.
//!
//! Frames without a ground-truth box are left out. A frame the tracker lost (no box) has an
//! infinite centre error and an overlap of 0.
//!
//! - Precision at 20 px: the share of frames whose centre error (distance between the box
//!   centres) is at most 20 pixels.
//! - Success AUC: for each overlap threshold `t = 0, 0.05, ..., 1` (21 values) the share of
//!   frames whose intersection over union is above `t`, averaged over the thresholds.

use slam_core::object::ObjectBox;

/// OTB metrics of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OtbMetrics {
    /// Frames with a ground-truth box (the denominator).
    pub frames: usize,
    /// Share of frames with a centre error of at most 20 px.
    pub precision_20px: f64,
    /// Success AUC (mean over the 21 thresholds of the share of frames with IoU above it).
    pub success_auc: f64,
    /// Mean intersection over union.
    pub mean_iou: f64,
    /// Median centre error, pixels (infinite when most frames were lost).
    pub median_centre_error_px: f64,
}

/// The metrics of `tracked` against `truth` (frame by frame; extra frames on either side are
/// ignored). `None` when no frame has a ground-truth box.
pub fn otb_metrics(
    tracked: &[Option<ObjectBox>],
    truth: &[Option<ObjectBox>],
) -> Option<OtbMetrics> {
    let mut errors = Vec::new();
    let mut ious = Vec::new();
    for (t, g) in tracked.iter().zip(truth) {
        let Some(g) = g else { continue };
        match t {
            Some(b) => {
                let [bx, by] = b.centre();
                let [gx, gy] = g.centre();
                errors.push(f64::from(bx - gx).hypot(f64::from(by - gy)));
                ious.push(f64::from(b.iou(g)));
            }
            None => {
                errors.push(f64::INFINITY);
                ious.push(0.0);
            }
        }
    }
    if ious.is_empty() {
        return None;
    }
    let n = ious.len() as f64;
    let precision = errors.iter().filter(|&&e| e <= 20.0).count() as f64 / n;
    let mut auc = 0.0;
    for k in 0..=20 {
        let t = f64::from(k) * 0.05;
        auc += ious.iter().filter(|&&v| v > t).count() as f64 / n;
    }
    errors.sort_by(f64::total_cmp);
    Some(OtbMetrics {
        frames: ious.len(),
        precision_20px: precision,
        success_auc: auc / 21.0,
        mean_iou: ious.iter().sum::<f64>() / n,
        median_centre_error_px: errors[errors.len() / 2],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_cases() {
        let g = Some(ObjectBox::new(0.0, 0.0, 10.0, 10.0));
        // Perfect: every share is 1 except IoU > 1, which none passes: AUC = 20/21.
        let m = otb_metrics(&[g, g], &[g, g]).unwrap();
        assert_eq!(m.precision_20px, 1.0);
        assert!((m.success_auc - 20.0 / 21.0).abs() < 1e-12);
        // Shifted by 5 px: IoU 50/150 = 1/3, above t = 0..0.30 (7 thresholds); centre error 5.
        let s = Some(ObjectBox::new(5.0, 0.0, 10.0, 10.0));
        let m = otb_metrics(&[s, None], &[g, g]).unwrap();
        assert_eq!(m.frames, 2);
        assert_eq!(m.precision_20px, 0.5);
        assert!(
            (m.success_auc - 7.0 / 21.0 / 2.0).abs() < 1e-12,
            "{}",
            m.success_auc
        );
        assert!((m.mean_iou - 1.0 / 6.0).abs() < 1e-6);
        // Frames without ground truth are left out; none at all gives no metrics.
        let m = otb_metrics(&[s, None], &[g, None]).unwrap();
        assert_eq!(m.frames, 1);
        assert_eq!(otb_metrics(&[s], &[None]), None);
        // 25 px away: outside the precision radius.
        let far = Some(ObjectBox::new(25.0, 0.0, 10.0, 10.0));
        assert_eq!(otb_metrics(&[far], &[g]).unwrap().precision_20px, 0.0);
    }
}
