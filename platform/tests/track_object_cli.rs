//! `slam track-object` on small OTB-style folders it makes (PNG frames of a textured square
//! moving on a known path, the true boxes in groundtruth_rect.txt), on bad input of every kind
//! the issue lists, and on the real TinyTLP CarChase2 frames when they are present.

mod common;

use std::path::Path;

const W: u32 = 160;
const H: u32 = 120;

/// The square's box in frame `k` (0-based): 48 px, moving right and down.
fn truth(k: usize) -> (f32, f32, f32, f32) {
    (30.0 + 2.0 * k as f32, 25.0 + 1.0 * k as f32, 48.0, 48.0)
}

/// A frame: flat background, the square textured with 8 px cells of pseudo-random grey.
fn frame(k: usize, w: u32, h: u32) -> Vec<u8> {
    let (bx, by, bw, bh) = truth(k);
    let mut img = vec![120u8; (w * h) as usize];
    for y in 0..h as usize {
        for x in 0..w as usize {
            let (u, v) = (x as f32 - bx, y as f32 - by);
            if u >= 0.0 && v >= 0.0 && u < bw && v < bh {
                let (i, j) = ((u / 8.0) as u32, (v / 8.0) as u32);
                let mut s = i.wrapping_mul(73_856_093) ^ j.wrapping_mul(19_349_663);
                s ^= s >> 13;
                s = s.wrapping_mul(0x5bd1_e995);
                s ^= s >> 15;
                img[y * w as usize + x] = 20 + (s % 215) as u8;
            }
        }
    }
    img
}

/// An OTB folder of `frames` frames (numbers listed in `skip` left out) with its ground truth.
fn otb_folder(dir: &Path, frames: usize, skip: &[usize]) {
    otb_folder_gone(dir, frames, skip, &[]);
}

/// [`otb_folder`] where the frames listed in `gone` show the background only.
fn otb_folder_gone(dir: &Path, frames: usize, skip: &[usize], gone: &[usize]) {
    std::fs::create_dir_all(dir.join("img")).unwrap();
    let mut gt = String::new();
    for k in 0..frames {
        let (x, y, w, h) = truth(k);
        gt.push_str(&format!("{x},{y},{w},{h}\n"));
        if skip.contains(&k) {
            continue;
        }
        common::write_png(
            &dir.join(format!("img/{:04}.png", k + 1)),
            W,
            H,
            png::ColorType::Grayscale,
            png::BitDepth::Eight,
            &if gone.contains(&k) {
                vec![120u8; (W * H) as usize]
            } else {
                frame(k, W, H)
            },
        );
    }
    std::fs::write(dir.join("groundtruth_rect.txt"), gt).unwrap();
}

fn run(args: &[&str]) -> (bool, String, String) {
    let o = common::slam(args);
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).to_string(),
        common::stderr(&o),
    )
}

#[test]
fn tracks_the_square_and_writes_one_row_a_frame() {
    let dir = common::scratch("track-object-ok");
    let seq = dir.join("seq");
    otb_folder(&seq, 30, &[]);
    let out = dir.join("boxes.txt");
    let (ok, stdout, err) = run(&[
        "track-object",
        seq.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["frames"], 30);
    assert_eq!(v["lost_frames"], 0);
    assert_eq!(v["redetections"], 0);
    assert_eq!(v["metrics"]["precision_20px"], 1.0);
    assert!(v["metrics"]["success_auc"].as_f64().unwrap() > 0.85, "{v}");
    assert!(v["ms_per_frame"]["median"].as_f64().unwrap() > 0.0);
    let rows = std::fs::read_to_string(&out).unwrap();
    assert_eq!(rows.lines().count(), 30);
    // The last row against the truth, within a pixel.
    let last: Vec<f32> = rows
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|f| f.parse().unwrap())
        .collect();
    let (x, y, w, _) = truth(29);
    assert!(
        (last[0] - x).abs() < 1.5 && (last[1] - y).abs() < 1.5,
        "{last:?}"
    );
    assert!((last[2] - w).abs() < 1.5, "{last:?}");
    // --init-box overrides the ground truth's first row; the table form.
    let (ok, stdout, err) = run(&[
        "track-object",
        seq.to_str().unwrap(),
        "--init-box",
        "30,25,48,48",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(stdout.contains("precision@20px   1.000"), "{stdout}");
}

#[test]
fn bad_boxes_are_refused_with_the_file_named() {
    let dir = common::scratch("track-object-boxes");
    let seq = dir.join("seq");
    otb_folder(&seq, 5, &[]);
    let out = dir.join("boxes.txt");
    for (b, what) in [
        ("30,25,0,0", "empty"),
        ("30,25,2,2", "smaller than 4x4"),
        ("500,400,40,40", "wholly outside the image"),
        ("-100,25,40,40", "wholly outside the image"),
        ("158,118,40,40", "less than 4x4 pixels of it inside"),
        ("30,25,x,48", "expected x,y,w,h"),
    ] {
        let (ok, _, err) = run(&[
            "track-object",
            seq.to_str().unwrap(),
            &format!("--init-box={b}"),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(!ok, "{b} accepted");
        assert!(err.contains(what), "{b}: {err}");
        if !b.contains('x') {
            assert!(err.contains("0001.png"), "{b}: {err}");
        }
    }
    // Partly outside: clipped and tracked.
    let (ok, _, err) = run(&[
        "track-object",
        seq.to_str().unwrap(),
        "--init-box=-10,25,88,48",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
}

#[test]
fn bad_frames_and_groundtruth_lines() {
    let dir = common::scratch("track-object-frames");
    let out = dir.join("boxes.txt");
    // A frame of another size: the error names it and the size expected.
    let seq = dir.join("size");
    otb_folder(&seq, 6, &[]);
    common::write_png(
        &seq.join("img/0004.png"),
        100,
        80,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        &frame(3, 100, 80),
    );
    let (ok, _, err) = run(&[
        "track-object",
        seq.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(
        err.contains("0004.png") && err.contains("100x80, expected 160x120"),
        "{err}"
    );
    // A missing frame: a warning, the frame written as lost, tracking resumed by re-detection.
    let seq = dir.join("gap");
    otb_folder(&seq, 12, &[5]);
    let (ok, stdout, err) = run(&[
        "track-object",
        seq.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(ok, "{err}");
    assert!(err.contains("frame 6 is missing"), "{err}");
    let rows: Vec<String> = std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    assert_eq!(rows.len(), 12);
    assert_eq!(rows[5], "0,0,0,0");
    assert_ne!(rows[4], "0,0,0,0");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(v["lost_frames"].as_u64().unwrap() >= 1);
    // A malformed ground-truth line: file and line named.
    let seq = dir.join("gt");
    otb_folder(&seq, 4, &[]);
    std::fs::write(
        seq.join("groundtruth_rect.txt"),
        "30,25,48,48\n32,26,48,48\n34;27;48;48\n36,28,48,48\n",
    )
    .unwrap();
    let (ok, _, err) = run(&[
        "track-object",
        seq.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(
        err.contains("groundtruth_rect.txt:3: expected 4 numbers"),
        "{err}"
    );
    // No img/ at all.
    let (ok, _, err) = run(&[
        "track-object",
        dir.join("nothing").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!ok);
    assert!(err.contains("img"), "{err}");
}

/// The object leaves the view for three frames: lost there (written as 0,0,0,0), then found
/// again by the template re-detector, or by a box list (`--boxes`) from an external detector.
#[test]
fn loss_and_redetection_by_template_and_by_box_list() {
    let dir = common::scratch("track-object-redetect");
    let seq = dir.join("seq");
    otb_folder_gone(&seq, 20, &[], &[8, 9, 10]);
    let out = dir.join("boxes.txt");
    let boxes = dir.join("detector.txt");
    let mut list = String::new();
    for k in 0..20 {
        let (x, y, w, h) = truth(k);
        if k >= 11 {
            list.push_str(&format!("{x} {y} {w} {h}\n"));
        } else {
            list.push_str("NaN NaN NaN NaN\n");
        }
    }
    std::fs::write(&boxes, list).unwrap();
    for with_list in [false, true] {
        let mut args = vec![
            "track-object",
            seq.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--json",
        ];
        if with_list {
            args.extend(["--boxes", boxes.to_str().unwrap()]);
        }
        let (ok, stdout, err) = run(&args);
        assert!(ok, "{err}");
        let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(v["redetections"], 1, "list {with_list}: {v}");
        let rows: Vec<String> = std::fs::read_to_string(&out)
            .unwrap()
            .lines()
            .map(String::from)
            .collect();
        for (k, row) in rows.iter().enumerate().take(11).skip(8) {
            assert_eq!(row, "0,0,0,0", "list {with_list}: frame {k}");
        }
        let last: Vec<f32> = rows[19].split(',').map(|f| f.parse().unwrap()).collect();
        let (x, y, _, _) = truth(19);
        assert!(
            (last[0] - x).abs() < 2.0 && (last[1] - y).abs() < 2.0,
            "list {with_list}: {last:?}"
        );
    }
}

/// `slam synth --preset block` (40 frames), tracked with the camera and depth: the box, the
/// corners' rows, and the pose (relative to the first frame) against block_poses.txt. Every
/// pose must be trusted and within 5 mm and 1 degree: before the depth-edge test of
/// `object::pose::corner_depth`, four of the fifty frame-1 corners took the background's
/// depth on the block's silhouette and bent the pose to 0.54 cm and 1.8 degrees by frame 10,
/// 2.0 cm and 4.8 degrees by frame 40 (6.8 cm and 13.7 degrees by frame 88).
#[test]
fn block_preset_pose_from_depth() {
    let dir = common::scratch("track-object-block");
    let seq = dir.join("block");
    let o = common::slam(&[
        "synth",
        "--preset",
        "block",
        "--frames",
        "40",
        "--out",
        seq.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    for f in [
        "groundtruth_rect.txt",
        "block_poses.txt",
        "vertices.txt",
        "camera.txt",
        "occluder_rect.txt",
        "img/00040.png",
        "depth/00040.png",
    ] {
        assert!(seq.join(f).is_file(), "{f}");
    }
    let out = dir.join("boxes.txt");
    let poses = dir.join("poses.txt");
    let corners = dir.join("corners.txt");
    let (ok, stdout, err) = run(&[
        "track-object",
        seq.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--camera",
        "525,525,319.5,239.5",
        "--poses-out",
        poses.to_str().unwrap(),
        "--corners-out",
        corners.to_str().unwrap(),
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["metrics"]["precision_20px"], 1.0, "{v}");
    assert_eq!(v["pose"]["frames"], 40, "{v}");
    assert_eq!(v["pose"]["trusted"], 40, "{v}");
    assert!(v["pose"]["median_inliers"].as_u64().unwrap() >= 20, "{v}");
    let parse = |p: &Path| -> Vec<Vec<f64>> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| l.split_whitespace().map_while(|f| f.parse().ok()).collect())
            .collect()
    };
    let iso = |r: &[f64]| {
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(r[1], r[2], r[3]),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                r[7], r[4], r[5], r[6],
            )),
        )
    };
    let truth = parse(&seq.join("block_poses.txt"));
    let est = parse(&poses);
    assert_eq!(est.len(), 40);
    // Rows: frame tx ty tz qx qy qz qw inliers points rms_px sigma_cm sigma_deg trust.
    let text = std::fs::read_to_string(&poses).unwrap();
    for l in text.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<&str> = l.split_whitespace().collect();
        assert_eq!(f.len(), 14, "{l}");
        assert_eq!(f[13], "trusted", "{l}");
    }
    let t1 = iso(&truth[0]);
    for r in &est {
        let k = r[0] as usize - 1;
        // The estimate maps first-frame camera points into camera k: T_k T_1^-1.
        let want = iso(&truth[k]) * t1.inverse();
        let got = iso(r);
        let centre = t1.translation.vector;
        let d = (got.transform_point(&centre.into()) - want.transform_point(&centre.into())).norm();
        let angle = (got.rotation * want.rotation.inverse())
            .angle()
            .to_degrees();
        assert!(
            d < 0.005 && angle < 1.0,
            "frame {}: {d} m, {angle} deg",
            k + 1
        );
    }
    // Corner rows: frame id x y, frames from 1.
    let rows = parse(&corners);
    assert!(rows.iter().filter(|r| r[0] == 1.0).count() >= 20);
    assert!(rows.iter().any(|r| r[0] == 40.0));
}

/// The real TinyTLP CarChase2 frames (the first 60 here, to keep a debug run short).
#[test]
fn real_carchase2_first_frames() {
    let Some(seq) = common::shared("tinytlp_carchase2") else {
        return;
    };
    let dir = common::scratch("track-object-real");
    let out = dir.join("boxes.txt");
    let (ok, stdout, err) = run(&[
        "track-object",
        seq.to_str().unwrap(),
        "--frames",
        "60",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["frames"], 60);
    assert!(
        v["metrics"]["precision_20px"].as_f64().unwrap() >= 0.95,
        "{v}"
    );
    assert!(v["metrics"]["success_auc"].as_f64().unwrap() >= 0.8, "{v}");
}

/// The study's matching accuracy on `slam synth --preset block` (40 frames), against the exact
/// ground truth: each frame-1 corner's point of the block (the ray through it, cast onto the
/// block in its frame-1 pose) projected with the block's pose of frame k must be within 1 px
/// of where the tracker has that corner, for 99% of the (1, k) pairs; re-purification to the
/// response's maximum is measurably worse (its point moves against the texture).
#[test]
fn block_corners_stay_on_their_surface_points() {
    let dir = common::scratch("track-object-block-accuracy");
    let seq = dir.join("block");
    let o = common::slam(&[
        "synth",
        "--preset",
        "block",
        "--frames",
        "40",
        "--out",
        seq.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let text = std::fs::read_to_string(seq.join("block_poses.txt")).unwrap();
    let poses: Vec<nalgebra::Isometry3<f64>> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let r: Vec<f64> = l.split_whitespace().map(|f| f.parse().unwrap()).collect();
            nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::new(r[1], r[2], r[3]),
                nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    r[7], r[4], r[5], r[6],
                )),
            )
        })
        .collect();
    let half = [0.12, 0.09, 0.06];
    let (f, c) = (525.0, [319.5, 239.5]);
    // Block point seen at pixel (u, v) with camera_from_block `t`.
    let cast = |t: &nalgebra::Isometry3<f64>, u: f64, v: f64| -> Option<nalgebra::Point3<f64>> {
        let inv = t.inverse();
        let o = inv.translation.vector;
        let d = inv.rotation * nalgebra::Vector3::new((u - c[0]) / f, (v - c[1]) / f, 1.0);
        let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
        for k in 0..3 {
            let (a, b) = ((-half[k] - o[k]) / d[k], (half[k] - o[k]) / d[k]);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
        (t0 <= t1 && t0 > 0.0).then(|| (o + d * t0).into())
    };
    let accuracy = |refine: &str| -> (usize, usize, f64) {
        let corners = dir.join(format!("corners-{refine}.txt"));
        let (ok, _, err) = run(&[
            "track-object",
            seq.to_str().unwrap(),
            "--out",
            dir.join("boxes.txt").to_str().unwrap(),
            "--refine",
            refine,
            "--corners-out",
            corners.to_str().unwrap(),
        ]);
        assert!(ok, "{err}");
        let rows: Vec<(usize, u32, f64, f64)> = std::fs::read_to_string(&corners)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| {
                let r: Vec<&str> = l.split_whitespace().collect();
                (
                    r[0].parse().unwrap(),
                    r[1].parse().unwrap(),
                    r[2].parse().unwrap(),
                    r[3].parse().unwrap(),
                )
            })
            .collect();
        let first: std::collections::HashMap<u32, nalgebra::Point3<f64>> = rows
            .iter()
            .filter(|r| r.0 == 1)
            .filter_map(|r| cast(&poses[0], r.2, r.3).map(|p| (r.1, p)))
            .collect();
        assert!(
            first.len() >= 30,
            "{} frame-1 corners on the block",
            first.len()
        );
        let mut errs = Vec::new();
        for &(k, id, x, y) in rows.iter().filter(|r| r.0 > 1) {
            let Some(p) = first.get(&id) else { continue };
            let q = poses[k - 1] * p;
            let (u, v) = (f * q.x / q.z + c[0], f * q.y / q.z + c[1]);
            // Visible: the ray through the truth meets the block at the same point.
            if cast(&poses[k - 1], u, v)
                .is_none_or(|h| (h - poses[k - 1].inverse() * q).norm() > 1e-3)
            {
                continue;
            }
            errs.push(((x - u).powi(2) + (y - v).powi(2)).sqrt());
        }
        let right = errs.iter().filter(|&&e| e <= 1.0).count();
        errs.sort_by(f64::total_cmp);
        (right, errs.len(), errs[errs.len() / 2])
    };
    let (right, total, median) = accuracy("junction");
    assert!(total >= 30 * 30, "{total} pairs");
    assert!(right * 100 >= total * 99, "{right} of {total} within 1 px");
    assert!(median < 0.3, "median {median} px");
    let (r2, t2, m2) = accuracy("response");
    assert!(
        m2 > 2.0 * median,
        "response maximum: median {m2} px against {median}"
    );
    assert!(
        r2 * total < right * t2 + t2 * total / 100,
        "{r2} of {t2} against {right} of {total}"
    );
}
