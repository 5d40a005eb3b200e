//! `slam run` with one camera: a KITTI folder is tracked monocularly and evaluated in Sim(3),
//! `--mono` does the same on an RGB-D folder, and a camera that only rotates, or stands still,
//! stays Initialising and says so instead of making a map from noise.

mod common;

use std::path::Path;

use common::{scratch, shared, slam, stderr};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// What `slam run` reported: frames with a pose, the frame the map was initialised on (from
/// stats.csv, the first posed frame) and the Sim(3) ATE rmse (metres), if evaluated.
struct Run {
    posed: usize,
    frames: usize,
    first_posed: Option<usize>,
    ate_m: Option<f64>,
    text: String,
    stats: String,
}

fn run(args: &[&str]) -> Run {
    let o = slam(args);
    assert!(o.status.success(), "slam {args:?}: {}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let out = args
        .iter()
        .position(|a| *a == "--out")
        .map(|i| args[i + 1])
        .unwrap();
    let stats = std::fs::read_to_string(Path::new(out).join("stats.csv")).unwrap();
    let header: Vec<&str> = stats.lines().next().unwrap().split(',').collect();
    let state = header.iter().position(|h| *h == "state").unwrap();
    let rows: Vec<Vec<&str>> = stats
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let first_posed = rows
        .iter()
        .position(|r| r[state] == "Tracking" || r[state] == "Relocalised");
    let posed = rows
        .iter()
        .filter(|r| r[state] == "Tracking" || r[state] == "Relocalised")
        .count();
    let ate_m = text
        .lines()
        .find(|l| l.starts_with("ATE (Sim(3)"))
        .map(|l| {
            let rmse = l.split("rmse ").nth(1).unwrap();
            rmse.split(' ').next().unwrap().parse().unwrap()
        });
    Run {
        posed,
        frames: rows.len(),
        first_posed,
        ate_m,
        text,
        stats,
    }
}

/// `slam synth` with `args`, panicking with its stderr when it fails.
fn synth(args: &[&str]) {
    let o = slam(&[&["synth"], args].concat());
    assert!(o.status.success(), "slam synth {args:?}: {}", stderr(&o));
}

#[test]
fn a_kitti_folder_is_tracked_with_one_camera_and_evaluated_in_sim3() {
    let Some(kitti) = shared("kitti07") else {
        return;
    };
    let dir = scratch("mono-kitti");
    let out = dir.join("out");
    let r = run(&["run", s(&kitti), "--out", s(&out)]);
    // Measured: initialised on frame 4 (the car starts slowly), every later frame posed,
    // Sim(3) ATE 0.26 m over the 38 m (the goal of issue 16 is 0.3 m).
    let first = r.first_posed.expect("the map is initialised");
    assert!(first <= 10, "initialised on frame {first}:\n{}", r.text);
    assert_eq!(
        r.posed,
        r.frames - first,
        "a frame after the first lost:\n{}",
        r.text
    );
    let ate = r
        .ate_m
        .unwrap_or_else(|| panic!("no Sim(3) ATE:\n{}", r.text));
    assert!(ate < 0.35, "Sim(3) ATE {ate} m:\n{}", r.text);
    assert!(
        r.text.contains("monocular         initialised at frame"),
        "{}",
        r.text
    );
}

#[test]
fn mono_on_an_rgbd_folder_ignores_the_depth() {
    let dir = scratch("mono-room");
    let seq = dir.join("seq");
    synth(&[
        "--preset",
        "room-static",
        "--frames",
        "150",
        "--width",
        "320",
        "--height",
        "240",
        "--out",
        s(&seq),
    ]);
    let out = dir.join("out");
    let r = run(&["run", s(&seq), "--mono", "--out", s(&out)]);
    // Measured: initialised on frame 13 with 288 points, then every frame posed, Sim(3) ATE
    // 3.5 cm (2.9 cm with --backend off); with depth the same frames give about 0.5 cm.
    let first = r.first_posed.expect("the map is initialised");
    assert!(first > 0, "a monocular map needs two views");
    assert!(first <= 40, "initialised on frame {first}:\n{}", r.text);
    assert_eq!(r.posed, r.frames - first, "{}", r.text);
    let ate = r
        .ate_m
        .unwrap_or_else(|| panic!("no Sim(3) ATE:\n{}", r.text));
    assert!(ate < 0.06, "Sim(3) ATE {ate} m:\n{}", r.text);
    // Candidates are triangulated as the camera moves: the map grows after the first view.
    let header: Vec<&str> = r.stats.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "triangulated").unwrap();
    let later: usize = r
        .stats
        .lines()
        .skip(2 + first)
        .map(|l| l.split(',').nth(col).unwrap().parse::<usize>().unwrap())
        .sum();
    assert!(
        later > 100,
        "only {later} points triangulated after the first keyframe"
    );
}

#[test]
fn a_camera_that_only_rotates_or_stands_still_makes_no_map() {
    let dir = scratch("mono-degenerate");
    let o = slam(&["synth", "--preset", "room-static", "--print-scene"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let scene = String::from_utf8_lossy(&o.stdout).into_owned();
    let edit = |rotation: bool| -> String {
        scene
            .lines()
            .map(|l| {
                if l.starts_with("position_amplitude_m") {
                    "position_amplitude_m = [0.0, 0.0, 0.0]".to_string()
                } else if l.starts_with("rotation_amplitude_deg") && !rotation {
                    "rotation_amplitude_deg = [0, 0, 0]".to_string()
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    for (name, rotation, reason) in [
        ("rotation", true, "homography explains the motion"),
        ("still", false, "too little flow"),
    ] {
        let file = dir.join(format!("{name}.toml"));
        std::fs::write(&file, edit(rotation)).unwrap();
        let seq = dir.join(name);
        synth(&[
            "--scene",
            s(&file),
            "--frames",
            "90",
            "--width",
            "320",
            "--height",
            "240",
            "--out",
            s(&seq),
        ]);
        let out = dir.join(format!("{name}-out"));
        let r = run(&["run", s(&seq), "--mono", "--out", s(&out)]);
        assert_eq!(r.posed, 0, "{name}: {}", r.text);
        assert!(
            r.text
                .contains("monocular         still initialising after 90 frames"),
            "{name}: {}",
            r.text
        );
        // Most frames give the reason (a few restart the first view or lack flow yet).
        let said = r.stats.lines().filter(|l| l.ends_with(reason)).count();
        assert!(
            said >= 45,
            "{name}: {said} frames say '{reason}'\n{}",
            r.stats
        );
    }
}
