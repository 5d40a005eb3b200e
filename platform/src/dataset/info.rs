//! What `slam info` tells about a dataset: frame count, duration, rate, timestamp gaps and how
//! much of the frames' time span the ground truth covers.

use std::fmt;

use serde_json::json;

use crate::dataset::associate::{associate, DEFAULT_MAX_DIFFERENCE};
use crate::dataset::{Dataset, Layout};
use crate::eval::stats::median;

/// A gap between two consecutive frames that is longer than twice the median interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gap {
    /// The frame before the gap.
    pub after_index: usize,
    /// Its timestamp.
    pub after_stamp: f64,
    /// The gap, in seconds.
    pub seconds: f64,
}

/// A summary of a dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetInfo {
    /// The layout.
    pub layout: Layout,
    /// Number of frames.
    pub frames: usize,
    /// Frames with a depth image.
    pub frames_with_depth: usize,
    /// First and last frame timestamps (0 when there is no frame).
    pub first_stamp: f64,
    /// Last frame timestamp.
    pub last_stamp: f64,
    /// `last - first`, seconds.
    pub duration: f64,
    /// Frames per second, `(frames - 1) / duration` (0 when undefined).
    pub rate: f64,
    /// Median interval between frames, seconds.
    pub median_interval: f64,
    /// Longest interval between frames, seconds.
    pub max_interval: f64,
    /// Intervals longer than twice the median.
    pub gaps: Vec<Gap>,
    /// Number of ground-truth poses.
    pub gt_poses: usize,
    /// Ground-truth time span `[first, last]`, when there is ground truth.
    pub gt_span: Option<(f64, f64)>,
    /// Fraction of the frames' time span inside the ground truth's span (0..1).
    pub gt_coverage: f64,
    /// Frames that have a ground-truth pose within 0.02 s (associated one to one).
    pub frames_with_gt: usize,
    /// The camera and where it came from.
    pub camera: String,
}

impl DatasetInfo {
    /// Computes the summary of `dataset` (no image is decoded).
    pub fn of(dataset: &Dataset) -> Self {
        let stamps = dataset.stamps();
        let n = stamps.len();
        let intervals: Vec<f64> = stamps.windows(2).map(|w| w[1] - w[0]).collect();
        let median_interval = median(&intervals).unwrap_or(0.0);
        let max_interval = intervals.iter().copied().fold(0.0, f64::max);
        let gaps = intervals
            .iter()
            .enumerate()
            .filter(|(_, &d)| median_interval > 0.0 && d > 2.0 * median_interval)
            .map(|(i, &d)| Gap {
                after_index: i,
                after_stamp: stamps[i],
                seconds: d,
            })
            .collect();
        let (first, last) = match (stamps.first(), stamps.last()) {
            (Some(&a), Some(&b)) => (a, b),
            _ => (0.0, 0.0),
        };
        let duration = last - first;
        let gt = &dataset.ground_truth;
        let gt_span = match (gt.poses.first(), gt.poses.last()) {
            (Some(a), Some(b)) => Some((a.stamp, b.stamp)),
            _ => None,
        };
        let gt_coverage = match gt_span {
            None => 0.0,
            Some((a, b)) if duration > 0.0 => ((b.min(last) - a.max(first)).max(0.0)) / duration,
            Some((a, b)) if n > 0 && a <= first && first <= b => 1.0,
            Some(_) => 0.0,
        };
        let frames_with_gt = associate(&stamps, &gt.stamps(), 0.0, DEFAULT_MAX_DIFFERENCE).len();
        let c = &dataset.camera;
        DatasetInfo {
            layout: dataset.layout,
            frames: n,
            frames_with_depth: dataset.frames.iter().filter(|f| f.depth.is_some()).count(),
            first_stamp: first,
            last_stamp: last,
            duration,
            rate: if duration > 0.0 {
                (n - 1) as f64 / duration
            } else {
                0.0
            },
            median_interval,
            max_interval,
            gaps,
            gt_poses: gt.len(),
            gt_span,
            gt_coverage,
            frames_with_gt,
            camera: format!(
                "{}x{} fx {} fy {} cx {} cy {}{} depth factor {} ({})",
                c.width,
                c.height,
                c.fx,
                c.fy,
                c.cx,
                c.cy,
                if c.is_distorted() {
                    format!(" distortion {:?}", c.distortion)
                } else {
                    String::new()
                },
                c.depth_factor,
                dataset.camera_source
            ),
        }
    }

    /// The summary as JSON.
    pub fn to_json(&self) -> serde_json::Value {
        json!({
            "layout": self.layout.to_string(),
            "frames": self.frames,
            "frames_with_depth": self.frames_with_depth,
            "first_stamp": self.first_stamp,
            "last_stamp": self.last_stamp,
            "duration_s": self.duration,
            "rate_hz": self.rate,
            "median_interval_s": self.median_interval,
            "max_interval_s": self.max_interval,
            "gaps": self.gaps.iter().map(|g| json!({
                "after_index": g.after_index, "after_stamp": g.after_stamp, "seconds": g.seconds
            })).collect::<Vec<_>>(),
            "gt_poses": self.gt_poses,
            "gt_span": self.gt_span.map(|(a, b)| vec![a, b]),
            "gt_coverage": self.gt_coverage,
            "frames_with_gt": self.frames_with_gt,
            "camera": self.camera,
        })
    }
}

impl fmt::Display for DatasetInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "layout            {}", self.layout)?;
        writeln!(
            f,
            "frames            {} ({} with depth)",
            self.frames, self.frames_with_depth
        )?;
        writeln!(
            f,
            "time span         {:.6} .. {:.6} s",
            self.first_stamp, self.last_stamp
        )?;
        writeln!(f, "duration          {:.3} s", self.duration)?;
        writeln!(f, "rate              {:.3} frames/s", self.rate)?;
        writeln!(
            f,
            "intervals         median {:.4} s, max {:.4} s",
            self.median_interval, self.max_interval
        )?;
        if self.gaps.is_empty() {
            writeln!(f, "gaps              none longer than twice the median")?;
        } else {
            writeln!(
                f,
                "gaps              {} longer than twice the median:",
                self.gaps.len()
            )?;
            for g in self.gaps.iter().take(10) {
                writeln!(
                    f,
                    "                  {:.4} s after frame {} (t = {:.6})",
                    g.seconds, g.after_index, g.after_stamp
                )?;
            }
            if self.gaps.len() > 10 {
                writeln!(f, "                  ... and {} more", self.gaps.len() - 10)?;
            }
        }
        match self.gt_span {
            None => writeln!(f, "ground truth      none")?,
            Some((a, b)) => {
                writeln!(
                    f,
                    "ground truth      {} poses, {:.6} .. {:.6} s",
                    self.gt_poses, a, b
                )?;
                writeln!(
                    f,
                    "gt coverage       {:.1} % of the frames' time span, {} of {} frames within 0.02 s",
                    100.0 * self.gt_coverage,
                    self.frames_with_gt,
                    self.frames
                )?;
            }
        }
        write!(f, "camera            {}", self.camera)
    }
}
