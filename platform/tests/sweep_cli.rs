//! `slam sweep` end to end, sized small (160x90, 40 frames, 2 seeds): the feature-cap axis and
//! its limit, the cells table (cells.csv, cells.md, ate_vs_features.svg), `--mono` evaluated in
//! Sim(3) exactly as `slam run --mono` evaluates the same frames, and the study camera's
//! intrinsics in `slam synth`'s camera.txt.

mod common;

use std::collections::HashMap;
use std::path::Path;

use common::{scratch, slam};

/// The rows of a CSV file as maps from its header's names.
fn csv(path: &Path) -> Vec<HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            assert_eq!(v.len(), header.len(), "{}: {l}", path.display());
            header
                .iter()
                .cloned()
                .zip(v.into_iter().map(String::from))
                .collect()
        })
        .collect()
}

/// Runs `slam args`, panicking with its stderr when it fails.
fn ok(args: &[&str]) -> String {
    let o = slam(args);
    assert!(
        o.status.success(),
        "slam {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn mono_sweep_writes_one_cell_per_preset_size_and_cap() {
    let dir = scratch("sweep-cells");
    let out = dir.join("sweep");
    let out_s = out.display().to_string();
    ok(&[
        "sweep",
        "--presets",
        "room-static,room-dynamic",
        "--sizes",
        "160x90",
        "--seeds",
        "1-2",
        "--frames",
        "40",
        "--max-features",
        "100,1000",
        "--mono",
        "--camera",
        "study",
        "--jobs",
        "1",
        "--out",
        &out_s,
    ]);
    let cases = csv(&out.join("cases.csv"));
    assert_eq!(cases.len(), 2 * 2 * 2, "presets x caps x seeds");
    for c in &cases {
        assert_eq!(c["alignment"], "sim3", "--mono evaluates in Sim(3)");
        // The study camera at 160 px: 160 * 11.9 / 23.76.
        assert_eq!(c["fx"], "80.1347");
        assert_eq!(c["fy"], "80.1347");
        assert_eq!(c["scale"].is_empty(), c["ate_rmse_m"].is_empty());
    }
    let cells = csv(&out.join("cells.csv"));
    let keys: Vec<(&str, &str, &str)> = cells
        .iter()
        .map(|c| {
            (
                c["preset"].as_str(),
                c["scene"].as_str(),
                c["max_features"].as_str(),
            )
        })
        .collect();
    assert_eq!(
        keys,
        [
            ("room-static", "static", "100"),
            ("room-static", "static", "1000"),
            ("room-dynamic", "dynamic", "100"),
            ("room-dynamic", "dynamic", "1000"),
        ]
    );
    for cell in &cells {
        assert_eq!(
            (cell["width"].as_str(), cell["height"].as_str()),
            ("160", "90")
        );
        assert_eq!(cell["alignment"], "sim3");
        assert_eq!(cell["seeds"], "2");
        assert_eq!(cell["frames"], "80");
        // The cell is its cases': ATE mean, min and max, and the frames posed.
        let mine: Vec<&HashMap<String, String>> = cases
            .iter()
            .filter(|c| c["preset"] == cell["preset"] && c["max_features"] == cell["max_features"])
            .collect();
        assert_eq!(mine.len(), 2);
        let ates: Vec<f64> = mine
            .iter()
            .filter(|c| !c["ate_rmse_m"].is_empty())
            .map(|c| c["ate_rmse_m"].parse().unwrap())
            .collect();
        assert_eq!(cell["seeds_with_ate"], ates.len().to_string());
        let posed: usize = mine
            .iter()
            .map(|c| c["posed"].parse::<usize>().unwrap())
            .sum();
        assert_eq!(cell["posed"], posed.to_string());
        let never = mine.iter().filter(|c| c["posed"] == "0").count();
        assert_eq!(cell["never_posed"], never.to_string());
        if ates.is_empty() {
            // A cell whose seeds never initialised: no ATE, not a zero.
            for k in ["ate_mean_m", "ate_std_m", "ate_min_m", "ate_max_m"] {
                assert_eq!(cell[k], "", "{k} of {cell:?}");
            }
        } else {
            let mean = ates.iter().sum::<f64>() / ates.len() as f64;
            let value = |k: &str| cell[k].parse::<f64>().unwrap();
            assert!((value("ate_mean_m") - mean).abs() < 2e-6, "{cell:?}");
            let min = ates.iter().copied().fold(f64::INFINITY, f64::min);
            let max = ates.iter().copied().fold(0.0, f64::max);
            assert!((value("ate_min_m") - min).abs() < 2e-6);
            assert!((value("ate_max_m") - max).abs() < 2e-6);
            assert_eq!(cell["ate_std_m"].is_empty(), ates.len() < 2);
        }
    }
    let md = std::fs::read_to_string(out.join("cells.md")).unwrap();
    let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| room-")).collect();
    assert_eq!(rows.len(), 4, "{md}");
    assert!(md.starts_with(
        "| preset | scene | size | fx | features | ATE | seeds with ATE | ATE mean | std | min | max | frames posed |"
    ));
    assert!(rows
        .iter()
        .all(|r| r.contains("| 160x90 | 80.1 |") && r.contains("| Sim(3) |")));
    let svg = std::fs::read_to_string(out.join("ate_vs_features.svg")).unwrap();
    assert!(svg.starts_with("<svg"));
    assert!(svg.contains("room-static (static) 160x90"));
    assert!(svg.contains("room-dynamic (dynamic) 160x90"));
    assert!(svg.contains("ATE (Sim(3)) against the feature cap"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mono_sweep_case_is_slam_run_mono_on_the_same_frames() {
    // room-dynamic seed 2 at 160x90 initialises within 40 frames.
    let dir = scratch("sweep-vs-run");
    let seq = dir.join("seq");
    let seq_s = seq.display().to_string();
    ok(&[
        "synth",
        "--preset",
        "room-dynamic",
        "--seed",
        "2",
        "--width",
        "160",
        "--height",
        "90",
        "--frames",
        "40",
        "--camera",
        "study",
        "--out",
        &seq_s,
    ]);
    let run_out = dir.join("run");
    let run_s = run_out.display().to_string();
    let report = ok(&[
        "run",
        "--dataset",
        &seq_s,
        "--mono",
        "--backend",
        "off",
        "--json",
        "--out",
        &run_s,
    ]);
    let report: serde_json::Value = serde_json::from_str(&report).unwrap();
    let run_rmse = report["ate_m"]["rmse"]
        .as_f64()
        .expect("slam run --mono has an ATE");
    let sweep_out = dir.join("sweep");
    let sweep_s = sweep_out.display().to_string();
    ok(&[
        "sweep",
        "--presets",
        "room-dynamic",
        "--sizes",
        "160x90",
        "--seeds",
        "2",
        "--frames",
        "40",
        "--mono",
        "--camera",
        "study",
        "--backend",
        "off",
        "--jobs",
        "1",
        "--out",
        &sweep_s,
    ]);
    let case = &csv(&sweep_out.join("cases.csv"))[0];
    let sweep_rmse: f64 = case["ate_rmse_m"].parse().unwrap();
    assert_eq!(case["posed"], report["with_pose"].to_string());
    assert!(
        (sweep_rmse - run_rmse).abs() < 1e-6,
        "sweep {sweep_rmse} m, slam run --mono {run_rmse} m"
    );
    // The same trajectory aligned in SE(3) is farther off: the sweep's figure is Sim(3)'s.
    let gt = seq.join("groundtruth.txt").display().to_string();
    let est = run_out.join("trajectory.txt").display().to_string();
    let se3: serde_json::Value = serde_json::from_str(&ok(&["eval", &gt, &est, "--json"])).unwrap();
    let se3_rmse = se3["ate"]["m"]["rmse"].as_f64().unwrap();
    let sim3: serde_json::Value =
        serde_json::from_str(&ok(&["eval", &gt, &est, "--scale", "--json"])).unwrap();
    assert!((sim3["ate"]["m"]["rmse"].as_f64().unwrap() - sweep_rmse).abs() < 1e-6);
    assert!(
        se3_rmse > 1.2 * sweep_rmse,
        "SE(3) {se3_rmse} m against Sim(3) {sweep_rmse} m"
    );
    let scale: f64 = case["scale"].parse().unwrap();
    assert!((scale - sim3["ate"]["scale"].as_f64().unwrap()).abs() < 1e-5);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_feature_cap_above_the_host_capacity_is_refused() {
    let dir = scratch("sweep-cap");
    let out = dir.join("never");
    let out_s = out.display().to_string();
    let o = slam(&[
        "sweep",
        "--presets",
        "room-static",
        "--sizes",
        "160x90",
        "--seeds",
        "1",
        "--frames",
        "10",
        "--max-features",
        "100,1001",
        "--out",
        &out_s,
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--max-features") && err.contains("1001") && err.contains("at most 1000"),
        "{err}"
    );
    assert!(!out.exists(), "nothing is run or written");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_study_camera_renders_the_study_focal_lengths() {
    let dir = scratch("sweep-camera");
    for (w, h, fx) in [("512", "288", 256.4), ("256", "144", 128.2)] {
        let out = dir.join(w);
        let out_s = out.display().to_string();
        ok(&[
            "synth",
            "--preset",
            "room-static",
            "--camera",
            "study",
            "--width",
            w,
            "--height",
            h,
            "--frames",
            "2",
            "--out",
            &out_s,
        ]);
        let text = std::fs::read_to_string(out.join("camera.txt")).unwrap();
        let value = |k: &str| -> f64 {
            text.lines()
                .find_map(|l| l.strip_prefix(&format!("{k} ")))
                .unwrap_or_else(|| panic!("no {k} in {text}"))
                .parse()
                .unwrap()
        };
        let width: f64 = w.parse().unwrap();
        assert!((value("fx") - width * 11.9 / 23.76).abs() < 1e-9, "{text}");
        assert!((value("fx") - fx).abs() < 0.05, "{text}");
        assert!(
            (value("fy") - value("fx")).abs() < 1e-9,
            "square pixels: {text}"
        );
    }
    // The presets' own camera at 512x288 is another one (fx 420, fy 315).
    let out = dir.join("scene");
    let out_s = out.display().to_string();
    ok(&[
        "synth",
        "--preset",
        "room-static",
        "--width",
        "512",
        "--height",
        "288",
        "--frames",
        "2",
        "--out",
        &out_s,
    ]);
    let text = std::fs::read_to_string(out.join("camera.txt")).unwrap();
    assert!(text.contains("\nfx 420\n"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}
