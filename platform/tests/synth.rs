//! `slam synth`: determinism, exact ground truth, the depth format, masks, and the round trip
//! through `slam info`, the TUM reader and `slam eval`. Small images and few frames keep it fast.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use nalgebra::{Point3, Vector3};
use platform::dataset::camera::Camera;
use platform::dataset::{Dataset, Layout};
use platform::image::load_depth;
use platform::trajectory::Trajectory;

fn slam(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_slam"))
        .args(args)
        .output()
        .expect("run slam")
}

fn ok(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "slam failed: {err}");
    String::from_utf8_lossy(&o.stdout).to_string()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A room with one box and every noise source switched off, seen from above the floor.
const EXACT_SCENE: &str = r#"
name = "exact"
[camera]
width = 64
height = 48
[depth]
noise_m = 0.0
noise_z2 = 0.0
disparity_step = 0.0
edge_hole_probability = 0.0
max_m = 10.0
[image]
noise = 0.0
[room]
size = [4.0, 3.0, 2.5]
[[boxes]]
center = [2.5, 1.5, 0.3]
size = [0.6, 0.6, 0.6]
material = "checker"
[trajectory]
kind = "handheld"
center = [1.0, 1.5, 1.4]
yaw_deg = 0
pitch_deg = -30
position_amplitude_m = [0.1, 0.1, 0.05]
rotation_amplitude_deg = [5, 5, 2]
"#;

fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn same_seed_gives_identical_bytes_whatever_the_threads() {
    let dir = common::scratch("synth-determinism");
    let run = |name: &str, seed: &str, threads: &str| {
        let out = dir.join(name);
        ok(&slam(&[
            "synth",
            "--preset",
            "room-dynamic",
            "--frames",
            "6",
            "--width",
            "80",
            "--height",
            "60",
            "--seed",
            seed,
            "--threads",
            threads,
            "--out",
            s(&out),
        ]));
        files(&out)
    };
    let a = run("a", "7", "1");
    let b = run("b", "7", "2");
    let c = run("c", "8", "2");
    assert_eq!(
        a.len(),
        3 * 6 + 6,
        "{:?}",
        a.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    assert!(a == b, "same seed, different bytes");
    let rgb = |v: &[(PathBuf, Vec<u8>)]| {
        v.iter()
            .filter(|(p, _)| p.starts_with("rgb"))
            .map(|(_, b)| b.clone())
            .collect::<Vec<_>>()
    };
    assert_ne!(rgb(&a), rgb(&c), "another seed should give other images");
}

/// Depth along the optical axis of the first hit of the ray `o + t d` (d with camera z = 1)
/// in the room and the axis-aligned box; and how close the ray comes to the box's silhouette.
fn analytic_depth(
    o: Vector3<f64>,
    d: Vector3<f64>,
    room: [f64; 3],
    bmin: [f64; 3],
    bmax: [f64; 3],
) -> (f64, f64) {
    let mut t_room = f64::INFINITY;
    for k in 0..3 {
        let bound = if d[k] > 0.0 { room[k] } else { 0.0 };
        let t = (bound - o[k]) / d[k];
        if t > 0.0 {
            t_room = t_room.min(t);
        }
    }
    let (mut tn, mut tf) = (f64::NEG_INFINITY, f64::INFINITY);
    for k in 0..3 {
        let (t1, t2) = ((bmin[k] - o[k]) / d[k], (bmax[k] - o[k]) / d[k]);
        tn = tn.max(t1.min(t2));
        tf = tf.min(t1.max(t2));
    }
    let margin = (tf - tn).abs();
    if tn > 0.0 && tn <= tf && tn < t_room {
        (tn, margin)
    } else {
        (t_room, margin)
    }
}

#[test]
fn depth_matches_the_analytic_scene_at_the_ground_truth_pose() {
    let dir = common::scratch("synth-exact");
    let scene = dir.join("exact.toml");
    std::fs::write(&scene, EXACT_SCENE).unwrap();
    let out = dir.join("seq");
    ok(&slam(&[
        "synth",
        "--scene",
        s(&scene),
        "--frames",
        "5",
        "--out",
        s(&out),
    ]));

    let camera = Camera::read(&out.join("camera.txt")).unwrap();
    assert_eq!((camera.width, camera.height), (64, 48));
    assert_eq!(camera.depth_factor, 5000.0);
    // fx = W f / W_sens with the default 2.953125 mm lens on a 3.6 x 2.7 mm film.
    assert!((camera.fx - 64.0 * 2.953125 / 3.6).abs() < 1e-9);
    assert!((camera.fy - 48.0 * 2.953125 / 2.7).abs() < 1e-9);
    let gt = Trajectory::read_tum(&out.join("groundtruth.txt")).unwrap();
    let dataset = Dataset::open(&out).unwrap();
    assert_eq!(gt.len(), 5);

    let (bmin, bmax) = ([2.2, 1.2, 0.0], [2.8, 1.8, 0.6]);
    let mut checked = 0;
    let mut on_box = 0;
    for (i, frame) in dataset.frames.iter().enumerate() {
        let pose = gt.poses[i].pose;
        assert!((gt.poses[i].stamp - frame.stamp).abs() < 1e-9);
        let raw = std::fs::read(frame.depth.as_ref().unwrap()).unwrap();
        assert!(raw.starts_with(b"\x89PNG"));
        let depth = load_depth(frame.depth.as_ref().unwrap(), 1.0, None).unwrap();
        let o = pose.translation.vector;
        for v in 0..camera.height {
            for u in 0..camera.width {
                let dc = Vector3::new(
                    (u as f64 - camera.cx) / camera.fx,
                    (v as f64 - camera.cy) / camera.fy,
                    1.0,
                );
                let dw = pose.rotation * dc;
                let (z, margin) = analytic_depth(o, dw, [4.0, 3.0, 2.5], bmin, bmax);
                if margin < 2e-3 {
                    continue; // grazing the box's silhouette: f32 and f64 may disagree
                }
                let raw = depth.get(u, v).unwrap() as f64; // raw units (factor 1)
                                                           // Quantisation to 1/5000 m, plus the 9-decimal ground truth and f32 rendering.
                assert!(
                    (raw - z * 5000.0).abs() <= 0.5 + 0.05 * z,
                    "frame {i} pixel ({u}, {v}): raw {raw}, analytic {} units",
                    z * 5000.0
                );
                checked += 1;
                let p = o + dw * z;
                if (p.z - 0.6).abs() < 1e-9 {
                    on_box += 1;
                }
            }
        }
    }
    assert!(checked > 5 * 64 * 48 * 9 / 10, "{checked}");
    assert!(on_box > 50, "the box top should be seen: {on_box}");

    // A known box corner projects where the rendered depth jumps from box to floor/room.
    let pose = gt.poses[0].pose;
    let corner = pose.inverse() * Point3::new(2.2, 1.5, 0.6); // middle of the near top edge
    let [u, v] = camera.project([corner.x, corner.y, corner.z]).unwrap();
    let depth = load_depth(dataset.frames[0].depth.as_ref().unwrap(), 5000.0, None).unwrap();
    let (u, v) = (u.round() as u32, v.round() as u32);
    let near = depth
        .get(u, v - 2)
        .unwrap()
        .min(depth.get(u, v + 2).unwrap());
    assert!(
        (near as f64 - corner.z).abs() < 0.1,
        "{near} vs {}",
        corner.z
    );
}

#[test]
fn mask_covers_the_moving_objects() {
    let dir = common::scratch("synth-mask");
    let scene = dir.join("person.toml");
    std::fs::write(
        &scene,
        r#"
[camera]
width = 80
height = 60
[room]
size = [6.0, 4.0, 2.7]
[[people]]
from = [3.0, 2.0]
to = [3.0, 2.0]
speed_mps = 0
[[fans]]
center = [1.5, 2.0, 2.3]
[trajectory]
center = [0.8, 2.0, 1.2]
yaw_deg = 0
pitch_deg = 0
position_amplitude_m = [0, 0, 0]
rotation_amplitude_deg = [0, 0, 0]
"#,
    )
    .unwrap();
    let out = dir.join("seq");
    ok(&slam(&[
        "synth",
        "--scene",
        s(&scene),
        "--frames",
        "3",
        "--out",
        s(&out),
    ]));
    let list = std::fs::read_to_string(out.join("mask.txt")).unwrap();
    let first = list.lines().find(|l| !l.starts_with('#')).unwrap();
    let mask = platform::image::load_gray(&out.join(first.split(' ').nth(1).unwrap())).unwrap();
    let depth = load_depth(
        &out.join(first.split(' ').nth(1).unwrap().replace("mask", "depth")),
        5000.0,
        None,
    )
    .unwrap();
    // The person stands 2.2 m ahead on the optical axis: the image centre shows them.
    assert_eq!(mask.get(40, 30), Some(255));
    let z = depth.get(40, 30).unwrap();
    assert!((z - 2.07).abs() < 0.1, "{z}");
    // The floor near the bottom corners and the far wall beside the person are static.
    assert_eq!(mask.get(2, 58), Some(0));
    assert_eq!(mask.get(78, 20), Some(0));
    let moving = mask.data.iter().filter(|&&m| m == 255).count();
    assert!(moving > 150, "{moving}");
    assert!(mask.data.iter().all(|&m| m == 0 || m == 255));

    // In the preset, people and fans show up over the sequence.
    let out = dir.join("preset");
    let o = ok(&slam(&[
        "synth",
        "--preset",
        "room-dynamic",
        "--frames",
        "30",
        "--width",
        "64",
        "--height",
        "48",
        "--out",
        s(&out),
    ]));
    assert!(o.contains("moving pixels"), "{o}");
    let pct: f64 = o
        .split("moving pixels ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(pct > 0.1, "{o}");
}

#[test]
fn room_static_300_frames_reads_back_and_evaluates_to_zero() {
    let dir = common::scratch("synth-static");
    let out = dir.join("D");
    let preview = dir.join("preview.png");
    let o = ok(&slam(&[
        "synth",
        "--preset",
        "room-static",
        "--frames",
        "300",
        "--width",
        "64",
        "--height",
        "48",
        "--out",
        s(&out),
        "--preview",
        s(&preview),
    ]));
    assert!(o.contains("wrote 300 frames 64x48"), "{o}");
    let (w, h) = platform::image::image_size(&preview).unwrap();
    assert!(w > 64 && h > 48, "{w}x{h}");

    let info = ok(&slam(&["info", s(&out), "--json"]));
    let v: serde_json::Value = serde_json::from_str(&info).unwrap();
    assert_eq!(v["frames"], 300);
    assert_eq!(v["frames_with_depth"], 300);
    assert_eq!(v["frames_with_gt"], 300);
    assert_eq!(v["gt_coverage"], 1.0);
    assert!((v["rate_hz"].as_f64().unwrap() - 30.0).abs() < 1e-3);
    assert!(
        v["camera"].as_str().unwrap().contains("(camera.txt)"),
        "{}",
        v["camera"]
    );
    assert_eq!(v["gaps"].as_array().unwrap().len(), 0);

    let dataset = Dataset::open(&out).unwrap();
    assert_eq!(dataset.layout, Layout::Tum);
    assert!(dataset.warnings.is_empty(), "{:?}", dataset.warnings);
    let frame = dataset.load_frame(299, true).unwrap();
    assert_eq!((frame.gray.width, frame.gray.height), (64, 48));
    assert!(frame.depth.unwrap().valid_fraction() > 0.5);

    let gt = out.join("groundtruth.txt");
    let e = ok(&slam(&["eval", s(&gt), s(&gt), "--json"]));
    let v: serde_json::Value = serde_json::from_str(&e).unwrap();
    assert_eq!(v["ate"]["pairs"], 300);
    assert!(v["ate"]["m"]["rmse"].as_f64().unwrap() < 1e-9, "{e}");
    assert!(v["rpe"]["trans_m"]["rmse"].as_f64().unwrap() < 1e-9, "{e}");
}

#[test]
fn bad_scenes_are_errors_with_file_and_line() {
    let dir = common::scratch("synth-bad");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[room]\nsize = [4, 4, 2.5]\nwals = \"plaster\"\n").unwrap();
    let o = slam(&[
        "synth",
        "--scene",
        s(&bad),
        "--frames",
        "2",
        "--out",
        s(&dir.join("x")),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("bad.toml:3: expected a valid scene file"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");

    std::fs::write(
        &bad,
        "[room]\nsize = [4, 4, 2.5]\n[[boxes]]\ncenter = [1, 1]\n",
    )
    .unwrap();
    let o = slam(&[
        "synth",
        "--scene",
        s(&bad),
        "--frames",
        "2",
        "--out",
        s(&dir.join("x")),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml:4:"), "{err}");

    let o = slam(&["synth", "--preset", "no-such", "--out", s(&dir.join("x"))]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("room-static, room-dynamic, corridor-fast"),
        "{err}"
    );

    let o = slam(&[
        "synth",
        "--scene",
        s(&dir.join("missing.toml")),
        "--out",
        s(&dir.join("x")),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("missing.toml"), "{err}");

    let o = slam(&[
        "synth",
        "--preset",
        "room-static",
        "--textures",
        s(&dir),
        "--out",
        s(&dir.join("x")),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("no image files"),
        "{err}"
    );
}

#[test]
fn aspect_mismatch_warns_and_textures_paste_images() {
    let dir = common::scratch("synth-aspect");
    let o = slam(&[
        "synth",
        "--preset",
        "room-static",
        "--frames",
        "1",
        "--width",
        "64",
        "--height",
        "36",
        "--out",
        s(&dir.join("wide")),
    ]);
    ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("aspect ratio 64:36"), "{err}");
    let cam = Camera::read(&dir.join("wide/camera.txt")).unwrap();
    assert!((cam.fx / cam.fy - (64.0 / 3.6) / (36.0 / 2.7)).abs() < 1e-9);

    // A plain green texture on every poster.
    let tex = dir.join("tex");
    std::fs::create_dir_all(&tex).unwrap();
    let green: Vec<u8> = (0..16 * 16).flat_map(|_| [0u8, 255, 0]).collect();
    platform::image::write_png(
        &tex.join("green.png"),
        16,
        16,
        png::ColorType::Rgb,
        false,
        &green,
    )
    .unwrap();
    let (plain, pasted) = (dir.join("plain"), dir.join("pasted"));
    for (out, extra) in [(&plain, None), (&pasted, Some(&tex))] {
        let mut args = vec![
            "synth",
            "--preset",
            "room-static",
            "--frames",
            "1",
            "--width",
            "64",
            "--height",
            "48",
            "--out",
            s(out),
        ];
        if let Some(t) = extra {
            args.extend(["--textures", s(t)]);
        }
        ok(&slam(&args));
    }
    let a = std::fs::read(plain.join("rgb/0.000000.png")).unwrap();
    let b = std::fs::read(pasted.join("rgb/0.000000.png")).unwrap();
    assert_ne!(a, b);
}

#[test]
fn presets_print_and_list() {
    let o = ok(&slam(&["synth", "--list-presets"]));
    for p in ["room-static", "room-dynamic", "corridor-fast", "room-loop"] {
        assert!(o.contains(p), "{o}");
        let text = ok(&slam(&["synth", "--preset", p, "--print-scene"]));
        assert!(
            text.contains("[room]") && text.contains("[trajectory]"),
            "{p}"
        );
    }
}
