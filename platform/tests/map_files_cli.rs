//! `slam run --save-map` and `--load-map`: a run on the second half of a sequence that starts
//! from the map of the first half relocalises in it and writes its poses in the map's world
//! frame, so that the two trajectories, concatenated, are one trajectory under one alignment;
//! damaged map files are refused with the file named.

mod common;

use std::path::Path;

use common::{scratch, slam};

/// The rerun's poses must lie this close to the whole run's (rms, metres).
/// Measured 0.0034 m (0.0433 m when the association searched only the newest keyframes,
/// 29% of the points associated against 73%).
const GAP_LIMIT_M: f64 = 0.015;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `slam eval`'s ATE rmse of `est` against `gt`, metres.
fn ate(gt: &Path, est: &Path) -> f64 {
    let o = slam(&["eval", s(gt), s(est)]);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let line = text
        .lines()
        .find(|l| l.starts_with("ATE [m]"))
        .unwrap_or_else(|| panic!("no ATE line: {text}"));
    line.split_whitespace().nth(2).unwrap().parse().unwrap()
}

/// The pose lines of the trajectory files, one after the other.
fn concatenate(files: &[&Path], out: &Path) {
    let mut text = String::new();
    for f in files {
        for l in std::fs::read_to_string(f).unwrap().lines() {
            if !l.starts_with('#') {
                text += l;
                text.push('\n');
            }
        }
    }
    std::fs::write(out, text).unwrap();
}

/// `slam synth --preset room-static` at 320x240 into `seq`.
fn synth(seq: &Path, frames: u32, seed: u32) {
    let (frames, seed) = (frames.to_string(), seed.to_string());
    run(&[
        "synth",
        "--preset",
        "room-static",
        "--frames",
        &frames,
        "--width",
        "320",
        "--height",
        "240",
        "--seed",
        &seed,
        "--out",
        s(seq),
    ]);
}

fn run(args: &[&str]) -> String {
    let o = slam(args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn the_second_half_relocalises_in_the_first_halfs_map_and_shares_its_frame() {
    let dir = scratch("map-files-cli");
    let seq = dir.join("seq");
    synth(&seq, 120, 2);
    let gt = seq.join("groundtruth.txt");
    let whole = dir.join("whole");
    run(&["run", s(&seq), "--out", s(&whole)]);
    let map = dir.join("first.map");
    let first = dir.join("first");
    let text = run(&[
        "run",
        s(&seq),
        "--frames",
        "60",
        "--save-map",
        s(&map),
        "--out",
        s(&first),
    ]);
    assert!(text.contains("map saved"), "{text}");
    assert!(std::fs::metadata(&map).unwrap().len() > 1000);
    let second = dir.join("second");
    let text = run(&[
        "run",
        s(&seq),
        "--first-frame",
        "60",
        "--load-map",
        s(&map),
        "--out",
        s(&second),
    ]);
    assert!(text.contains("loaded map        "), "{text}");
    assert!(text.contains("relocalised       at t = 2.000000"), "{text}");
    // The same half without the map: in a frame of its own (its first pose the origin).
    let alone = dir.join("alone");
    run(&["run", s(&seq), "--first-frame", "60", "--out", s(&alone)]);
    let stats = std::fs::read_to_string(second.join("stats.csv")).unwrap();
    assert!(
        stats.lines().nth(1).unwrap().starts_with("60,2.000000,"),
        "{stats}"
    );

    let joined = dir.join("joined.txt");
    concatenate(
        &[
            &first.join("trajectory.txt"),
            &second.join("trajectory.txt"),
        ],
        &joined,
    );
    let unjoined = dir.join("unjoined.txt");
    concatenate(
        &[&first.join("trajectory.txt"), &alone.join("trajectory.txt")],
        &unjoined,
    );
    let lines = std::fs::read_to_string(&joined).unwrap().lines().count();
    assert_eq!(lines, 120);
    let (whole, joined, unjoined) = (
        ate(&gt, &whole.join("trajectory.txt")),
        ate(&gt, &joined),
        ate(&gt, &unjoined),
    );
    println!(
        "ATE whole {whole:.4} m, halves joined by the map {joined:.4} m, without {unjoined:.4} m"
    );
    assert!(
        joined < 1.3 * whole && joined < 0.05,
        "{joined} against {whole}"
    );
    assert!(unjoined > 3.0 * joined, "{unjoined} against {joined}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Positions by stamp (ms) of a TUM trajectory file.
fn positions(path: &Path) -> std::collections::HashMap<i64, [f64; 3]> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            ((v[0] * 1000.0).round() as i64, [v[1], v[2], v[3]])
        })
        .collect()
}

#[test]
fn a_run_over_frames_the_map_has_seen_lands_on_the_maps_poses() {
    let dir = scratch("map-files-rerun");
    let seq = dir.join("seq");
    synth(&seq, 240, 1);
    let map = dir.join("whole.map");
    let whole = dir.join("whole");
    run(&["run", s(&seq), "--save-map", s(&map), "--out", s(&whole)]);
    // The first 60 frames again, from the map of all 240: relocalised at the first frame,
    // against keyframes the newest ones' association does not reach (the run's place).
    let again = dir.join("again");
    let text = run(&[
        "run",
        s(&seq),
        "--frames",
        "60",
        "--load-map",
        s(&map),
        "--out",
        s(&again),
    ]);
    assert!(text.contains("relocalised       at t = 0.000000"), "{text}");
    let rate: f64 = text
        .split("% of their points associated")
        .next()
        .and_then(|t| t.rsplit(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no association rate: {text}"));
    assert!(rate > 50.0, "{rate}% associated: {text}");
    let (a, b) = (
        positions(&whole.join("trajectory.txt")),
        positions(&again.join("trajectory.txt")),
    );
    assert_eq!(b.len(), 60);
    let gap2: f64 = b
        .iter()
        .map(|(t, p)| {
            let q = a[t];
            (0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>()
        })
        .sum::<f64>()
        / b.len() as f64;
    let gap = gap2.sqrt();
    println!("rms gap between the rerun and the whole run, same frames: {gap:.4} m");
    assert!(gap < GAP_LIMIT_M, "{gap}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn damaged_map_files_are_refused_naming_the_file() {
    let dir = scratch("map-files-damaged");
    let seq = dir.join("seq");
    synth(&seq, 20, 1);
    let map = dir.join("good.map");
    run(&[
        "run",
        s(&seq),
        "--save-map",
        s(&map),
        "--out",
        s(&dir.join("a")),
    ]);
    let bytes = std::fs::read(&map).unwrap();
    let truncated = dir.join("truncated.map");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let flipped = dir.join("flipped.map");
    let mut b = bytes.clone();
    let i = b.len() / 3;
    b[i] ^= 0x10;
    std::fs::write(&flipped, &b).unwrap();
    for (file, what) in [
        (&truncated, "truncated"),
        (&flipped, "corrupted: the file's CRC-32"),
    ] {
        let o = slam(&[
            "run",
            s(&seq),
            "--load-map",
            s(file),
            "--out",
            s(&dir.join("b")),
        ]);
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(!o.status.success(), "{err}");
        assert!(err.contains(s(file)) && err.contains(what), "{err}");
    }
    // A missing file, and a map without the back end.
    let o = slam(&[
        "run",
        s(&seq),
        "--load-map",
        s(&dir.join("none.map")),
        "--out",
        s(&dir.join("c")),
    ]);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success() && err.contains("none.map"), "{err}");
    let o = slam(&[
        "run",
        s(&seq),
        "--backend",
        "off",
        "--load-map",
        s(&map),
        "--out",
        s(&dir.join("d")),
    ]);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(
        !o.status.success() && err.contains("good.map") && err.contains("needs the back end"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
