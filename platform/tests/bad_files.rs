//! Files a person gets wrong, read by every command that reads them: each is an error naming the
//! file, the line or the frame, and what was expected, and `slam info`, `slam run` and
//! `slam map` stop on a bad frame with the same message (a bad frame is never skipped).

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

use common::{slam, stderr};
use platform::dataset::camera::Camera;
use platform::dataset::Dataset;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A copy of the folder `from` (files and sub-folders) at `to`.
fn copy_dir(from: &Path, to: &Path) -> PathBuf {
    let _ = std::fs::remove_dir_all(to);
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        let target = to.join(e.file_name());
        if e.path().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
    to.to_path_buf()
}

/// The one `error:` line of a failed command.
fn error_line(o: &Output, what: &str) -> String {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{what}: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error: ")).collect();
    assert_eq!(lines.len(), 1, "{what}: {err}");
    lines[0].to_string()
}

/// `slam info`, `slam run` and `slam map --gt-poses` on `dir` all fail with the same error,
/// which holds `expected`; returns it.
fn every_reader_fails(dir: &Path, expected: &str) -> String {
    let out = dir.with_extension("out");
    let bt = dir.with_extension("bt");
    let info = error_line(&slam(&["info", s(dir)]), "info");
    let run = error_line(&slam(&["run", s(dir), "--out", s(&out)]), "run");
    let map = error_line(
        &slam(&["map", s(dir), "--gt-poses", "--out", s(&bt)]),
        "map",
    );
    assert!(info.contains(expected), "{info}\nexpected: {expected}");
    assert_eq!(run, info);
    assert_eq!(map, info);
    assert!(!out.exists() && !bt.exists());
    info
}

/// The sorted files of `dir/sub`.
fn files(dir: &Path, sub: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir.join(sub))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    v.sort();
    v
}

/// A PNG file of `w` x `h` pixels.
fn png(path: &Path, w: u32, h: u32, color: png::ColorType, depth: png::BitDepth) {
    let samples = color.samples()
        * if depth == png::BitDepth::Sixteen {
            2
        } else {
            1
        };
    let data: Vec<u8> = (0..w as usize * h as usize * samples)
        .map(|i| (i * 7 % 251) as u8)
        .collect();
    common::write_png(path, w, h, color, depth, &data);
}

/// A colour JPEG file of `w` x `h` pixels with some texture.
fn jpeg(path: &Path, w: u16, h: u16) {
    let data: Vec<u8> = (0..w as usize * h as usize * 3)
        .map(|i| ((i / 3 % w as usize) * 5 + (i / 3 / w as usize) * 3 + i % 3 * 40) as u8)
        .collect();
    let mut bytes = Vec::new();
    jpeg_encoder::Encoder::new(&mut bytes, 90)
        .encode(&data, w, h, jpeg_encoder::ColorType::Rgb)
        .unwrap();
    std::fs::write(path, bytes).unwrap();
}

/// Keeps the first `keep` bytes of `path`.
fn truncate(path: &Path, keep: usize) {
    let bytes = std::fs::read(path).unwrap();
    std::fs::write(path, &bytes[..keep.min(bytes.len())]).unwrap();
}

/// Overwrites `len` bytes of `path` from `at` with 0xFF (in a JPEG, a marker where the image
/// data should be: a JPEG has no checksum, and garbage that still decodes cannot be caught).
fn corrupt(path: &Path, at: usize, len: usize) {
    let mut bytes = std::fs::read(path).unwrap();
    bytes[at..at + len].fill(0xFF);
    std::fs::write(path, bytes).unwrap();
}

/// A small synthetic TUM sequence (3 frames of 160x120 with depth, ground truth and a
/// camera.txt), rendered once per test.
fn sequence(test: &str) -> (PathBuf, PathBuf) {
    let dir = common::scratch(test);
    let seq = common::room_static(&dir.join("room"), 3, Some((160, 120)));
    (dir, seq)
}

#[test]
fn a_truncated_or_corrupt_frame_stops_every_reader_naming_file_frame_and_line() {
    let (dir, seq) = sequence("bad-frames-tum");

    // A truncated colour PNG.
    let d = copy_dir(&seq, &dir.join("cut-rgb"));
    let rgb = files(&d, "rgb")[1].clone();
    let len = std::fs::metadata(&rgb).unwrap().len() as usize;
    truncate(&rgb, len / 2);
    let e = every_reader_fails(&d, &format!("error: {}: bad PNG: ", rgb.display()));
    assert!(
        e.ends_with(
            "(expected a complete, uncorrupted PNG image) (frame 1, t = 0.033333, listed at rgb.txt:5)"
        ),
        "{e}"
    );

    // A corrupt colour PNG (its image data overwritten: the chunk's CRC does not match).
    let d = copy_dir(&seq, &dir.join("corrupt-rgb"));
    let rgb = files(&d, "rgb")[2].clone();
    let len = std::fs::metadata(&rgb).unwrap().len() as usize;
    corrupt(&rgb, len / 2, 16);
    let e = every_reader_fails(&d, &format!("error: {}: bad PNG: ", rgb.display()));
    assert!(
        e.ends_with("(frame 2, t = 0.066667, listed at rgb.txt:6)"),
        "{e}"
    );

    // A truncated depth PNG.
    let d = copy_dir(&seq, &dir.join("cut-depth"));
    let depth = files(&d, "depth")[0].clone();
    truncate(&depth, 100);
    let e = every_reader_fails(&d, &format!("error: {}: bad PNG: ", depth.display()));
    assert!(
        e.ends_with("(frame 0, t = 0.000000, listed at depth.txt:4)"),
        "{e}"
    );

    // A colour JPEG cut short, and one with garbage in its image data, listed in rgb.txt.
    let d = copy_dir(&seq, &dir.join("cut-jpeg"));
    let jpg = d.join("rgb/0.033333.jpg");
    jpeg(&jpg, 160, 120);
    let listed = std::fs::read_to_string(d.join("rgb.txt")).unwrap();
    std::fs::write(
        d.join("rgb.txt"),
        listed.replace("rgb/0.033333.png", "rgb/0.033333.jpg"),
    )
    .unwrap();
    assert!(slam(&["info", s(&d)]).status.success());
    let len = std::fs::metadata(&jpg).unwrap().len() as usize;
    truncate(&jpg, len * 2 / 3);
    let e = every_reader_fails(&d, &format!("error: {}: bad JPEG: ", jpg.display()));
    assert!(
        e.ends_with(
            "(expected a complete, uncorrupted JPEG image) (frame 1, t = 0.033333, listed at rgb.txt:5)"
        ),
        "{e}"
    );
    jpeg(&jpg, 160, 120);
    corrupt(&jpg, len / 2, 64);
    every_reader_fails(&d, &format!("error: {}: bad JPEG: ", jpg.display()));

    // Not an image at all, and an empty file.
    let d = copy_dir(&seq, &dir.join("not-an-image"));
    let rgb = files(&d, "rgb")[0].clone();
    std::fs::write(&rgb, "hello").unwrap();
    every_reader_fails(
        &d,
        &format!(
            "error: {}: not a PNG or JPEG image (expected the PNG or JPEG signature in its first \
             bytes) (frame 0, t = 0.000000, listed at rgb.txt:4)",
            rgb.display()
        ),
    );
    std::fs::write(&rgb, "").unwrap();
    every_reader_fails(
        &d,
        &format!(
            "error: {}: empty file, expected a PNG or JPEG image (frame 0",
            rgb.display()
        ),
    );
}

#[test]
fn a_depth_png_of_the_wrong_bit_depth_or_kind_says_what_was_expected() {
    let (dir, seq) = sequence("bad-depth-kind");
    let d = copy_dir(&seq, &dir.join("depth8"));
    let depth = files(&d, "depth")[1].clone();
    for (color, bits, found) in [
        (
            png::ColorType::Grayscale,
            png::BitDepth::Eight,
            "an 8-bit gray PNG",
        ),
        (
            png::ColorType::Rgb,
            png::BitDepth::Eight,
            "an 8-bit RGB PNG",
        ),
        (
            png::ColorType::Rgb,
            png::BitDepth::Sixteen,
            "a 16-bit RGB PNG",
        ),
    ] {
        png(&depth, 160, 120, color, bits);
        every_reader_fails(
            &d,
            &format!(
                "error: {}: expected a 16-bit gray PNG depth image, found {found} (frame 1, t = \
                 0.033333, listed at depth.txt:5)",
                depth.display()
            ),
        );
    }
    jpeg(&depth, 160, 120);
    every_reader_fails(
        &d,
        &format!(
            "error: {}: expected a 16-bit gray PNG depth image, found a JPEG (frame 1",
            depth.display()
        ),
    );
    // A 16-bit colour image is no colour image either.
    let d = copy_dir(&seq, &dir.join("rgb16"));
    let rgb = files(&d, "rgb")[0].clone();
    png(&rgb, 160, 120, png::ColorType::Rgb, png::BitDepth::Sixteen);
    every_reader_fails(
        &d,
        &format!(
            "error: {}: expected an 8-bit gray or colour image, found a 16-bit RGB PNG (frame 0",
            rgb.display()
        ),
    );
}

#[test]
fn a_missing_frame_file_stops_every_reader() {
    let (dir, seq) = sequence("missing-frame");
    let d = copy_dir(&seq, &dir.join("no-rgb"));
    let rgb = files(&d, "rgb")[2].clone();
    std::fs::remove_file(&rgb).unwrap();
    every_reader_fails(
        &d,
        &format!(
            "error: {}: not found, expected the image of this frame (frame 2, t = \
             0.066667, listed at rgb.txt:6)",
            rgb.display()
        ),
    );
    // With two bad frames, the first in frame order is reported, however many threads check.
    std::fs::remove_file(files(&d, "rgb")[1].clone()).unwrap();
    let ds = Dataset::open(&d).unwrap();
    for threads in 1..=4 {
        let mut seen = 0;
        let e = ds.check_frames(threads, &mut |i, _| seen = seen.max(i));
        let e = e.unwrap_err().to_string();
        assert!(
            e.contains("(frame 1, t = 0.033333, listed at rgb.txt:5)"),
            "{threads}: {e}"
        );
        assert!(seen <= 1, "{threads}: {seen} frames said to be checked");
    }
    let d = copy_dir(&seq, &dir.join("no-depth"));
    let depth = files(&d, "depth")[1].clone();
    std::fs::remove_file(&depth).unwrap();
    every_reader_fails(
        &d,
        &format!(
            "error: {}: not found, expected the depth image of this frame (frame 1, t = \
             0.033333, listed at depth.txt:5)",
            depth.display()
        ),
    );
    // `slam info --lists-only` summarises the lists without reading the frames.
    let o = slam(&["info", s(&d), "--lists-only"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("frames            3 (3 with depth)"));
}

#[test]
fn a_colour_image_of_another_size_than_its_depth_names_both_files_and_sizes() {
    let (dir, seq) = sequence("colour-size");
    let d = copy_dir(&seq, &dir.join("small-rgb"));
    let rgb = files(&d, "rgb")[1].clone();
    let depth = files(&d, "depth")[1].clone();
    png(&rgb, 80, 60, png::ColorType::Rgb, png::BitDepth::Eight);
    // `slam map --gt-poses` colours its cloud from this image: all three say the same.
    every_reader_fails(
        &d,
        &format!(
            "error: {}: image is 80x60, expected 160x120 as the camera says (camera from \
             camera.txt), like its depth image {} (160x120) (frame 1, t = 0.033333, listed at \
             rgb.txt:5)",
            rgb.display(),
            depth.display()
        ),
    );
    let o = slam(&[
        "map",
        s(&d),
        "--gt-poses",
        "--cloud",
        s(&dir.join("c.ply")),
        "--out",
        s(&dir.join("c.bt")),
    ]);
    assert!(error_line(&o, "map --cloud").contains("image is 80x60, expected 160x120"));
    assert!(!dir.join("c.ply").exists());
}

#[test]
fn frame_lists_with_garbage_or_disorder_are_errors_naming_file_and_line() {
    let (dir, seq) = sequence("bad-lists");
    let rgb_txt = std::fs::read_to_string(seq.join("rgb.txt")).unwrap();
    let depth_txt = std::fs::read_to_string(seq.join("depth.txt")).unwrap();
    let open = |d: &Path| error_line(&slam(&["info", s(d)]), "info");
    let d = copy_dir(&seq, &dir.join("lists"));
    let cases: [(&str, String, String); 6] = [
        // A garbage line after the data started.
        (
            "rgb.txt",
            rgb_txt.replace("0.033333 rgb/", "O.O33333 rgb/"),
            "rgb.txt:5: expected a timestamp in seconds as the first field, found `O.O33333 rgb/0.033333.png`".into(),
        ),
        // A timestamp alone.
        (
            "rgb.txt",
            rgb_txt.replace("0.033333 rgb/0.033333.png", "0.033333"),
            "rgb.txt:5: expected `timestamp filename` (2 fields), found `0.033333`".into(),
        ),
        // A file name with a space in it (TUM lists split on spaces).
        (
            "rgb.txt",
            rgb_txt.replace("rgb/0.033333.png", "rgb/my frame.png"),
            "rgb.txt:5: expected `timestamp filename` (2 fields), found `0.033333 rgb/my frame.png`".into(),
        ),
        // Out of order.
        (
            "rgb.txt",
            rgb_txt.replace("0.066667 rgb/", "0.016667 rgb/"),
            "rgb.txt:6: expected a timestamp later than 0.033333 of line 5 (frames are listed in time order), found `0.016667 rgb/0.066667.png`".into(),
        ),
        // A timestamp twice.
        (
            "depth.txt",
            depth_txt.replace("0.066667 depth/", "0.033333 depth/"),
            "depth.txt:6: expected a timestamp later than 0.033333 of line 5 (frames are listed in time order), found `0.033333 depth/0.066667.png`".into(),
        ),
        // Ground truth: a broken row.
        (
            "groundtruth.txt",
            std::fs::read_to_string(seq.join("groundtruth.txt"))
                .unwrap()
                .replace("\n0.033333 ", "\n0.033333 x"),
            "groundtruth.txt:3: expected a number in field 2 of 8 fields".into(),
        ),
    ];
    for (file, text, expected) in cases {
        std::fs::write(d.join(file), &text).unwrap();
        let e = open(&d);
        let want = format!("error: {}", d.join(&expected).display());
        assert!(e.starts_with(&want), "{e}\nexpected: {want}");
        let run = slam(&["run", s(&d), "--out", s(&dir.join("out"))]);
        assert_eq!(error_line(&run, "run"), e);
        std::fs::copy(seq.join(file), d.join(file)).unwrap();
    }
    // Comments, blank lines and a header line that lost its `#` are fine (the last with a
    // warning).
    std::fs::write(
        d.join("rgb.txt"),
        format!(
            "timestamp filename\n\n{}\n# the end\n\n",
            rgb_txt.replace('\n', "\n  \n")
        ),
    )
    .unwrap();
    let o = slam(&["info", s(&d)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("rgb.txt:1: header line without `#` skipped"));
    assert!(String::from_utf8_lossy(&o.stdout).contains("frames            3 (3 with depth)"));
}

#[test]
fn a_hundred_megabyte_line_gives_a_short_message() {
    let (dir, seq) = sequence("long-line");
    let d = copy_dir(&seq, &dir.join("long"));
    let long = "a".repeat(100 << 20);
    let bt = dir.join("m.bt");
    let rgb_txt = std::fs::read_to_string(seq.join("rgb.txt")).unwrap();
    // As a file name, and as garbage in the middle of the list.
    for (text, expected) in [
        (
            rgb_txt.replace("rgb/0.000000.png", &format!("rgb/{long}.png")),
            "aaa.png: File name too long (os error 36) (frame 0, t = 0.000000, listed at rgb.txt:4)",
        ),
        (
            rgb_txt.replace("0.033333 rgb/", &format!("{long} rgb/")),
            "aa rgb/0.033333.png`",
        ),
    ] {
        std::fs::write(d.join("rgb.txt"), text).unwrap();
        // The file name goes through the frame reader of each command; the list is read by
        // the same code for all of them.
        let cmds: &[&str] = if expected.starts_with("aaa.png") {
            &["info", "run", "map"]
        } else {
            &["info"]
        };
        for &cmd in cmds {
            let mut args = vec![cmd, s(&d)];
            if cmd == "map" {
                args.extend(["--gt-poses", "--out", s(&bt)]);
            }
            let o = slam(&args);
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(1), "{cmd}: {}", &err[..err.len().min(500)]);
            assert!(err.len() < 1000, "{cmd}: {} bytes", err.len());
            assert!(err.contains("...") && err.trim_end().ends_with(expected), "{cmd}: {err}");
        }
    }
}

#[test]
fn a_byte_order_mark_is_stripped_from_every_text_file() {
    let (dir, seq) = sequence("bom");
    let d = copy_dir(&seq, &dir.join("bom"));
    for file in ["rgb.txt", "depth.txt", "groundtruth.txt", "camera.txt"] {
        let text = std::fs::read_to_string(d.join(file)).unwrap();
        // Without the comments, so that the mark sits before a line that counts.
        let text: String = text
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| format!("{l}\n"))
            .collect();
        std::fs::write(d.join(file), format!("\u{feff}{text}")).unwrap();
    }
    let ds = Dataset::open(&d).unwrap();
    assert_eq!(ds.len(), 3);
    assert!(ds.warnings.is_empty(), "{:?}", ds.warnings);
    assert_eq!(ds.frames.iter().filter(|f| f.depth.is_some()).count(), 3);
    assert_eq!(ds.ground_truth.len(), 3);
    assert_eq!(ds.camera.width, 160);
    let o = slam(&["run", s(&d), "--out", s(&dir.join("out"))]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(out.contains("frames            3 ("), "{out}");
    assert!(!out.contains("no ground truth"), "{out}");
}

#[test]
fn camera_files_with_a_key_twice_or_values_out_of_range_are_errors_naming_the_line() {
    let (dir, seq) = sequence("bad-camera");
    let d = copy_dir(&seq, &dir.join("cam"));
    let good = std::fs::read_to_string(seq.join("camera.txt")).unwrap();
    for (edit, expected) in [
        (
            good.replace("fy 131.25\n", "fy 131.25\nfx 120\n"),
            "camera.txt:6: expected each key once, but `fx` was given on line 4, found `fx 120`",
        ),
        (
            good.replace("cx 79.5", "cx 320"),
            "camera.txt:6: expected a principal point inside the image: `cx` from 0 to the width 160, found `cx 320`",
        ),
        (
            good.replace("cy 59.5", "cy -1"),
            "camera.txt:7: expected a principal point inside the image: `cy` from 0 to the height 120, found `cy -1`",
        ),
        (
            good.replace("fy 131.25", "fy 0"),
            "camera.txt:5: expected a positive `fy`, found `fy 0`",
        ),
        (
            good.replace("fx 131.25", "fx inf"),
            "camera.txt:4: expected a finite number after `fx`, found `fx inf`",
        ),
        (
            good.replace("width 160", "width 100000000"),
            "camera.txt:2: expected a whole number of pixels from 1 to 4096, found `width 100000000`",
        ),
        (
            good.replace("depth_factor 5000", "depth_factor -5000"),
            "camera.txt:13: expected a positive `depth_factor`, found `depth_factor -5000`",
        ),
    ] {
        std::fs::write(d.join("camera.txt"), &edit).unwrap();
        let want = format!("error: {}", d.join(expected).display());
        // `slam info` refuses what `slam run` refuses, with the same message.
        let info = error_line(&slam(&["info", s(&d)]), "info");
        assert_eq!(info, want);
        let run = slam(&["run", s(&d), "--out", s(&dir.join("out"))]);
        assert_eq!(error_line(&run, "run"), want);
    }
    // The same checks for a camera given with --camera, and for one set in code.
    let file = dir.join("wide.cam");
    std::fs::write(&file, good.replace("cx 79.5", "cx 1e9")).unwrap();
    let e = error_line(&slam(&["info", s(&seq), "--camera", s(&file)]), "--camera");
    assert!(e.starts_with(&format!(
        "error: {}:6: expected a principal point",
        file.display()
    )));
    let mut cam = Camera::read(&seq.join("camera.txt")).unwrap();
    cam.cx = -3.0;
    let ds = Dataset::open(&seq).unwrap().with_camera(cam, "code");
    let e = ds.check_frames(2, &mut |_, _| {}).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "{}: the camera (from code) cannot be used: expected a principal point inside the image: `cx` from 0 to the width 160",
            seq.display()
        )
    );
}

#[test]
fn empty_folders_and_lists_are_errors_naming_them() {
    let dir = common::scratch("empty-folders");
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let out = dir.join("out");
    for args in [
        vec!["info", s(&empty)],
        vec!["run", s(&empty), "--out", s(&out)],
        vec!["map", s(&empty), "--out", s(&dir.join("m.bt"))],
    ] {
        let e = error_line(&slam(&args), args[0]);
        assert!(
            e.starts_with(&format!(
                "error: {}: no dataset found: expected rgb.txt (TUM RGB-D)",
                empty.display()
            )),
            "{e}"
        );
    }
    std::fs::write(empty.join("rgb.txt"), "# color images\n\n").unwrap();
    let e = error_line(&slam(&["info", s(&empty)]), "info");
    assert_eq!(
        e,
        format!(
            "error: {}: no image listed (expected lines `timestamp filename`)",
            empty.join("rgb.txt").display()
        )
    );
    let kitti = dir.join("kitti");
    std::fs::create_dir_all(kitti.join("image_0")).unwrap();
    std::fs::write(kitti.join("times.txt"), "0.0\n").unwrap();
    let e = error_line(&slam(&["info", s(&kitti)]), "info");
    assert_eq!(
        e,
        format!(
            "error: {}: no PNG image (expected NNNNNN.png files)",
            kitti.join("image_0").display()
        )
    );
    assert!(!out.exists());
}

/// A KITTI folder of 3 gray 160x120 frames, with calibration and poses.
fn kitti(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir.join("image_0")).unwrap();
    for i in 0..3 {
        png(
            &dir.join(format!("image_0/{i:06}.png")),
            160,
            120,
            png::ColorType::Grayscale,
            png::BitDepth::Eight,
        );
    }
    std::fs::write(dir.join("times.txt"), "# times\n0.0\n0.1\n0.2\n").unwrap();
    std::fs::write(dir.join("calib.txt"), "P0: 100 0 80 0 0 100 60 0 0 0 1 0\n").unwrap();
    std::fs::write(
        dir.join("poses.txt"),
        "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0.1 0 1 0 0 0 0 1 0\n1 0 0 0.2 0 1 0 0 0 0 1 0\n",
    )
    .unwrap();
    dir.to_path_buf()
}

#[test]
fn kitti_folders_with_bad_images_lists_or_a_gap_are_errors() {
    let dir = common::scratch("bad-kitti-files");
    let k = kitti(&dir.join("k"));
    let o = slam(&["info", s(&k)]);
    assert!(o.status.success(), "{}", stderr(&o));

    // A truncated image: `slam info` and the frame reader stop on it.
    let img = k.join("image_0/000001.png");
    truncate(&img, 60);
    let e = error_line(&slam(&["info", s(&k)]), "info");
    assert!(
        e.starts_with(&format!("error: {}: bad PNG: ", img.display()))
            && e.ends_with("(frame 1, t = 0.100000, listed at times.txt:3)"),
        "{e}"
    );
    let ds = Dataset::open(&k).unwrap();
    assert_eq!(
        format!("error: {}", ds.load_frame(1, false).unwrap_err()),
        e
    );

    // A missing image in the middle: the later ones would take the wrong times and poses.
    std::fs::remove_file(&img).unwrap();
    let e = error_line(&slam(&["info", s(&k)]), "info");
    assert_eq!(
        e,
        format!(
            "error: {}: not found, expected the images of image_0/ numbered without a gap from \
             000000.png (this is frame 1), but 000002.png comes next",
            img.display()
        )
    );
    png(
        &img,
        160,
        120,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
    );

    // An image of another size than the first (which gave the camera its size).
    png(
        &img,
        80,
        120,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
    );
    let e = error_line(&slam(&["info", s(&k)]), "info");
    assert!(
        e.contains(
            "image is 80x120, expected 160x120 as the camera says (camera from calib.txt (P0))"
        ),
        "{e}"
    );
    png(
        &img,
        160,
        120,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
    );

    // Garbage in times.txt and poses.txt, a time out of order, a principal point outside.
    for (file, text, expected) in [
        (
            "times.txt",
            "0.0\n0.1 s\n0.2\n",
            "times.txt:2: expected one time in seconds, found `0.1 s`",
        ),
        (
            "times.txt",
            "\u{feff}0.0\n0.2\n0.1\n",
            "times.txt:3: expected a time later than 0.2 of line 2, found `0.1`",
        ),
        (
            "poses.txt",
            "1 0 0 0 0 1 0 0 0 0 1 0\nthe end\n",
            "poses.txt:2: expected 12 numbers (a 3x4 pose matrix, row-major), found `the end`",
        ),
        (
            "calib.txt",
            "P0: 100 0 640 0 0 100 60 0 0 0 1 0\n",
            "calib.txt:1: expected P0 of a camera for the 160x120 images of image_0/, with a principal point inside the image: `cx` from 0 to the width 160",
        ),
    ] {
        let good = std::fs::read_to_string(k.join(file)).unwrap();
        std::fs::write(k.join(file), text).unwrap();
        let e = error_line(&slam(&["info", s(&k)]), file);
        let want = format!("error: {}", k.join(expected).display());
        assert!(e.starts_with(&want), "{e}\nexpected: {want}");
        std::fs::write(k.join(file), good).unwrap();
    }
}

/// A 7-Scenes folder of 3 frames: colour JPEG 160x120, 16-bit depth, poses, intrinsics.
fn seven_scenes(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    for i in 0..3 {
        jpeg(&dir.join(format!("frame-{i:06}.color.jpg")), 160, 120);
        png(
            &dir.join(format!("frame-{i:06}.depth.png")),
            160,
            120,
            png::ColorType::Grayscale,
            png::BitDepth::Sixteen,
        );
        std::fs::write(
            dir.join(format!("frame-{i:06}.pose.txt")),
            format!("1 0 0 {i}\n0 1 0 0\n0 0 1 0\n0 0 0 1\n"),
        )
        .unwrap();
    }
    std::fs::write(
        dir.join("camera-intrinsics.txt"),
        "100 0 80\n0 100 60\n0 0 1\n",
    )
    .unwrap();
    dir.to_path_buf()
}

#[test]
fn seven_scenes_folders_with_bad_frames_stop_every_reader() {
    let dir = common::scratch("bad-7scenes-files");
    let d = seven_scenes(&dir.join("s"));
    let o = slam(&["info", s(&d)]);
    assert!(o.status.success(), "{}", stderr(&o));

    // A truncated colour JPEG.
    let jpg = d.join("frame-000001.color.jpg");
    let len = std::fs::metadata(&jpg).unwrap().len() as usize;
    truncate(&jpg, len / 2);
    let e = every_reader_fails(&d, &format!("error: {}: bad JPEG: ", jpg.display()));
    assert!(e.ends_with("(frame 1, t = 0.033333)"), "{e}");
    jpeg(&jpg, 160, 120);

    // A missing depth image, and an 8-bit one.
    let depth = d.join("frame-000002.depth.png");
    std::fs::remove_file(&depth).unwrap();
    every_reader_fails(
        &d,
        &format!(
            "error: {}: not found, expected the depth image of this frame (frame 2, t = 0.066667)",
            depth.display()
        ),
    );
    png(
        &depth,
        160,
        120,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
    );
    every_reader_fails(
        &d,
        &format!(
            "error: {}: expected a 16-bit gray PNG depth image, found an 8-bit gray PNG (frame 2, t = 0.066667)",
            depth.display()
        ),
    );
    png(
        &depth,
        160,
        120,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
    );

    // Garbage in a pose file, intrinsics with the principal point outside the image.
    std::fs::write(
        d.join("frame-000001.pose.txt"),
        "1 0 0 0\n0 1 0 0\nx\n0 0 0 1\n",
    )
    .unwrap();
    let e = error_line(&slam(&["info", s(&d)]), "pose");
    assert_eq!(
        e,
        format!(
            "error: {}:3: expected 4 numbers (row 3 of a 4x4 matrix), found `x`",
            d.join("frame-000001.pose.txt").display()
        )
    );
    std::fs::write(
        d.join("frame-000001.pose.txt"),
        "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n",
    )
    .unwrap();
    std::fs::write(
        d.join("camera-intrinsics.txt"),
        "100 0 80\n0 100 480\n0 0 1\n",
    )
    .unwrap();
    let e = error_line(&slam(&["info", s(&d)]), "intrinsics");
    assert_eq!(
        e,
        format!(
            "error: {}: expected the intrinsics of a camera for the 160x120 colour images, with a principal point inside the image: `cy` from 0 to the height 120",
            d.join("camera-intrinsics.txt").display()
        )
    );
}
