//! `slam eval`'s metrics of the studies: RPD (AGH Eq. 10), the pose jumps (AirSim study) and the
//! frame latency of a `slam run` stats.csv (`--stats`), in the table, in JSON and in errors.

mod common;

use std::process::{Command, Output};

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use platform::trajectory::{StampedPose, Trajectory};

fn slam(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_slam"))
        .args(args)
        .output()
        .unwrap()
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// `n` poses at 30 Hz, `step` metres apart along x.
fn line(n: usize, step: f64) -> Trajectory {
    Trajectory::from_poses(
        (0..n)
            .map(|k| StampedPose {
                stamp: k as f64 / 30.0,
                pose: Isometry3::from_parts(
                    Translation3::new(step * k as f64, 0.0, 0.0),
                    UnitQuaternion::identity(),
                ),
            })
            .collect(),
    )
}

fn write_tum(dir: &std::path::Path, name: &str, t: &Trajectory) -> String {
    let path = dir.join(name);
    t.write_tum(&path).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn rpd_agh_and_pose_jumps_by_hand_in_table_and_json() {
    let dir = common::scratch("eval-studies");
    // 10 cm steps in the truth, 11 cm in the estimate: each step is 1 cm wrong, a ratio of 0.1,
    // and each pose jump is 0.11 (no rotation), above 0.07.
    let gt = write_tum(&dir, "gt.txt", &line(10, 0.10));
    let est = write_tum(&dir, "est.txt", &line(10, 0.11));

    let o = slam(&["eval", &gt, &est]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        out.contains("RPD (AGH Eq. 10): mean 0.100000 (10.000 %), median 0.100000, max 0.100000 over 9 consecutive steps; 0 skipped (ground-truth step below 0.001 m, or zero)"),
        "{out}"
    );
    assert!(
        out.contains("Pose jumps (AirSim study metric, |dp| + min(|dq|, |q1 + q2|)): 9 pairs > 0.07, max 0.110000"),
        "{out}"
    );
    // The separate limits stay: an 11 cm step is above 10 cm.
    assert!(out.contains("9 jumps (> 0.1 m or > 10 deg)"), "{out}");

    let o = slam(&[
        "eval",
        &gt,
        &est,
        "--json",
        "--pose-jump-threshold",
        "0.2",
        "--rpd-min-step",
        "0.5",
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let pj = &v["increments"]["pose_jump"];
    assert_eq!(
        (pj["threshold"].as_f64(), pj["flagged_count"].as_u64()),
        (Some(0.2), Some(0))
    );
    assert!((pj["stats"]["max"].as_f64().unwrap() - 0.11).abs() < 1e-12);
    let r = &v["rpd_consecutive"];
    assert_eq!(
        (r["steps"].as_u64(), r["skipped"].as_u64()),
        (Some(9), Some(9))
    );
    assert!(r["ratio"].is_null());
    assert!(v.get("latency").is_none());

    // In Sim(3) the estimate is scaled by 10/11: exact steps, pose jumps of 0.1.
    let o = slam(&["eval", &gt, &est, "--json", "--scale"]);
    let v: serde_json::Value = serde_json::from_str(&text(&o).0).unwrap();
    assert!((v["rpd_consecutive"]["scale"].as_f64().unwrap() - 10.0 / 11.0).abs() < 1e-9);
    assert!(v["rpd_consecutive"]["ratio"]["max"].as_f64().unwrap() < 1e-9);
    let max = v["increments"]["pose_jump"]["stats"]["max"]
        .as_f64()
        .unwrap();
    assert!((max - 0.1).abs() < 1e-9, "{max}");

    let o = slam(&["eval", &gt, &est, "--pose-jump-threshold", "0"]);
    assert!(!o.status.success());
    assert!(text(&o).1.contains("pose jump threshold"), "{}", text(&o).1);
}

/// A stats.csv of a later layout: an added stage and count columns, in another order.
const STATS: &str = "frame,stamp,state,total_ms,flow_ms,dynamic_ms,dynamic_removed,pnp_ms\n\
                     0,0.000000,Tracking,10.000,6.000,1.000,3,2.000\n\
                     1,0.033333,Tracking,20.000,12.000,2.000,5,4.000\n\
                     2,0.066667,Lost,30.000,18.000,3.000,0,6.000\n";

#[test]
fn stats_alone_with_trajectories_and_a_bad_line() {
    let dir = common::scratch("eval-stats");
    let stats = dir.join("stats.csv");
    std::fs::write(&stats, STATS).unwrap();
    let stats = stats.to_str().unwrap();

    // Totals 10, 20, 30: FPL 20, median 20, p99 = 20 + 0.98 * 10 (numpy). Flow is 60 % of the
    // time, dynamic 10 %, pnp 20 %, the rest 10 %.
    let o = slam(&["eval", "--stats", stats]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains(": 3 frames"), "{out}");
    assert!(
        out.contains(
            "FPL (AGH Eq. 12) mean 20.000 ms, median 20.000 ms, p99 29.800 ms, max 30.000 ms"
        ),
        "{out}"
    );
    let row = |name: &str| {
        out.lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_else(|| panic!("no {name} row in {out}"))
            .split_whitespace()
            .rev()
            .take(2)
            .collect::<Vec<_>>()
    };
    assert_eq!(row("flow"), vec!["60.0", "12.000"]);
    assert_eq!(row("dynamic "), vec!["10.0", "2.000"]);
    assert_eq!(row("pnp"), vec!["20.0", "4.000"]);
    assert_eq!(row("outside the stages"), vec!["10.0", "2.000"]);
    assert!(
        !out.contains("dynamic_removed"),
        "a count is not a stage: {out}"
    );

    let o = slam(&["eval", "--stats", stats, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&text(&o).0).unwrap();
    assert_eq!(v["latency"]["fpl_mean_ms"], 20.0);
    assert_eq!(v["latency"]["stages"].as_array().unwrap().len(), 3);

    // With trajectories the latency follows the report, and joins its JSON.
    let gt = write_tum(&dir, "gt.txt", &line(5, 0.1));
    let o = slam(&["eval", &gt, &gt, "--stats", stats]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        out.contains("ATE [m]") && out.contains("FPL (AGH Eq. 12) mean 20.000 ms"),
        "{out}"
    );
    let o = slam(&["eval", &gt, &gt, "--stats", stats, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&text(&o).0).unwrap();
    assert!(v["ate"].is_object() && v["latency"]["frames"] == 3);

    // A malformed row names the file and the line, before any trajectory is read.
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, STATS.replace("20.000,12.000", "20.000,twelve")).unwrap();
    let o = slam(&["eval", &gt, "missing.txt", "--stats", bad.to_str().unwrap()]);
    let (_, err) = text(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("bad.csv:3: expected a time in milliseconds (a number >= 0) in column `flow_ms` (field 5), found `twelve`"),
        "{err}"
    );

    // Without --stats both trajectories are needed.
    let o = slam(&["eval", &gt]);
    assert!(!o.status.success());
    assert!(text(&o).1.contains("<EST>"), "{}", text(&o).1);
}
