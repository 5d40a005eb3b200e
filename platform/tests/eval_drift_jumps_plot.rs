//! RPD, consecutive-pose increments and the SVG plot against analytic cases: a straight line
//! drifting at a known rate, one injected jump and one time gap, and a plot whose series are
//! found in the parsed SVG.

mod common;

use std::process::Command;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use platform::eval::{
    ate, evaluate, increments, rpd, AteOptions, EvalOptions, IncrementOptions, RpdOptions,
};
use platform::export::plot::{plot_svg, ERROR_COLOUR, EST_COLOUR, GT_COLOUR};
use platform::trajectory::{StampedPose, Trajectory};

fn pose(stamp: f64, p: Vector3<f64>, yaw: f64) -> StampedPose {
    StampedPose {
        stamp,
        pose: Isometry3::from_parts(
            Translation3::from(p),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        ),
    }
}

/// `n` poses 10 cm apart along x, 10 Hz, scaled by `1 + drift` and turning `yaw_per_m`
/// radians per metre of ground-truth path.
fn line(n: usize, drift: f64, yaw_per_m: f64) -> Trajectory {
    Trajectory::from_poses(
        (0..n)
            .map(|k| {
                let s = 0.1 * k as f64;
                pose(
                    0.1 * k as f64,
                    Vector3::new((1.0 + drift) * s, 0.0, 0.0),
                    yaw_per_m * s,
                )
            })
            .collect(),
    )
}

#[test]
fn straight_line_with_constant_drift_gives_that_rpd_exactly() {
    let gt = line(201, 0.0, 0.0); // 20 m
    let est = line(201, 0.02, 0.0); // 2 % too long
    let options = RpdOptions {
        distances: vec![1.0, 2.0, 5.0, 19.95, 50.0],
        ..RpdOptions::default()
    };
    let r = rpd(&gt, &est, &options).unwrap();
    assert_eq!(r.associated, 201);
    assert!((r.path_length - 20.0).abs() < 1e-9);
    let counts: Vec<usize> = r.segments.iter().map(|s| s.pairs.len()).collect();
    // D = 1 m spans 10 steps: starts 0..=190; D = 19.95 m needs 200 steps: only start 0.
    assert_eq!(counts, vec![191, 181, 151, 1, 0]);
    for seg in &r.segments[..4] {
        for p in &seg.pairs {
            assert!((p.trans_percent - 2.0).abs() < 1e-9, "{p:?}");
            assert!(p.rot_deg_per_m.abs() < 1e-12, "{p:?}");
            assert!(p.length >= seg.distance - 1e-9 && p.length < seg.distance + 0.1 + 1e-9);
        }
        let s = seg.trans_percent.unwrap();
        assert!((s.mean - 2.0).abs() < 1e-9 && s.max - s.min < 1e-9);
    }
    assert!(r.segments[4].trans_percent.is_none());
    assert!((r.all_trans_percent.unwrap().mean - 2.0).abs() < 1e-9);

    // Through `evaluate`: default lengths 1..8 m for a 20 m path.
    let report = evaluate(&gt, &est, &EvalOptions::default()).unwrap();
    let d: Vec<f64> = report.rpd.segments.iter().map(|s| s.distance).collect();
    assert_eq!(d, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
    let all = report.rpd.all_trans_percent.unwrap();
    assert!((all.mean - 2.0).abs() < 1e-9 && (all.max - 2.0).abs() < 1e-9);
    let j = report.to_json();
    assert!((j["rpd"]["all"]["trans_percent"]["mean"].as_f64().unwrap() - 2.0).abs() < 1e-9);
    assert_eq!(j["rpd"]["segments"][0]["distance_m"], 1.0);
}

#[test]
fn constant_heading_drift_gives_that_rotational_rpd() {
    let gt = line(101, 0.0, 0.0);
    let rate = 0.5f64.to_radians(); // 0.5 deg per metre
    let est = line(101, 0.0, rate);
    let r = rpd(
        &gt,
        &est,
        &RpdOptions {
            distances: vec![1.0, 3.0],
            ..RpdOptions::default()
        },
    )
    .unwrap();
    for seg in &r.segments {
        assert!(!seg.pairs.is_empty());
        for p in &seg.pairs {
            assert!((p.rot_deg_per_m - 0.5).abs() < 1e-9, "{p:?}");
        }
    }
}

#[test]
fn a_monocular_estimate_is_scaled_before_the_drift() {
    let gt = line(101, 0.0, 0.0);
    let est = line(101, 1.0, 0.0); // twice as long: a pure scale, no drift after Sim(3)
    let options = EvalOptions {
        ate: AteOptions {
            with_scale: true,
            ..AteOptions::default()
        },
        ..EvalOptions::default()
    };
    let report = evaluate(&gt, &est, &options).unwrap();
    assert!((report.ate.alignment.scale - 0.5).abs() < 1e-12);
    assert!(report.rpd.all_trans_percent.unwrap().max < 1e-9);
    assert!(report.increments.trans_err.unwrap().max < 1e-12);
}

#[test]
fn rpd_rejects_bad_distances_and_unrelated_trajectories() {
    let gt = line(50, 0.0, 0.0);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let o = RpdOptions {
            distances: vec![1.0, bad],
            ..RpdOptions::default()
        };
        let e = rpd(&gt, &gt, &o).unwrap_err().to_string();
        assert!(e.contains("positive"), "{e}");
    }
    let mut later = gt.clone();
    for p in &mut later.poses {
        p.stamp += 1000.0;
    }
    let e = rpd(&gt, &later, &RpdOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("matching timestamp pairs"), "{e}");
}

/// 100 poses, 1 cm per frame forward at 30 Hz; the estimate jumps 0.5 m at pose 40, its
/// heading jumps 15 degrees at pose 55 (it then goes on forward in the turned heading), and
/// 0.5 s are lost between poses 69 and 70. The ground truth has neither jump.
fn jumpy() -> (Trajectory, Trajectory) {
    let stamp = |k: usize| k as f64 / 30.0 + if k >= 70 { 0.5 } else { 0.0 };
    let gt: Vec<StampedPose> = (0..100)
        .map(|k| pose(stamp(k), Vector3::new(0.01 * k as f64, 0.0, 0.0), 0.0))
        .collect();
    let turn = 15f64.to_radians();
    let est: Vec<StampedPose> = (0..100)
        .map(|k| {
            if k < 55 {
                let x = 0.01 * k as f64 + if k >= 40 { 0.5 } else { 0.0 };
                pose(stamp(k), Vector3::new(x, 0.0, 0.0), 0.0)
            } else {
                let ahead = 0.01 * (k - 54) as f64;
                let p = Vector3::new(0.54 + 0.5 + ahead * turn.cos(), ahead * turn.sin(), 0.0);
                pose(stamp(k), p, turn)
            }
        })
        .collect();
    (Trajectory::from_poses(gt), Trajectory::from_poses(est))
}

#[test]
fn one_jump_one_turn_and_one_gap_are_flagged_exactly_there() {
    let (gt, est) = jumpy();
    let r = increments(Some(&gt), &est, &IncrementOptions::default()).unwrap();
    assert_eq!(r.rows.len(), 99);
    assert_eq!((r.jumps, r.gaps), (2, 1));
    assert!((r.median_dt - 1.0 / 30.0).abs() < 1e-12);
    let flagged: Vec<(usize, bool, bool)> = r.flagged().map(|x| (x.index, x.jump, x.gap)).collect();
    assert_eq!(
        flagged,
        vec![(39, true, false), (54, true, false), (69, false, true)]
    );
    let jump = &r.rows[39];
    assert!((jump.trans - 0.51).abs() < 1e-12);
    assert!((jump.trans_err.unwrap() - 0.5).abs() < 1e-12);
    let turn = &r.rows[54];
    assert!((turn.rot.to_degrees() - 15.0).abs() < 1e-9);
    assert!((turn.rot_err.unwrap().to_degrees() - 15.0).abs() < 1e-9);
    assert!((turn.trans - 0.01).abs() < 1e-12);
    // The step went 15 degrees off the ground truth's: |R d - d| = 2 |d| sin(7.5 deg).
    let off = 2.0 * 0.01 * 7.5f64.to_radians().sin();
    assert!((turn.trans_err.unwrap() - off).abs() < 1e-12);
    let gap = &r.rows[69];
    assert!((gap.dt - (1.0 / 30.0 + 0.5)).abs() < 1e-9);
    assert!((gap.trans - 0.01).abs() < 1e-12 && gap.trans_err.unwrap() < 1e-12);
    // Every other step is 1 cm, straight, and exact.
    for x in r.rows.iter().filter(|x| ![39, 54, 69].contains(&x.index)) {
        assert!((x.trans - 0.01).abs() < 1e-12 && x.rot < 1e-12, "{x:?}");
        assert!(
            x.trans_err.unwrap() < 1e-12 && x.rot_err.unwrap() < 1e-12,
            "{x:?}"
        );
    }

    // Without ground truth there are no errors, and the flags are the same.
    let alone = increments(None, &est, &IncrementOptions::default()).unwrap();
    assert!(alone.trans_err.is_none() && alone.rows.iter().all(|x| x.trans_err.is_none()));
    assert_eq!((alone.jumps, alone.gaps), (2, 1));

    // Thresholds are configurable: 1 m and 20 degrees flag nothing but the gap.
    let loose = IncrementOptions {
        jump_trans: 1.0,
        jump_rot: 20f64.to_radians(),
        ..IncrementOptions::default()
    };
    let r = increments(Some(&gt), &est, &loose).unwrap();
    assert_eq!((r.jumps, r.gaps), (0, 1));

    let bad = IncrementOptions {
        gap_factor: f64::NAN,
        ..IncrementOptions::default()
    };
    assert!(increments(None, &est, &bad).is_err());
    assert!(increments(
        None,
        &Trajectory::from_poses(est.poses[..1].to_vec()),
        &loose
    )
    .is_err());
}

/// Writes `t` as a TUM file.
fn write_tum(dir: &std::path::Path, name: &str, t: &Trajectory) -> String {
    let path = dir.join(name);
    t.write_tum(&path).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn slam_eval_reports_the_flags_in_the_table_and_json() {
    let dir = common::scratch("eval-jumps");
    let (gt, est) = jumpy();
    let gt = write_tum(&dir, "gt.txt", &gt);
    let est = write_tum(&dir, "est.txt", &est);
    let slam = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_slam"))
            .args(args)
            .output()
            .unwrap()
    };

    let o = slam(&["eval", &gt, &est]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains("2 jumps") && out.contains("1 time gaps"),
        "{out}"
    );
    assert!(
        out.contains("Drift per distance (KITTI segments):")
            && out.contains("RPD (AGH Eq. 10): mean")
            && out.contains("Consecutive poses: 99 pairs"),
        "{out}"
    );
    let flag_lines: Vec<&str> = out
        .lines()
        .filter(|l| l.ends_with("  jump") || l.ends_with("  gap"))
        .collect();
    assert_eq!(flag_lines.len(), 3, "{out}");
    assert!(flag_lines[0].trim_start().starts_with("39 "), "{out}");
    assert!(flag_lines[2].trim_start().starts_with("69 "), "{out}");

    let o = slam(&[
        "eval",
        &gt,
        &est,
        "--json",
        "--jump-trans",
        "1",
        "--jump-rot",
        "20",
        "--gap-factor",
        "30",
        "--rpd-distance",
        "0.2,0.5",
        "--rpd-distance",
        "0.9",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let inc = &v["increments"];
    assert_eq!(
        (inc["jumps"].as_u64(), inc["gaps"].as_u64()),
        (Some(0), Some(0))
    );
    assert_eq!(inc["jump_trans_m"], 1.0);
    assert!((inc["jump_rot_deg"].as_f64().unwrap() - 20.0).abs() < 1e-9);
    assert_eq!(inc["flagged"].as_array().unwrap().len(), 0);
    let d: Vec<f64> = v["rpd"]["segments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["distance_m"].as_f64().unwrap())
        .collect();
    assert_eq!(d, vec![0.2, 0.5, 0.9]);

    let o = slam(&["eval", &gt, &est, "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let flagged: Vec<u64> = v["increments"]["flagged"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["index"].as_u64().unwrap())
        .collect();
    assert_eq!(flagged, vec![39, 54, 69]);
    assert_eq!(v["increments"]["flagged"][2]["gap"], true);

    let o = slam(&["eval", &gt, &est, "--rpd-distance=-1"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("RPD distances must be positive"), "{err}");
}

/// The `<polyline>`s of an SVG with their stroke colour and number of points.
fn polylines(svg: &str) -> Vec<(String, usize)> {
    let doc = roxmltree::Document::parse(svg).expect("the plot is well-formed XML");
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    root.descendants()
        .filter(|n| n.tag_name().name() == "polyline")
        .map(|n| {
            let stroke = n.attribute("stroke").unwrap_or("").to_ascii_uppercase();
            let points = n
                .attribute("points")
                .unwrap_or("")
                .split_whitespace()
                .count();
            (stroke, points)
        })
        .collect()
}

/// An estimate wandering off a curved ground truth, in the x-z plane (y nearly constant).
fn curve() -> (Trajectory, Trajectory) {
    let gt: Vec<StampedPose> = (0..300)
        .map(|k| {
            let t = k as f64 * 0.05;
            pose(
                t,
                Vector3::new(t.cos() * 2.0, 0.01 * t.sin(), t.sin()),
                0.1 * t,
            )
        })
        .collect();
    let est: Vec<StampedPose> = gt
        .iter()
        .step_by(2)
        .map(|p| {
            let t = p.stamp;
            let mut q = *p;
            q.pose.translation.vector += Vector3::new(0.02 * t, 0.0, 0.05 * (3.0 * t).sin());
            q
        })
        .collect();
    (Trajectory::from_poses(gt), Trajectory::from_poses(est))
}

#[test]
fn the_plot_is_an_svg_with_both_trajectories_and_the_error() {
    let (gt, est) = curve();
    let a = ate(&gt, &est, &AteOptions::default()).unwrap();
    let (svg, view) = plot_svg(&gt, &est, &a).unwrap();
    assert_eq!(view.axes, (0, 2), "x-z are the axes of largest extent");
    assert_eq!(
        (view.gt_points, view.est_points, view.error_points),
        (299, 150, 150)
    );
    let lines = polylines(&svg);
    for (colour, n) in [(GT_COLOUR, 299), (EST_COLOUR, 150), (ERROR_COLOUR, 150)] {
        assert!(
            lines.iter().any(|(c, k)| c == colour && *k == n),
            "no {colour} polyline of {n} points in {lines:?}"
        );
    }
    assert!(svg.contains("Top view: x-z") && svg.contains("ATE over time"));
    assert!(svg.contains("z [m]") && svg.contains("ground truth"));

    // Through the command line, and an unwritable target named in the error.
    let dir = common::scratch("eval-plot");
    let g = write_tum(&dir, "gt.txt", &gt);
    let e = write_tum(&dir, "est.txt", &est);
    let out = dir.join("plot.svg");
    let o = Command::new(env!("CARGO_BIN_EXE_slam"))
        .args(["eval", &g, &e, "--plot", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("top view x-z"));
    let written = std::fs::read_to_string(&out).unwrap();
    let lines = polylines(&written);
    assert!(lines.iter().any(|(c, k)| c == GT_COLOUR && *k == 299));
    assert!(lines.iter().any(|(c, k)| c == EST_COLOUR && *k == 150));

    // A missing folder is created, as for every output of every command.
    let nested = dir.join("no-such-folder").join("plot.svg");
    let o = Command::new(env!("CARGO_BIN_EXE_slam"))
        .args(["eval", &g, &e, "--plot", nested.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(nested.is_file());
    // A folder that cannot be made (under a file) is an error naming it.
    let bad = out.join("plot.svg");
    let o = Command::new(env!("CARGO_BIN_EXE_slam"))
        .args(["eval", &g, &e, "--plot", bad.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("{}: --plot: is not a folder", out.display())),
        "{err}"
    );
}

#[test]
fn the_plot_of_a_still_trajectory_does_not_fail() {
    let gt = Trajectory::from_poses(
        (0..10)
            .map(|k| pose(k as f64, Vector3::new(1.0, 2.0, 3.0), 0.0))
            .collect(),
    );
    let a = ate(&gt, &gt, &AteOptions::default()).unwrap();
    let (svg, view) = plot_svg(&gt, &gt, &a).unwrap();
    assert_eq!(view.axes, (0, 1));
    assert!(!polylines(&svg).is_empty());
}
