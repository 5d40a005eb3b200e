//! Frame latency and the time share of each tracker stage, from the per-frame statistics file
//! that `slam run` writes next to `trajectory.txt` (`stats.csv`).
//!
//! The file is comma-separated text: a header line naming the columns, then one line per
//! frame. Columns are found **by name**, never by position, so columns may be added or
//! reordered:
//!
//! - `total_ms` (required) is the frame's latency, milliseconds;
//! - every other column whose name ends in `_ms` is a **stage**, named by the column without
//!   `_ms` (`pyramid_ms` is the stage `pyramid`);
//! - the other columns (`frame`, `stamp`, `state`, counts) are not read.
//!
//! Blank lines are skipped; fields are not quoted (no field holds a comma). A line with another
//! number of fields than the header, or a time that is not a finite number >= 0, is an error
//! naming the file and the line. Every frame counts, lost ones included.
//!
//! Defined exactly as follows, over the `N` frames with `t_k` their `total_ms`:
//!
//! - **FPL** (the AGH study's frame latency, its Eq. 12) is the mean `sum(t_k) / N`;
//! - the median and the 99th percentile are numpy's default percentiles (linear interpolation
//!   between the sorted values at rank `(N - 1) q`); `slam run` prints the nearest rank
//!   instead, which can differ from these by up to one step between neighbouring values;
//! - a stage's **mean** is `sum(s_k) / N` and its **share** is `100 sum(s_k) / sum(t_k)`
//!   percent, `s_k` its times;
//! - **outside the stages** is `sum(t_k) - sum over stages of sum(s_k)`, with its mean and
//!   share the same way: the time of the frame not in any stage column (reading the images,
//!   bookkeeping). Stages that nest (one timed inside another) make it negative.

use std::fmt;
use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use crate::error::{read_text, shown, Error, Result};

/// The required latency column.
pub const TOTAL_COLUMN: &str = "total_ms";

/// One stage of the tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct StageTime {
    /// The stage: the column name without `_ms`.
    pub name: String,
    /// Summed time over all frames, milliseconds.
    pub sum_ms: f64,
    /// Mean time per frame, milliseconds.
    pub mean_ms: f64,
    /// Share of the summed frame latency, percent; `None` when the summed latency is 0.
    pub share_percent: Option<f64>,
}

/// Frame latency and stage times of one `stats.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct Latency {
    /// The file read.
    pub source: PathBuf,
    /// Number of frames (data lines).
    pub frames: usize,
    /// FPL (AGH Eq. 12): mean of `total_ms`, milliseconds.
    pub mean_ms: f64,
    /// Median of `total_ms` (numpy's), milliseconds.
    pub median_ms: f64,
    /// 99th percentile of `total_ms` (numpy's linear interpolation), milliseconds.
    pub p99_ms: f64,
    /// Largest `total_ms`, milliseconds.
    pub max_ms: f64,
    /// Summed `total_ms`, milliseconds.
    pub sum_ms: f64,
    /// The stages, in the order of their columns.
    pub stages: Vec<StageTime>,
    /// The summed latency outside every stage column (negative when stages nest).
    pub outside: StageTime,
}

/// The `q` quantile (0 to 1) of `sorted` (ascending, not empty) as numpy's default
/// (`method = "linear"`): linear interpolation between the values at ranks around `(n - 1) q`.
pub fn percentile_sorted(sorted: &[f64], q: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * q.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Reads `stats.csv` at `path` and computes its [`Latency`].
pub fn read_latency(path: &Path) -> Result<Latency> {
    let text = read_text(path)?;
    parse_latency(path, &text)
}

/// Computes the [`Latency`] of `text`, the contents of the file `path` (named in errors).
pub fn parse_latency(path: &Path, text: &str) -> Result<Latency> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(k, l)| (k + 1, l.trim_end_matches('\r')))
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((header_line, header)) = lines.next() else {
        return Err(Error::invalid(
            path,
            format!(
                "no header line: expected a stats.csv of `slam run` with a `{TOTAL_COLUMN}` column"
            ),
        ));
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    for (k, n) in names.iter().enumerate() {
        if names[..k].contains(n) {
            return Err(Error::parse(
                path,
                header_line,
                format!("a header with distinct column names (`{n}` is there twice)"),
                header,
            ));
        }
    }
    let Some(total_col) = names.iter().position(|n| *n == TOTAL_COLUMN) else {
        return Err(Error::parse(
            path,
            header_line,
            format!("a header line naming a `{TOTAL_COLUMN}` column"),
            header,
        ));
    };
    let stage_cols: Vec<usize> = (0..names.len())
        .filter(|&k| k != total_col && names[k].ends_with("_ms"))
        .collect();

    let mut totals = Vec::new();
    let mut stage_sums = vec![0.0; stage_cols.len()];
    for (line, l) in lines {
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            return Err(Error::parse(
                path,
                line,
                format!(
                    "{} comma-separated fields as in the header (line {header_line}), not {}",
                    names.len(),
                    fields.len()
                ),
                l,
            ));
        }
        let time = |k: usize| -> Result<f64> {
            match fields[k].parse::<f64>() {
                Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
                _ => Err(Error::parse(
                    path,
                    line,
                    format!(
                        "a time in milliseconds (a number >= 0) in column `{}` (field {})",
                        names[k],
                        k + 1
                    ),
                    fields[k],
                )),
            }
        };
        totals.push(time(total_col)?);
        for (sum, &k) in stage_sums.iter_mut().zip(&stage_cols) {
            *sum += time(k)?;
        }
    }
    if totals.is_empty() {
        return Err(Error::invalid(
            path,
            format!("no frame: the header (line {header_line}) is followed by no data line"),
        ));
    }
    let n = totals.len() as f64;
    let sum_ms: f64 = totals.iter().sum();
    let stage = |name: String, sum: f64| StageTime {
        name,
        sum_ms: sum,
        mean_ms: sum / n,
        share_percent: (sum_ms > 0.0).then(|| 100.0 * sum / sum_ms),
    };
    let stages: Vec<StageTime> = stage_cols
        .iter()
        .zip(&stage_sums)
        .map(|(&k, &sum)| stage(names[k].trim_end_matches("_ms").to_string(), sum))
        .collect();
    let outside = stage(
        "outside the stages".to_string(),
        sum_ms - stage_sums.iter().sum::<f64>(),
    );
    let mut sorted = totals.clone();
    sorted.sort_by(f64::total_cmp);
    Ok(Latency {
        source: path.to_path_buf(),
        frames: totals.len(),
        mean_ms: sum_ms / n,
        median_ms: percentile_sorted(&sorted, 0.5),
        p99_ms: percentile_sorted(&sorted, 0.99),
        max_ms: sorted[sorted.len() - 1],
        sum_ms,
        stages,
        outside,
    })
}

fn stage_json(s: &StageTime) -> Value {
    json!({
        "name": s.name, "mean_ms": s.mean_ms, "sum_ms": s.sum_ms, "share_percent": s.share_percent,
    })
}

impl Latency {
    /// The latency as JSON, milliseconds and percent.
    pub fn to_json(&self) -> Value {
        json!({
            "definition": "FPL (AGH Eq. 12): mean of total_ms over every frame of stats.csv; \
                median and p99 by numpy's linear interpolation; a stage's share is its summed \
                time over the summed total_ms, in percent",
            "file": self.source.display().to_string(),
            "frames": self.frames,
            "fpl_mean_ms": self.mean_ms,
            "median_ms": self.median_ms,
            "p99_ms": self.p99_ms,
            "max_ms": self.max_ms,
            "sum_ms": self.sum_ms,
            "stages": self.stages.iter().map(stage_json).collect::<Vec<_>>(),
            "outside_stages": stage_json(&self.outside),
        })
    }
}

impl fmt::Display for Latency {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "Frame latency from {}: {} frames",
            shown(&self.source),
            self.frames
        )?;
        writeln!(
            f,
            "FPL (AGH Eq. 12) mean {:.3} ms, median {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            self.mean_ms, self.median_ms, self.p99_ms, self.max_ms
        )?;
        writeln!(f, "{:<20} {:>12} {:>10}", "stage", "mean [ms]", "share [%]")?;
        for s in self.stages.iter().chain(std::iter::once(&self.outside)) {
            let share = s
                .share_percent
                .map_or("-".to_string(), |p| format!("{p:.1}"));
            writeln!(f, "{:<20} {:>12.3} {:>10}", s.name, s.mean_ms, share)?;
        }
        writeln!(
            f,
            "(mean over every frame; share of the summed total_ms; median and p99 interpolated \
             as numpy's)"
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "frame,stamp,state,keyframe,detected,pyramid_ms,flow_ms,total_ms";

    #[test]
    fn fpl_percentiles_and_shares_by_hand() {
        // Totals 2, 4, 6, 8: mean 5, median 5, p99 at rank 2.97 = 6 + 0.97 * 2 = 7.94.
        // pyramid sums to 4 of 20 (20 %), flow to 10 (50 %), the rest 6 (30 %).
        let text = format!(
            "{HEADER}\n0,0.0,Tracking,1,100,1.0,2.0,2.0\n1,0.033,Tracking,0,90,1.0,2.0,4.0\n\
             \n2,0.067,Lost,0,80,1.0,3.0,6.0\r\n3,0.1,Tracking,0,95,1.0,3.0,8.0\n"
        );
        let l = parse_latency(Path::new("stats.csv"), &text).unwrap();
        assert_eq!(l.frames, 4);
        assert_eq!(
            (l.mean_ms, l.median_ms, l.max_ms, l.sum_ms),
            (5.0, 5.0, 8.0, 20.0)
        );
        assert!((l.p99_ms - 7.94).abs() < 1e-12, "{}", l.p99_ms);
        let names: Vec<&str> = l.stages.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, vec!["pyramid", "flow"]);
        assert_eq!(l.stages[0].mean_ms, 1.0);
        assert!((l.stages[0].share_percent.unwrap() - 20.0).abs() < 1e-12);
        assert!((l.stages[1].share_percent.unwrap() - 50.0).abs() < 1e-12);
        assert!((l.outside.sum_ms - 6.0).abs() < 1e-12);
        assert!((l.outside.share_percent.unwrap() - 30.0).abs() < 1e-12);
    }

    #[test]
    fn columns_are_found_by_name_in_any_order_and_new_ones_are_stages() {
        // A later layout: total first, two more stages and a count column; `frame_ms_count`
        // does not end in `_ms` and is not a stage.
        let text = "total_ms,ransac_ms,frame,dynamic_ms,frame_ms_count,flow_ms\n\
                    10,1,0,2,7,3\n30,3,1,4,9,5\n";
        let l = parse_latency(Path::new("s.csv"), text).unwrap();
        let got: Vec<(&str, f64)> = l
            .stages
            .iter()
            .map(|s| (s.name.as_str(), s.mean_ms))
            .collect();
        assert_eq!(got, vec![("ransac", 2.0), ("dynamic", 3.0), ("flow", 4.0)]);
        assert_eq!(l.mean_ms, 20.0);
        assert!((l.outside.mean_ms - 11.0).abs() < 1e-12);
        // Two values: median 20, p99 = 10 + 0.99 * 20.
        assert!((l.p99_ms - 29.8).abs() < 1e-12);
    }

    #[test]
    fn percentiles_match_numpy_on_a_brute_force_list() {
        // numpy.percentile([0, 1, ..., 100], 99) is 99 and of [0..=9] it is 8.91.
        let v: Vec<f64> = (0..=100).map(f64::from).collect();
        assert_eq!(percentile_sorted(&v, 0.99), 99.0);
        let v: Vec<f64> = (0..=9).map(f64::from).collect();
        assert!((percentile_sorted(&v, 0.99) - 8.91).abs() < 1e-12);
        assert_eq!(percentile_sorted(&v, 0.5), 4.5);
        assert_eq!(percentile_sorted(&[3.0], 0.99), 3.0);
    }

    #[test]
    fn bad_files_name_the_file_the_line_and_what_was_expected() {
        let p = Path::new("run/stats.csv");
        let err = |text: &str| parse_latency(p, text).unwrap_err().to_string();
        let bad_number =
            format!("{HEADER}\n0,0,Tracking,1,100,1.0,2.0,2.0\n1,0,Tracking,0,9,x,2,4\n");
        let e = err(&bad_number);
        assert!(
            e.starts_with("run/stats.csv:3: expected a time in milliseconds")
                && e.contains("column `pyramid_ms` (field 6)")
                && e.ends_with("found `x`"),
            "{e}"
        );
        let e = err(&format!("{HEADER}\n0,0,Tracking,1,100,1.0,2.0\n"));
        assert!(
            e.starts_with("run/stats.csv:2: expected 8 comma-separated fields")
                && e.contains("not 7"),
            "{e}"
        );
        let e = err(&format!("{HEADER}\n0,0,Tracking,1,100,1.0,2.0,-1\n"));
        assert!(e.contains(":2:") && e.contains("`total_ms`"), "{e}");
        let e = err(&format!("{HEADER}\n0,0,Tracking,1,100,1.0,2.0,NaN\n"));
        assert!(e.contains(":2:") && e.contains("found `NaN`"), "{e}");
        let e = err("frame,pyramid_ms\n0,1\n");
        assert!(
            e.starts_with("run/stats.csv:1: expected a header line naming a `total_ms`"),
            "{e}"
        );
        let e = err("total_ms,flow_ms,flow_ms\n1,1,1\n");
        assert!(
            e.contains(":1:") && e.contains("`flow_ms` is there twice"),
            "{e}"
        );
        let e = err(&format!("\n{HEADER}\n\n"));
        assert!(
            e.contains("header (line 2) is followed by no data line"),
            "{e}"
        );
        assert!(err("").contains("no header line"));
        let e = read_latency(Path::new("/nonexistent/stats.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("/nonexistent/stats.csv"), "{e}");
    }
}
