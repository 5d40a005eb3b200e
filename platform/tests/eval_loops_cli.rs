//! `slam eval --loops FILE [--keyframes FILE]`: loop-closure precision and recall against the
//! ground truth, in the table, in JSON and in errors.

mod common;

use std::f64::consts::TAU;
use std::path::Path;
use std::process::Output;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use platform::trajectory::{StampedPose, Trajectory};

use common::slam;

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A circle of radius 2 m traversed twice in 40 s (a lap in 20 s), a pose every `dt` seconds,
/// looking along the direction of travel.
fn circle(dt: f64) -> Trajectory {
    let n = (40.0 / dt).round() as usize;
    Trajectory::from_poses(
        (0..=n)
            .map(|k| {
                let t = k as f64 * dt;
                let th = TAU * t / 20.0;
                StampedPose {
                    stamp: t,
                    pose: Isometry3::from_parts(
                        Translation3::new(2.0 * th.cos(), 2.0 * th.sin(), 1.0),
                        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), th),
                    ),
                }
            })
            .collect(),
    )
}

fn write(dir: &Path, name: &str, content: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, content).unwrap();
    path.to_str().unwrap().to_string()
}

fn write_tum(dir: &Path, name: &str, t: &Trajectory) -> String {
    let path = dir.join(name);
    t.write_tum(&path).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn loops_precision_and_recall_in_table_and_json() {
    let dir = common::scratch("eval-loops");
    let gt = write_tum(&dir, "gt.txt", &circle(0.1));
    let est = write_tum(&dir, "est.txt", &circle(0.1));
    // Keyframes every 2 s: those at 20, 22, ..., 40 s (11 of 21) revisit the first lap.
    let kf = write_tum(&dir, "kf.txt", &circle(2.0));
    // 24 -> 4: the same place, a true positive; 36 -> 6: half a lap apart, a false one.
    let loops = write(&dir, "loops.txt", "# t_query t_match\n24.0 4.0\n36.0 6.0\n");

    let o = slam(&["eval", &gt, &est, "--loops", &loops, "--keyframes", &kf]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        out.contains("Loop closures: 2 detections, 1 true positives, 1 false positives (true: ground truth within 1 m and 45 deg); precision 0.500000"),
        "{out}"
    );
    assert!(
        out.contains("Loop revisits: 11 of 21 keyframes have a revisit (ground truth within 0.5 m and 30 deg of a pose >= 10 s earlier), 1 of them closed by a true positive; recall 0.090909"),
        "{out}"
    );

    let o = slam(&[
        "eval",
        &gt,
        &est,
        "--loops",
        &loops,
        "--keyframes",
        &kf,
        "--json",
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let l = &j["loops"];
    assert_eq!(l["detections"], 2);
    assert_eq!(l["true_positives"], 1);
    assert_eq!(l["precision"], 0.5);
    assert_eq!(l["keyframes_with_revisit"], 11);
    assert_eq!(l["list"][1]["line"], 3);
    assert_eq!(l["list"][1]["true_positive"], false);

    // Without --keyframes every pose of EST is a keyframe; an empty file closes no loop.
    let none = write(&dir, "none.txt", "");
    let o = slam(&["eval", &gt, &est, "--loops", &none]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        out.contains("Loop closures: 0 detections, 0 true positives, 0 false positives"),
        "{out}"
    );
    assert!(out.contains("precision n/a"), "{out}");
    assert!(
        out.contains("keyframes have a revisit") && out.contains("of 401 keyframes"),
        "{out}"
    );
    assert!(out.contains("recall 0.000000"), "{out}");
}

#[test]
fn bad_loops_files_name_the_file_and_the_line() {
    let dir = common::scratch("eval-loops-bad");
    let gt = write_tum(&dir, "gt.txt", &circle(0.1));
    let bad = write(&dir, "bad.txt", "# c\n24.0 4.0\n24.0\n");
    let o = slam(&["eval", &gt, &gt, "--loops", &bad]);
    let (_, err) = text(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("bad.txt:3: expected a line `t_query t_match`"),
        "{err}"
    );
    let late = write(&dir, "late.txt", "99.0 4.0\n");
    let o = slam(&["eval", &gt, &gt, "--loops", &late]);
    let (_, err) = text(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("late.txt:1: expected stamps with a ground-truth pose within 0.02 s"),
        "{err}"
    );
    let o = slam(&[
        "eval",
        &gt,
        &gt,
        "--loops",
        dir.join("missing.txt").to_str().unwrap(),
    ]);
    let (_, err) = text(&o);
    assert!(!o.status.success() && err.contains("missing.txt"), "{err}");
    // --keyframes means nothing without --loops.
    let o = slam(&["eval", &gt, &gt, "--keyframes", &gt]);
    assert!(!o.status.success());
}
