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
            &frame(k, W, H),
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
