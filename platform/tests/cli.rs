//! The `slam` binary: `slam eval` and `slam info`, their outputs and their errors.

mod common;

use std::path::Path;
use std::process::{Command, Output};

fn slam(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_slam"))
        .args(args)
        .output()
        .expect("run slam")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).to_string(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

fn write(dir: &Path, name: &str, body: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p.to_str().unwrap().to_string()
}

/// A planar wave of `n` poses, positions multiplied by `scale`.
fn line_trajectory(n: usize, scale: f64) -> String {
    (0..n)
        .map(|i| {
            let t = i as f64;
            let (x, y) = (scale * t * 0.1, scale * (t * 0.3).sin());
            format!("{:.6} {x} {y} 0 0 0 0 1\n", t * 0.1)
        })
        .collect()
}

#[test]
fn eval_prints_a_table_and_json() {
    let dir = common::scratch("cli-eval");
    let gt = write(&dir, "gt.txt", &line_trajectory(50, 1.0));
    let est = write(&dir, "est.txt", &line_trajectory(50, 0.5));
    let o = slam(&["eval", &gt, &gt]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        out.contains("ATE [m]") && out.contains("RPE rot [deg]"),
        "{out}"
    );
    assert!(out.contains("50 pairs"), "{out}");

    let o = slam(&["eval", &gt, &est, "--scale", "--json", "--delta", "2"]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["ate"]["alignment"], "sim3");
    assert_eq!(v["ate"]["pairs"], 50);
    assert!(v["ate"]["m"]["rmse"].as_f64().unwrap() < 1e-9);
    assert!((v["ate"]["scale"].as_f64().unwrap() - 2.0).abs() < 1e-9);
    assert!(v["rpe"]["trans_m"]["rmse"].as_f64().unwrap() < 1e-9);
    assert_eq!(v["rpe"]["delta"], 2.0);
    assert_eq!(v["rpe"]["delta_unit"], "frames");

    let o = slam(&[
        "eval",
        &gt,
        &est,
        "--delta",
        "0.5",
        "--delta-unit",
        "seconds",
        "--max-diff",
        "0.01",
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
}

#[test]
fn eval_errors_name_the_file_and_line() {
    let dir = common::scratch("cli-eval-errors");
    let gt = write(&dir, "gt.txt", &line_trajectory(10, 1.0));
    let bad = write(
        &dir,
        "bad.txt",
        "# header\n1.0 0 0 0 0 0 0 1\n2.0 0 0 zero 0 0 0 1\n",
    );
    let o = slam(&["eval", &gt, &bad]);
    let (_, err) = text(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("bad.txt:3: expected a number in field 4"),
        "{err}"
    );

    let o = slam(&["eval", &gt, &dir.join("missing.txt").to_string_lossy()]);
    let (_, err) = text(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("missing.txt") && err.starts_with("error:"),
        "{err}"
    );

    let other = write(&dir, "other.txt", "100 0 0 0 0 0 0 1\n101 0 0 0 0 0 0 1\n");
    let (_, err) = text(&slam(&["eval", &gt, &other]));
    assert!(err.contains("only 0 matching timestamp pairs"), "{err}");
}

#[test]
fn info_reads_real_folders_positional_or_with_dataset() {
    let Some(dir) = common::shared("tum_fr1_xyz_text") else {
        return;
    };
    let d = dir.to_str().unwrap();
    // The images are not shipped: `slam info` checks the frames as `slam run` reads them, and
    // stops at the first; `--lists-only` summarises the lists.
    let o = slam(&["info", d]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "error: {}: not found, expected the image of this frame (frame 0, t = \
             1305031102.175304, listed at rgb.txt:4)",
            dir.join("rgb/1305031102.175304.png").display()
        )),
        "{err}"
    );
    let o = slam(&["info", d, "--lists-only"]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        out.contains("frames            798 (792 with depth)"),
        "{out}"
    );
    assert!(out.contains("3000 poses"), "{out}");
    assert!(err.contains("rgb.txt:3: header line without `#`"), "{err}");

    let o = slam(&["info", "--dataset", d, "--json", "--lists-only"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["frames"], 798);
    assert_eq!(v["frames_with_gt"], 796);
    assert!((v["rate_hz"].as_f64().unwrap() - 29.99).abs() < 0.01);
    assert!((v["gt_coverage"].as_f64().unwrap() - 1.0).abs() < 1e-12);

    let o = slam(&["info", "--tum", d, "--camera", "fr3", "--lists-only"]);
    let (out, _) = text(&o);
    assert!(
        out.contains("fx 535.4") && out.contains("--camera fr3"),
        "{out}"
    );

    if let Some(k) = common::shared("kitti07") {
        let o = slam(&["info", k.to_str().unwrap()]);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{err}");
        assert!(
            out.contains("KITTI odometry") && out.contains("frames            80 "),
            "{out}"
        );
    }
    if let Some(s) = common::shared("7scenes_redkitchen") {
        let o = slam(&["info", "--dataset", s.to_str().unwrap()]);
        let (out, _) = text(&o);
        assert!(
            out.contains("7-Scenes") && out.contains("30.000 frames/s"),
            "{out}"
        );
    }
}

#[test]
fn info_errors_are_clear() {
    let dir = common::scratch("cli-info");
    let (_, err) = text(&slam(&["info", dir.to_str().unwrap()]));
    assert!(err.contains("no dataset found: expected rgb.txt"), "{err}");
    let (_, err) = text(&slam(&["info"]));
    assert!(err.contains("no dataset folder given"), "{err}");
    write(&dir, "rgb.txt", "1.0 rgb/a.png\n2.0 rgb/b.png\n");
    let (_, err) = text(&slam(&["info", dir.to_str().unwrap(), "--camera", "fr9"]));
    assert!(err.contains("neither a camera preset"), "{err}");
}

#[test]
fn run_camera_wins_over_a_camera_txt_of_another_tool() {
    // A small synthetic TUM sequence (640x480, as the presets are) whose camera.txt is in
    // another tool's format, which the camera file parser does not read.
    let dir = common::scratch("cli-run-camera");
    let seq = dir.join("seq");
    let s = seq.to_str().unwrap();
    common::room_static(&seq, 3, None);
    write(&seq, "camera.txt", "fx=525 fy=525 cx=319.5 cy=239.5\n");

    let out = dir.join("out");
    let o = slam(&[
        "run",
        "--tum",
        s,
        "--camera",
        "ros-default",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (stdout, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        stdout.contains("frames            3 (3 with a pose"),
        "{stdout}"
    );
    assert!(
        err.contains("camera.txt: ignored with --camera ros-default"),
        "{err}"
    );
    let traj = platform::trajectory::Trajectory::read_tum(&out.join("trajectory.txt")).unwrap();
    assert_eq!(traj.len(), 3);

    // Without --camera, the folder's camera.txt is the camera: its parse error stays an error
    // naming the file and the line.
    let o = slam(&["run", "--tum", s, "--out", out.to_str().unwrap()]);
    let (_, err) = text(&o);
    assert!(!o.status.success());
    assert!(
        err.starts_with("error: ")
            && err.contains(&format!(
                "{}:1: expected `key value`, found `fx=525 fy=525 cx=319.5 cy=239.5`",
                seq.join("camera.txt").display()
            )),
        "{err}"
    );
}
