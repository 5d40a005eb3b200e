//! Loop-closure precision and recall against the ground truth (`slam eval --loops FILE`).
//!
//! **The loops file** holds one detected closure a line: `t_query t_match`, two timestamps in
//! seconds (of the estimate's clock, like its trajectory), the querying keyframe and the old
//! keyframe it was matched to, separated by spaces or tabs. Lines starting with `#` and blank
//! lines are skipped; an empty file means that no loop was closed. Any other line, a stamp that
//! is not a finite number, and `t_match > t_query` are errors naming the file and the line.
//!
//! **Ground truth at a stamp**: the stamp (plus `offset`) is associated with the ground truth's
//! stamps as the ATE does (`associate.py`, strictly within `max_difference`).
//!
//! - A **detection** is a **true positive** when the ground-truth poses at `t_query` and
//!   `t_match` are within [`MATCH_DISTANCE`] metres and [`MATCH_ANGLE_DEG`] degrees of each
//!   other, otherwise a **false positive**. A detection whose stamps have no ground truth is an
//!   error (the wrong sequence, or the wrong clock).
//! - A **keyframe** (a pose of the keyframe trajectory, or else of the estimate) **has a
//!   revisit** when its ground-truth pose is within [`REVISIT_DISTANCE`] metres and
//!   [`REVISIT_ANGLE_DEG`] degrees of the ground truth at some time at least
//!   [`REVISIT_MIN_GAP_S`] seconds earlier. Keyframes without ground truth are counted apart.
//! - **Precision** = true positives / detections (none without a detection); **recall** = the
//!   keyframes with a revisit that are the query of a true positive (`t_query` within
//!   `max_difference` of the keyframe's stamp) / the keyframes with a revisit (none without a
//!   revisit).

use std::fmt;
use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use serde_json::{json, Value};

use crate::dataset::associate::{associate, DEFAULT_MAX_DIFFERENCE};
use crate::dataset::list::parse_f64;
use crate::error::{read_text, Error, Result};
use crate::trajectory::Trajectory;

/// A keyframe has a revisit when the ground truth came this close before, metres.
pub const REVISIT_DISTANCE: f64 = 0.5;
/// ... and this close in rotation, degrees.
pub const REVISIT_ANGLE_DEG: f64 = 30.0;
/// ... at least this long before, seconds.
pub const REVISIT_MIN_GAP_S: f64 = 10.0;
/// A detection is a true positive when its two ground-truth poses are this close, metres.
pub const MATCH_DISTANCE: f64 = 1.0;
/// ... and this close in rotation, degrees.
pub const MATCH_ANGLE_DEG: f64 = 45.0;

/// What a line of a loops file holds, for messages.
const LOOPS_LINE: &str = "a line `t_query t_match` (two timestamps in seconds, t_match <= t_query)";

/// One detected loop closure, as read from a loops file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopClosure {
    /// Stamp of the querying keyframe, seconds.
    pub t_query: f64,
    /// Stamp of the old keyframe it was matched to, seconds.
    pub t_match: f64,
    /// Line of the file (1-based).
    pub line: usize,
}

/// The detections of a loops file and the file's name (for messages).
#[derive(Debug, Clone, PartialEq)]
pub struct Loops {
    /// The file the closures were read from.
    pub path: PathBuf,
    /// The closures in the file's order.
    pub closures: Vec<LoopClosure>,
}

impl Loops {
    /// Reads a loops file (format in the module doc).
    pub fn read(path: &Path) -> Result<Self> {
        let text = read_text(path)?;
        Self::parse(path, &text)
    }

    /// Parses the text of a loops file; `path` names it in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        let mut closures = Vec::new();
        for (k, raw) in text.split('\n').enumerate() {
            let line = k + 1;
            let l = raw.trim_end_matches('\r');
            let l = if k == 0 {
                l.trim_start_matches('\u{feff}')
            } else {
                l
            };
            let t = l.trim();
            if t.is_empty() || t.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = t.split_whitespace().collect();
            let bad = || Error::parse(path, line, LOOPS_LINE, l);
            if fields.len() != 2 {
                return Err(bad());
            }
            let (Some(t_query), Some(t_match)) = (parse_f64(fields[0]), parse_f64(fields[1]))
            else {
                return Err(bad());
            };
            if !t_query.is_finite() || !t_match.is_finite() || t_match > t_query {
                return Err(bad());
            }
            closures.push(LoopClosure {
                t_query,
                t_match,
                line,
            });
        }
        Ok(Loops {
            path: path.to_path_buf(),
            closures,
        })
    }
}

/// Options of [`loop_closures`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopOptions {
    /// Revisit distance, metres.
    pub revisit_distance: f64,
    /// Revisit angle, radians.
    pub revisit_angle: f64,
    /// Least time back to a revisited pose, seconds.
    pub revisit_min_gap: f64,
    /// True-positive distance, metres.
    pub match_distance: f64,
    /// True-positive angle, radians.
    pub match_angle: f64,
    /// Largest stamp difference of an association with the ground truth, seconds.
    pub max_difference: f64,
    /// Added to the keyframe and loop stamps before association, seconds.
    pub offset: f64,
}

impl Default for LoopOptions {
    fn default() -> Self {
        LoopOptions {
            revisit_distance: REVISIT_DISTANCE,
            revisit_angle: REVISIT_ANGLE_DEG.to_radians(),
            revisit_min_gap: REVISIT_MIN_GAP_S,
            match_distance: MATCH_DISTANCE,
            match_angle: MATCH_ANGLE_DEG.to_radians(),
            max_difference: DEFAULT_MAX_DIFFERENCE,
            offset: 0.0,
        }
    }
}

/// One detection judged against the ground truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopDetection {
    /// The detection.
    pub closure: LoopClosure,
    /// Ground-truth distance between the two keyframes, metres.
    pub distance: f64,
    /// Ground-truth rotation between them, radians.
    pub angle: f64,
    /// Within the true-positive thresholds.
    pub true_positive: bool,
}

/// The result of [`loop_closures`].
#[derive(Debug, Clone, PartialEq)]
pub struct LoopResult {
    /// The options used.
    pub options: LoopOptions,
    /// Every detection, in the file's order.
    pub detections: Vec<LoopDetection>,
    /// Keyframes given.
    pub keyframes: usize,
    /// Keyframes without a ground-truth pose within `max_difference` (left out of the recall).
    pub keyframes_without_gt: usize,
    /// Keyframes with a revisit.
    pub keyframes_with_revisit: usize,
    /// Keyframes with a revisit that are the query of a true positive.
    pub revisits_closed: usize,
}

impl LoopResult {
    /// Number of true positives.
    pub fn true_positives(&self) -> usize {
        self.detections.iter().filter(|d| d.true_positive).count()
    }

    /// Number of false positives.
    pub fn false_positives(&self) -> usize {
        self.detections.len() - self.true_positives()
    }

    /// True positives / detections; `None` without a detection.
    pub fn precision(&self) -> Option<f64> {
        (!self.detections.is_empty())
            .then(|| self.true_positives() as f64 / self.detections.len() as f64)
    }

    /// Revisits closed / keyframes with a revisit; `None` when no keyframe has a revisit.
    pub fn recall(&self) -> Option<f64> {
        (self.keyframes_with_revisit > 0)
            .then(|| self.revisits_closed as f64 / self.keyframes_with_revisit as f64)
    }

    /// The result as JSON (angles in degrees).
    pub fn to_json(&self) -> Value {
        let o = &self.options;
        json!({
            "detections": self.detections.len(),
            "true_positives": self.true_positives(),
            "false_positives": self.false_positives(),
            "precision": self.precision(),
            "keyframes": self.keyframes,
            "keyframes_without_gt": self.keyframes_without_gt,
            "keyframes_with_revisit": self.keyframes_with_revisit,
            "revisits_closed": self.revisits_closed,
            "recall": self.recall(),
            "revisit": { "distance_m": o.revisit_distance, "angle_deg": o.revisit_angle.to_degrees(), "min_gap_s": o.revisit_min_gap },
            "match": { "distance_m": o.match_distance, "angle_deg": o.match_angle.to_degrees() },
            "list": self.detections.iter().map(|d| json!({
                "t_query": d.closure.t_query, "t_match": d.closure.t_match, "line": d.closure.line,
                "distance_m": d.distance, "angle_deg": d.angle.to_degrees(), "true_positive": d.true_positive,
            })).collect::<Vec<_>>(),
        })
    }
}

/// Translation (metres) and rotation (radians) between two poses.
fn pose_distance(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).norm(),
        a.rotation.angle_to(&b.rotation),
    )
}

/// For each stamp (plus `offset`), the index of its ground-truth pose, when one is within
/// `max_difference` (the ATE's association).
fn gt_indices(gt: &Trajectory, stamps: &[f64], options: &LoopOptions) -> Vec<Option<usize>> {
    let mut out = vec![None; stamps.len()];
    for (i, j) in associate(&gt.stamps(), stamps, options.offset, options.max_difference) {
        out[j] = Some(i);
    }
    out
}

/// Judges the detections of `loops` and counts the revisits among `keyframe_stamps` (seconds,
/// of the estimate's clock) against the ground truth `gt`.
pub fn loop_closures(
    gt: &Trajectory,
    keyframe_stamps: &[f64],
    loops: &Loops,
    options: &LoopOptions,
) -> Result<LoopResult> {
    // Each distinct stamp once, so that the one-to-one association does not drop repeats.
    let mut stamps: Vec<f64> = loops
        .closures
        .iter()
        .flat_map(|c| [c.t_query, c.t_match])
        .collect();
    stamps.sort_by(f64::total_cmp);
    stamps.dedup();
    let found = gt_indices(gt, &stamps, options);
    let gt_at = |t: f64, c: &LoopClosure| -> Result<&Isometry3<f64>> {
        let k = stamps.partition_point(|&s| s < t);
        found[k].map(|i| &gt.poses[i].pose).ok_or_else(|| {
            Error::parse(
                &loops.path,
                c.line,
                format!(
                    "stamps with a ground-truth pose within {} s (none for {t})",
                    options.max_difference
                ),
                &format!("{} {}", c.t_query, c.t_match),
            )
        })
    };
    let mut detections = Vec::with_capacity(loops.closures.len());
    for c in &loops.closures {
        let (distance, angle) = pose_distance(gt_at(c.t_query, c)?, gt_at(c.t_match, c)?);
        detections.push(LoopDetection {
            closure: *c,
            distance,
            angle,
            true_positive: distance <= options.match_distance && angle <= options.match_angle,
        });
    }

    let kf = gt_indices(gt, keyframe_stamps, options);
    let mut with_revisit = 0;
    let mut closed = 0;
    for (&t, i) in keyframe_stamps.iter().zip(&kf) {
        let Some(i) = *i else { continue };
        let now = &gt.poses[i];
        let revisit = gt
            .poses
            .iter()
            .take_while(|p| p.stamp <= now.stamp - options.revisit_min_gap)
            .any(|p| {
                let (d, a) = pose_distance(&p.pose, &now.pose);
                d <= options.revisit_distance && a <= options.revisit_angle
            });
        if !revisit {
            continue;
        }
        with_revisit += 1;
        if detections
            .iter()
            .any(|d| d.true_positive && (d.closure.t_query - t).abs() < options.max_difference)
        {
            closed += 1;
        }
    }
    Ok(LoopResult {
        options: *options,
        detections,
        keyframes: keyframe_stamps.len(),
        keyframes_without_gt: kf.iter().filter(|i| i.is_none()).count(),
        keyframes_with_revisit: with_revisit,
        revisits_closed: closed,
    })
}

/// `v` with at most 6 decimals and no trailing zeros (the thresholds, after the degrees went
/// through radians).
fn short(v: f64) -> String {
    let s = format!("{v:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

impl fmt::Display for LoopResult {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let o = &self.options;
        let ratio = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.6}"));
        writeln!(
            f,
            "Loop closures: {} detections, {} true positives, {} false positives (true: ground \
             truth within {} m and {} deg); precision {}",
            self.detections.len(),
            self.true_positives(),
            self.false_positives(),
            short(o.match_distance),
            short(o.match_angle.to_degrees()),
            ratio(self.precision())
        )?;
        writeln!(
            f,
            "Loop revisits: {} of {} keyframes have a revisit (ground truth within {} m and {} deg \
             of a pose >= {} s earlier){}, {} of them closed by a true positive; recall {}",
            self.keyframes_with_revisit,
            self.keyframes,
            short(o.revisit_distance),
            short(o.revisit_angle.to_degrees()),
            short(o.revisit_min_gap),
            if self.keyframes_without_gt > 0 {
                format!(", {} without ground truth", self.keyframes_without_gt)
            } else {
                String::new()
            },
            self.revisits_closed,
            ratio(self.recall())
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::StampedPose;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};
    use std::f64::consts::TAU;

    /// A circle of radius 2 m traversed twice in 40 s (one lap in 20 s), at 10 Hz, looking
    /// along the direction of travel.
    fn circle() -> Trajectory {
        let poses = (0..=400)
            .map(|k| {
                let t = k as f64 * 0.1;
                let th = TAU * t / 20.0;
                StampedPose {
                    stamp: t,
                    pose: Isometry3::from_parts(
                        Translation3::new(2.0 * th.cos(), 2.0 * th.sin(), 0.0),
                        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), th),
                    ),
                }
            })
            .collect();
        Trajectory::from_poses(poses)
    }

    fn loops(text: &str) -> Loops {
        Loops::parse(Path::new("loops.txt"), text).unwrap()
    }

    #[test]
    fn a_true_loop_is_counted_and_a_wrong_one_is_not() {
        let gt = circle();
        // Keyframes every 2 s: 0, 2, ..., 40. The second lap starts at 20 s; a keyframe at t
        // has a revisit when t >= 20 (the pose of t - 20 is the same; 10 s back is 4 m away,
        // and a step of 2 s on the circle is 1.25 m, beyond 0.5 m): keyframes 20, 22, ..., 40.
        let kf: Vec<f64> = (0..=20).map(|k| k as f64 * 2.0).collect();
        let text = "# t_query t_match\n\
                    24.0 4.0\n\
                    \n\
                    30.0 10.1\n\
                    36.0 6.0\n";
        let r = loop_closures(&gt, &kf, &loops(text), &LoopOptions::default()).unwrap();
        // 24 -> 4: the same pose, TP. 30 -> 10.1: 6.3 cm and 1.8 deg off, TP. 36 -> 6: half a
        // lap apart (4 m, 180 deg), FP.
        assert_eq!(r.detections.len(), 3);
        assert_eq!(r.true_positives(), 2);
        assert_eq!(r.false_positives(), 1);
        assert!(!r.detections[2].true_positive);
        assert_eq!(r.detections[2].closure.line, 5);
        assert!((r.detections[2].distance - 4.0).abs() < 1e-9);
        assert_eq!(r.keyframes, 21);
        assert_eq!(r.keyframes_with_revisit, 11);
        assert_eq!(r.revisits_closed, 2);
        assert!((r.precision().unwrap() - 2.0 / 3.0).abs() < 1e-12);
        assert!((r.recall().unwrap() - 2.0 / 11.0).abs() < 1e-12);
        let shown = r.to_string();
        assert!(
            shown.contains("3 detections, 2 true positives, 1 false positives"),
            "{shown}"
        );
        assert!(
            shown.contains("11 of 21 keyframes have a revisit"),
            "{shown}"
        );
        assert!(shown.contains("recall 0.181818"), "{shown}");
    }

    #[test]
    fn no_detection_and_no_revisit_are_not_available() {
        let gt = circle();
        let r = loop_closures(&gt, &[0.0, 5.0, 10.0], &loops(""), &LoopOptions::default()).unwrap();
        assert_eq!((r.precision(), r.recall()), (None, None));
        let shown = r.to_string();
        assert!(shown.contains("precision n/a"), "{shown}");
        assert!(shown.contains("recall n/a"), "{shown}");
        // Only comments is also no loop; keyframes with no ground truth are counted apart.
        let r = loop_closures(
            &gt,
            &[30.0, 99.0],
            &loops("# none\n"),
            &LoopOptions::default(),
        )
        .unwrap();
        assert_eq!((r.keyframes_with_revisit, r.keyframes_without_gt), (1, 1));
        assert_eq!(r.recall(), Some(0.0));
    }

    #[test]
    fn malformed_lines_name_the_file_and_the_line() {
        let p = Path::new("loops.txt");
        for (text, line) in [
            ("1.0 0.5\n2.0\n", 2),
            ("# c\n1.0 0.5 0.2\n", 2),
            ("abc 0.5\n", 1),
            ("\n\n0.5 1.0\n", 3),
            ("1.0 nan\n", 1),
        ] {
            let e = Loops::parse(p, text).unwrap_err().to_string();
            assert!(
                e.starts_with(&format!(
                    "loops.txt:{line}: expected a line `t_query t_match`"
                )),
                "{text:?}: {e}"
            );
        }
        // A stamp without ground truth names the line too.
        let e = loop_closures(
            &circle(),
            &[],
            &loops("# c\n50.0 1.0\n"),
            &LoopOptions::default(),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("loops.txt:2: expected stamps with a ground-truth pose within 0.02 s"),
            "{e}"
        );
    }
}
