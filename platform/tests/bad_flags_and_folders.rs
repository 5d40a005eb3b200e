//! `slam run` and `slam map` refuse what they cannot do, with a message naming the flag or the
//! file and what was expected: out-of-range flags, folders that cannot be tracked, frames whose
//! depth and colour images differ in size.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn slam(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_slam"))
        .args(args)
        .output()
        .expect("run slam")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// A small synthetic TUM sequence (160x120, with depth and ground truth) in `dir/name`.
fn synth(dir: &Path, name: &str, frames: usize) -> PathBuf {
    common::room_static(&dir.join(name), frames, Some((160, 120)))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn map_count_and_pool_flags_out_of_range_are_errors_naming_the_flag() {
    let dir = common::scratch("bad-map-flags");
    let seq = synth(&dir, "room", 3);
    let bt = dir.join("m.bt");
    let map = |extra: &[&str]| {
        let mut a = vec!["map", "--tum", s(&seq), "--out", s(&bt), "--gt-poses"];
        a.extend_from_slice(extra);
        slam(&a)
    };
    for (flag, value, expected) in [
        (
            "--pool-mib",
            "0",
            "expected a size in MiB from 1 to 1048576, found 0",
        ),
        (
            "--pool-mib",
            "17592186044416",
            "expected a size in MiB from 1 to 1048576, found 17592186044416",
        ),
        (
            "--pool-mib",
            "17592186044417",
            "expected a size in MiB from 1 to 1048576, found 17592186044417",
        ),
        (
            "--frame-step",
            "0",
            "expected an integer of at least 1, found 0",
        ),
        (
            "--keyframe-every",
            "0",
            "expected an integer of at least 1, found 0",
        ),
    ] {
        let o = map(&[flag, value]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}: {err}");
        assert!(
            err.contains(&format!("invalid value '{value}' for '{flag} "))
                && err.contains(expected),
            "{flag} {value}: {err}"
        );
        assert!(!bt.exists(), "{flag} {value}: wrote {}", bt.display());
    }

    // The largest pool accepted is more than this machine can give: an error, not an abort.
    let overcommit = std::fs::read_to_string("/proc/sys/vm/overcommit_memory").unwrap_or_default();
    if overcommit.trim() == "1" {
        eprintln!("SKIP: vm.overcommit_memory = 1: every allocation succeeds");
    } else {
        let o = map(&["--pool-mib", "1000000"]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains(
                "error: the octree pool (--pool-mib): cannot allocate 1048576000000 bytes (1000000 MiB)"
            ) && err.contains("give a smaller size"),
            "{err}"
        );
    }

    // In range, the map is made.
    let o = map(&[
        "--pool-mib",
        "1",
        "--frame-step",
        "2",
        "--keyframe-every",
        "1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(bt.is_file());
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).to_string()
}

#[test]
fn run_on_a_folder_without_depth_is_an_error_naming_it() {
    let dir = common::scratch("run-no-depth");
    let seq = synth(&dir, "room", 3);
    let out = dir.join("out");

    // TUM without depth.txt.
    let depth_list = seq.join("depth.txt");
    let listed = std::fs::read_to_string(&depth_list).unwrap();
    std::fs::remove_file(&depth_list).unwrap();
    let o = slam(&["run", "--tum", s(&seq), "--out", s(&out)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "error: {}: not found (expected the depth image list); the RGB-D tracker needs a \
             depth image per frame",
            depth_list.display()
        )) && err.contains("--mono tracks it with the camera alone"),
        "{err}"
    );
    assert!(!out.exists());

    // An empty depth.txt, and one whose stamps match no image.
    let shifted: String = listed
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let (t, file) = l.split_once(' ').unwrap();
            format!("{} {file}\n", t.parse::<f64>().unwrap() + 100.0)
        })
        .collect();
    for body in [String::new(), shifted] {
        std::fs::write(&depth_list, body).unwrap();
        let o = slam(&["run", s(&seq), "--out", s(&out)]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains(&format!(
                "error: {}: no depth image listed within 0.02 s of an image of rgb.txt",
                depth_list.display()
            )) && err.contains("cannot be tracked with depth"),
            "{err}"
        );
    }
    std::fs::write(&depth_list, listed).unwrap();

    // A KITTI folder (gray images, no depth) made of the same images.
    let kitti = dir.join("kitti");
    std::fs::create_dir_all(kitti.join("image_0")).unwrap();
    for i in 0..3 {
        let rgb = std::fs::read_dir(seq.join("rgb"))
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .nth(i)
            .unwrap();
        std::fs::copy(rgb, kitti.join(format!("image_0/{i:06}.png"))).unwrap();
    }
    std::fs::write(kitti.join("times.txt"), "0.0\n0.1\n0.2\n").unwrap();
    std::fs::write(
        kitti.join("calib.txt"),
        "P0: 100 0 80 0 0 100 60 0 0 0 1 0\n",
    )
    .unwrap();
    std::fs::write(
        kitti.join("poses.txt"),
        "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0.1 0 1 0 0 0 0 1 0\n1 0 0 0.2 0 1 0 0 0 0 1 0\n",
    )
    .unwrap();
    // It is tracked monocularly: three frames of a slow camera are too few to initialise,
    // and the run says so rather than inventing poses.
    let o = slam(&["run", s(&kitti), "--out", s(&out)]);
    let (err, text) = (stderr(&o), stdout(&o));
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(text.contains("0 with a pose"), "{text}");
    assert!(
        text.contains("monocular         still initialising after 3 frames"),
        "{text}"
    );
    std::fs::remove_dir_all(&out).unwrap();
    // `slam map` needs depth and says so.
    let o = slam(&["map", s(&kitti), "--out", s(&dir.join("k.bt"))]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("a KITTI odometry folder has no depth images"));
    assert!(!out.exists());
}

#[test]
fn run_frames_zero_is_a_flag_error_and_too_few_poses_are_not_no_ground_truth() {
    let dir = common::scratch("run-few-poses");
    let seq = synth(&dir, "room", 3);
    let out = dir.join("out");
    let o = slam(&["run", s(&seq), "--frames", "0", "--out", s(&out)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(
            "invalid value '0' for '--frames <N>': expected an integer of at least 1, found 0"
        ),
        "{err}"
    );
    assert!(!out.exists());

    // One frame: one pose, which cannot be evaluated against the 3 of the ground truth.
    let o = slam(&["run", s(&seq), "--frames", "1", "--out", s(&out)]);
    let (text, err) = (stdout(&o), stderr(&o));
    assert!(o.status.success(), "{err}");
    let why = "not evaluated: the run gave 1 pose of 1 frame, 2 are needed (the ground truth has 3 poses)";
    assert!(
        text.contains(&format!("ATE               {why}\n")),
        "{text}"
    );
    assert!(!text.contains("no ground truth"), "{text}");
    assert!(
        err.contains(&format!("warning: {}: ATE and RPE {why}", seq.display())),
        "{err}"
    );

    // Without ground truth, the line is as before.
    std::fs::remove_file(seq.join("groundtruth.txt")).unwrap();
    let o = slam(&["run", s(&seq), "--frames", "1", "--out", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("ATE               no ground truth\n"));
    assert!(!stderr(&o).contains("not evaluated"));
}

#[test]
fn run_with_a_depth_image_of_another_size_is_an_error_naming_the_frame() {
    let dir = common::scratch("run-depth-size");
    let seq = synth(&dir, "room", 3);
    let small = dir.join("small");
    // The second file of `d/sub`.
    let name = |d: &Path, sub: &str| {
        let mut v: Vec<PathBuf> = std::fs::read_dir(d.join(sub))
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .collect();
        v.sort();
        v[1].clone()
    };
    common::room_static(&small, 3, Some((80, 60)));
    // The second frame's depth replaced by one of 80x60.
    let depth = name(&seq, "depth");
    std::fs::copy(name(&small, "depth"), &depth).unwrap();
    let rgb = name(&seq, "rgb");
    let out = dir.join("out");
    let o = slam(&["run", s(&seq), "--out", s(&out)]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "error: {}: depth image is 80x60, expected 160x120 like the colour image {} (frame 1, t = ",
            depth.display(),
            rgb.display()
        )),
        "{err}"
    );
    assert!(!out.exists());
}
