//! Stamped pose trajectories in the TUM format `timestamp tx ty tz qx qy qz qw`: reading (with
//! the list rules of [`crate::dataset::list`]) and writing (at least 6 decimals, quaternions kept
//! sign-continuous from row to row).

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use crate::dataset::list::{parse_f64, parse_file_list};
use crate::error::{read_text, Error, Result, Warning};

/// A pose with its timestamp. The pose maps camera (or body) coordinates to world coordinates,
/// as the TUM ground truth does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StampedPose {
    /// Timestamp in seconds.
    pub stamp: f64,
    /// Camera-to-world rigid transform.
    pub pose: Isometry3<f64>,
}

/// A trajectory: poses sorted by timestamp, each timestamp once.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    /// The poses, sorted by timestamp.
    pub poses: Vec<StampedPose>,
}

/// The expected layout of one trajectory line, for messages.
const TUM_LINE: &str = "8 fields `timestamp tx ty tz qx qy qz qw`";

impl Trajectory {
    /// Builds a trajectory from poses in any order (sorted here; for equal stamps the last wins).
    pub fn from_poses(mut poses: Vec<StampedPose>) -> Self {
        poses.sort_by(|a, b| a.stamp.total_cmp(&b.stamp));
        let mut out: Vec<StampedPose> = Vec::with_capacity(poses.len());
        for p in poses {
            match out.last_mut() {
                Some(last) if last.stamp == p.stamp => *last = p,
                _ => out.push(p),
            }
        }
        Trajectory { poses: out }
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// True when there is no pose.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// The timestamps, ascending.
    pub fn stamps(&self) -> Vec<f64> {
        self.poses.iter().map(|p| p.stamp).collect()
    }

    /// Reads a TUM trajectory file; warnings (skipped rows, duplicates) are dropped.
    pub fn read_tum(path: &Path) -> Result<Self> {
        Self::read_tum_with_warnings(path).map(|(t, _)| t)
    }

    /// Reads a TUM trajectory file and returns the warnings met on the way.
    ///
    /// Rows holding a NaN, and rows whose quaternion is all zero, are skipped with a warning, as
    /// TUM's `evaluate_rpe.py` does. Quaternions are normalised.
    pub fn read_tum_with_warnings(path: &Path) -> Result<(Self, Vec<Warning>)> {
        let text = read_text(path)?;
        Self::parse_tum(path, &text)
    }

    /// Parses the text of a TUM trajectory file; `path` is used in messages only.
    pub fn parse_tum(path: &Path, text: &str) -> Result<(Self, Vec<Warning>)> {
        let list = parse_file_list(path, text)?;
        let mut warnings = list.warnings;
        let mut poses = Vec::with_capacity(list.entries.len());
        let raw_lines: Vec<&str> = text.split('\n').collect();
        for entry in &list.entries {
            let raw = raw_lines.get(entry.line - 1).copied().unwrap_or("");
            if entry.fields.len() < 7 {
                return Err(Error::parse(path, entry.line, TUM_LINE, raw));
            }
            let mut v = [0.0f64; 7];
            for (k, field) in entry.fields[..7].iter().enumerate() {
                v[k] = parse_f64(field).ok_or_else(|| {
                    Error::parse(
                        path,
                        entry.line,
                        format!("a number in field {} of {TUM_LINE}", k + 2),
                        raw,
                    )
                })?;
            }
            if v.iter().any(|x| x.is_nan()) {
                warnings.push(Warning::at(path, entry.line, "row has NaNs, skipped"));
                continue;
            }
            if v.iter().any(|x| x.is_infinite()) {
                return Err(Error::parse(path, entry.line, "finite numbers", raw));
            }
            let q = Quaternion::new(v[6], v[3], v[4], v[5]);
            let norm = q.norm();
            if norm == 0.0 {
                warnings.push(Warning::at(
                    path,
                    entry.line,
                    "quaternion is zero, row skipped",
                ));
                continue;
            }
            if (norm - 1.0).abs() > 1e-2 {
                warnings.push(Warning::at(
                    path,
                    entry.line,
                    format!("quaternion norm is {norm:.4}, normalised"),
                ));
            }
            poses.push(StampedPose {
                stamp: entry.stamp,
                pose: Isometry3::from_parts(
                    Translation3::new(v[0], v[1], v[2]),
                    UnitQuaternion::from_quaternion(q),
                ),
            });
        }
        Ok((Trajectory::from_poses(poses), warnings))
    }

    /// Formats the trajectory as TUM text: a `#` header line, then one row per pose with the
    /// timestamp to 6 decimals and the values to 9; each quaternion is flipped when needed so
    /// that it lies on the same side as the one before it.
    pub fn to_tum_string(&self) -> String {
        let mut s = String::with_capacity(64 + self.poses.len() * 96);
        s.push_str("# timestamp tx ty tz qx qy qz qw\n");
        let mut prev: Option<Quaternion<f64>> = None;
        for p in &self.poses {
            let t = p.pose.translation.vector;
            let mut q = *p.pose.rotation.quaternion();
            if let Some(prev) = prev {
                if prev.coords.dot(&q.coords) < 0.0 {
                    q = -q;
                }
            }
            prev = Some(q);
            let _ = writeln!(
                s,
                "{:.6} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9}",
                p.stamp, t.x, t.y, t.z, q.i, q.j, q.k, q.w
            );
        }
        s
    }

    /// Writes the trajectory as a TUM file (see [`Trajectory::to_tum_string`]), whole or not
    /// at all ([`crate::output::write_file`]).
    pub fn write_tum(&self, path: &Path) -> Result<()> {
        crate::output::write_file(path, self.to_tum_string().as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn parse(text: &str) -> Result<(Trajectory, Vec<Warning>)> {
        Trajectory::parse_tum(Path::new("gt.txt"), text)
    }

    #[test]
    fn reads_rows_and_skips_nan_and_zero_quaternions() {
        let (t, w) =
            parse("# h\n2 1 2 3 0 0 0 1\n1 0 0 0 0 0 0 2\n3 nan 0 0 0 0 0 1\n4 0 0 0 0 0 0 0\n")
                .unwrap();
        assert_eq!(t.stamps(), vec![1.0, 2.0]);
        assert!((t.poses[0].pose.rotation.quaternion().w - 1.0).abs() < 1e-12);
        assert_eq!(w.len(), 4, "{w:?}"); // norm 2, NaN, zero quaternion, out of order
    }

    #[test]
    fn short_rows_are_errors_with_file_and_line() {
        let e = parse("1 0 0 0 0 0 1\n").unwrap_err().to_string();
        assert!(e.starts_with("gt.txt:1: expected 8 fields"), "{e}");
        let e = parse("1 0 0 0 x 0 0 1\n").unwrap_err().to_string();
        assert!(e.contains("field 5"), "{e}");
    }

    #[test]
    fn writing_keeps_quaternions_continuous_and_round_trips() {
        let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3);
        let flipped = UnitQuaternion::new_unchecked(-*r.quaternion());
        let t = Trajectory::from_poses(vec![
            StampedPose {
                stamp: 1.0,
                pose: Isometry3::from_parts(Translation3::new(1.0, 2.0, 3.0), r),
            },
            StampedPose {
                stamp: 2.0,
                pose: Isometry3::from_parts(Translation3::new(1.0, 2.0, 3.0), flipped),
            },
        ]);
        let text = t.to_tum_string();
        let rows: Vec<&str> = text.lines().skip(1).collect();
        assert_eq!(rows[0].split(' ').nth(7), rows[1].split(' ').nth(7));
        assert!(rows[0].starts_with("1.000000 1.000000000"));
        let (back, _) = parse(&text).unwrap();
        assert_eq!(back.len(), 2);
        assert!(back.poses[1].pose.rotation.angle_to(&r) < 1e-8);
    }
}
