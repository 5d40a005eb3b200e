//! Outputs and flags a person gets wrong: output paths are checked (and their folders created)
//! before any work and the same way in every command, outputs are written whole or not at all,
//! `slam eval` refuses RPE deltas it cannot honour and sees an error of the last pose, `slam map`
//! refuses resolutions the octree or its pool cannot hold, and `slam synth` renders only what
//! `slam run` tracks and does not mix a new sequence with an old one.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

use common::{slam, stderr};

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use platform::trajectory::{StampedPose, Trajectory};

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).to_string()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Asserts exit 1 and an error line containing every one of `parts`; returns stderr.
fn fails_with(o: &Output, parts: &[&str]) -> String {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    for p in parts {
        assert!(err.contains(p), "expected `{p}` in: {err}");
    }
    err
}

/// A small synthetic TUM sequence (160x120, with depth and ground truth) in `dir/name`.
fn synth(dir: &Path, name: &str, frames: usize) -> PathBuf {
    common::room_static(&dir.join(name), frames, Some((160, 120)))
}

/// `n` poses at 30 Hz along a curve; `jump` metres added to the last pose's x.
fn path(n: usize, jump: f64) -> Trajectory {
    Trajectory::from_poses(
        (0..n)
            .map(|i| {
                let t = i as f64 / 30.0;
                let x = 0.2 * t + if i + 1 == n { jump } else { 0.0 };
                StampedPose {
                    stamp: 10.0 + t,
                    pose: Isometry3::from_parts(
                        Translation3::new(x, 0.1 * t * t, -0.05 * t),
                        UnitQuaternion::from_euler_angles(0.1 * t, 0.0, 0.4 * t),
                    ),
                }
            })
            .collect(),
    )
}

#[test]
fn output_paths_are_checked_before_the_inputs_in_every_command() {
    let dir = common::scratch("out-first");
    let file = dir.join("a-file");
    std::fs::write(&file, "not a folder\n").unwrap();
    // The dataset and trajectories are missing too: the output is what is reported, so it was
    // checked first.
    let missing = dir.join("no-such-dataset");
    let under_file = file.join("sub");
    let o = slam(&["run", "--tum", s(&missing), "--out", s(&under_file)]);
    fails_with(
        &o,
        &["a-file/sub", "--out: cannot create the output folder"],
    );
    let bt = file.join("m.bt");
    let o = slam(&["map", "--tum", s(&missing), "--out", s(&bt)]);
    fails_with(
        &o,
        &["a-file: --out: is not a folder (expected a folder to write into)"],
    );
    let o = slam(&[
        "map",
        "--tum",
        s(&missing),
        "--out",
        s(&dir.join("m.bt")),
        "--cloud",
        s(&file.join("c.ply")),
    ]);
    fails_with(&o, &["a-file: --cloud: is not a folder"]);
    let gt = dir.join("gt.txt");
    let o = slam(&["eval", s(&gt), s(&gt), "--plot", s(&file.join("plot.svg"))]);
    fails_with(&o, &["a-file: --plot: is not a folder"]);
    let o = slam(&[
        "synth",
        "--preset",
        "room-static",
        "--frames",
        "1",
        "--out",
        s(&dir.join("seq")),
        "--preview",
        s(&file.join("p.png")),
    ]);
    fails_with(&o, &["a-file: --preview: is not a folder"]);
    assert!(!dir.join("seq").exists(), "synth rendered before failing");
    // A folder where an output file goes.
    let o = slam(&["eval", s(&gt), s(&gt), "--plot", s(&dir)]);
    fails_with(&o, &["--plot: is a folder (expected a file name)"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_and_map_create_output_folders_and_refuse_folders_in_place_of_files() {
    let dir = common::scratch("out-folders");
    let seq = synth(&dir, "room", 3);
    // map creates the folders of --out and --cloud, as run does for its --out.
    let bt = dir.join("missing-dir/deeper/m.bt");
    let ply = dir.join("other/c.ply");
    let o = slam(&[
        "map",
        "--tum",
        s(&seq),
        "--gt-poses",
        "--out",
        s(&bt),
        "--cloud",
        s(&ply),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(bt.is_file() && ply.is_file());
    let out = dir.join("run/nested");
    let o = slam(&["run", "--tum", s(&seq), "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in platform::run::RUN_FILES {
        assert!(out.join(f).is_file(), "{f}");
    }
    // No temporary file is left beside the outputs.
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), platform::run::RUN_FILES.len(), "{names:?}");

    // stats.csv is a folder: refused before tracking, and no other file of the run written.
    let out = dir.join("run2");
    std::fs::create_dir_all(out.join("stats.csv")).unwrap();
    let o = slam(&["run", "--tum", s(&seq), "--out", s(&out)]);
    fails_with(
        &o,
        &["stats.csv: --out: is a folder, where the output file stats.csv goes"],
    );
    assert!(!out.join("trajectory.txt").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_write_that_fails_is_an_error_naming_the_file() {
    // /dev/full takes no byte, as a full disk: exit 1 with the file and the reason.
    if !Path::new("/dev/full").exists() {
        return;
    }
    let dir = common::scratch("out-full");
    let gt = dir.join("gt.txt");
    path(30, 0.0).write_tum(&gt).unwrap();
    let o = slam(&["eval", s(&gt), s(&gt), "--plot", "/dev/full"]);
    fails_with(&o, &["/dev/full: No space left on device"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_refuses_deltas_it_cannot_honour_and_sees_the_last_pose() {
    let dir = common::scratch("eval-delta");
    let gt = dir.join("gt.txt");
    let est = dir.join("est.txt");
    path(30, 0.0).write_tum(&gt).unwrap();
    path(30, 0.05).write_tum(&est).unwrap();
    let eval = |extra: &[&str]| {
        let mut a = vec!["eval", s(&gt), s(&est), "--json"];
        a.extend_from_slice(extra);
        slam(&a)
    };
    let o = eval(&["--delta", "0.5"]);
    fails_with(
        &o,
        &["RPE --delta 0.5 frames: expected a whole number of frames of at least 1"],
    );
    let o = eval(&["--delta", "5e14", "--delta-unit", "seconds"]);
    fails_with(
        &o,
        &["RPE --delta 500000000000000 seconds is longer than the estimate: its 30 poses span 0.967 s"],
    );
    let o = eval(&["--delta", "30"]);
    fails_with(&o, &["it has 30 poses, so the delta is at most 29 frames"]);

    // The 5 cm jump of the last pose shows in the default RPE, not in the script's.
    let rpe_max = |extra: &[&str]| {
        let o = eval(extra);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        (
            v["rpe"]["trans_m"]["max"].as_f64().unwrap(),
            v["rpe"]["pairs"].as_u64().unwrap(),
        )
    };
    let (max, pairs) = rpe_max(&[]);
    assert!((max - 0.05).abs() < 1e-6, "{max}");
    assert_eq!(pairs, 29);
    let (max, pairs) = rpe_max(&["--rpe-convention", "tum-script"]);
    assert!(max < 1e-6, "{max}");
    assert_eq!(pairs, 28);

    // A two-pose estimate still has its ATE.
    let two = dir.join("two.txt");
    Trajectory::from_poses(path(30, 0.0).poses[10..12].to_vec())
        .write_tum(&two)
        .unwrap();
    let o = slam(&["eval", s(&gt), s(&two), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["ate"]["pairs"].as_u64(), Some(2), "{v}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn map_refuses_resolutions_counts_and_folders_it_cannot_map() {
    let dir = common::scratch("map-resolution");
    let seq = synth(&dir, "room", 3);
    let bt = dir.join("m.bt");
    let map = |extra: &[&str]| {
        let mut a = vec!["map", "--tum", s(&seq), "--out", s(&bt), "--gt-poses"];
        a.extend_from_slice(extra);
        slam(&a)
    };
    let started = std::time::Instant::now();
    let o = map(&["--resolution", "0.001", "--pool-mib", "16"]);
    let err = fails_with(
        &o,
        &[
            "--resolution 0.001 m: frame 0 alone needs about",
            "more than --pool-mib 16; give --resolution from",
        ],
    );
    // Up front: the first frame at 1 mm would take seconds to insert, even in release.
    assert!(started.elapsed().as_secs_f64() < 20.0, "{err}");
    assert!(!err.contains("MAX_RAY_CELLS") && !err.contains("resolution_m"));
    // The smallest resolution it gives does fit.
    let smallest: String = err
        .split("give --resolution from ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .to_string();
    let o = map(&[
        "--resolution",
        &smallest,
        "--pool-mib",
        "16",
        "--frames",
        "1",
    ]);
    assert!(o.status.success(), "{smallest}: {}", stderr(&o));
    std::fs::remove_file(&bt).unwrap();

    let o = map(&["--resolution", "0.0005"]);
    fails_with(
        &o,
        &["--resolution 0.0005: expected a cell side from 0.001 to 10 metres"],
    );
    let o = map(&["--resolution", "0.005", "--max-range", "100"]);
    let err = fails_with(
        &o,
        &["--max-range 100 m is longer than the octree walks at --resolution 0.005 m: rays are at most 16384 cells (81.92 m)"],
    );
    assert!(!err.contains("MAX_RAY_CELLS"), "{err}");
    assert!(!bt.exists());

    for flag in ["--frames", "--pixel-step"] {
        let o = map(&[flag, "0"]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{flag}: {err}");
        assert!(
            err.contains(&format!("invalid value '0' for '{flag} "))
                && err.contains("expected an integer of at least 1, found 0"),
            "{flag}: {err}"
        );
    }

    // Ground-truth poses but no depth: an error naming the list, no empty map.
    std::fs::remove_file(seq.join("depth.txt")).unwrap();
    let o = map(&[]);
    fails_with(
        &o,
        &["depth.txt: not found", "so this folder cannot be mapped"],
    );
    assert!(!bt.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn synth_renders_what_run_tracks_and_does_not_mix_sequences() {
    let dir = common::scratch("synth-out");
    let max = slam_core::config::MAX_IMAGE_DIM;
    let too_wide = (max + 1).to_string();
    let o = slam(&[
        "synth",
        "--preset",
        "room-static",
        "--frames",
        "1",
        "--width",
        &too_wide,
        "--height",
        "120",
        "--out",
        s(&dir.join("wide")),
    ]);
    fails_with(
        &o,
        &[&format!(
            "image size {too_wide}x120 (--width, --height or the scene's [camera]): expected 1 to {max} pixels a side"
        )],
    );
    assert!(!dir.join("wide").exists());

    let seq = synth(&dir, "room", 3);
    std::fs::write(seq.join("notes.txt"), "mine\n").unwrap();
    let again = |extra: &[&str]| {
        let mut a = vec![
            "synth",
            "--preset",
            "room-static",
            "--frames",
            "1",
            "--width",
            "80",
            "--height",
            "60",
            "--out",
            s(&seq),
        ];
        a.extend_from_slice(extra);
        slam(&a)
    };
    let o = again(&[]);
    fails_with(
        &o,
        &["--out: the folder is not empty (10 entries: camera.txt, depth, depth.txt, ...); give a new or empty folder, or --force"],
    );
    assert_eq!(std::fs::read_dir(seq.join("rgb")).unwrap().count(), 3);
    let o = again(&["--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for sub in ["rgb", "depth", "mask"] {
        assert_eq!(
            std::fs::read_dir(seq.join(sub)).unwrap().count(),
            1,
            "{sub}"
        );
    }
    assert_eq!(
        std::fs::read_to_string(seq.join("notes.txt")).unwrap(),
        "mine\n"
    );
    let o = slam(&["info", s(&seq), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}
