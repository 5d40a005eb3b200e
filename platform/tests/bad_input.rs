//! Bad input gets an error or a warning naming the file and line, never a panic: missing files,
//! truncated PNGs, wrong bit depths, timestamps out of order, duplicate stamps, NaN in ground
//! truth.

mod common;

use platform::dataset::Dataset;
use platform::image::{load_depth, load_gray};
use platform::trajectory::Trajectory;

use common::write_png as png;

fn tum_folder(name: &str) -> std::path::PathBuf {
    let dir = common::scratch(name);
    std::fs::create_dir_all(dir.join("rgb")).unwrap();
    std::fs::create_dir_all(dir.join("depth")).unwrap();
    png(
        &dir.join("rgb/1.png"),
        4,
        2,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        &[200; 24],
    );
    png(
        &dir.join("rgb/2.png"),
        4,
        2,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        &[100; 24],
    );
    let depth: Vec<u8> = (0..8u16).flat_map(|v| (v * 1000).to_be_bytes()).collect();
    png(
        &dir.join("depth/1.png"),
        4,
        2,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &depth,
    );
    // An 8-bit "depth" image: the wrong bit depth.
    png(
        &dir.join("depth/2.png"),
        4,
        2,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        &[9; 8],
    );
    std::fs::write(dir.join("rgb.txt"), "# rgb\n1.0 rgb/1.png\n2.0 rgb/2.png\n").unwrap();
    std::fs::write(
        dir.join("depth.txt"),
        "1.001 depth/1.png\n2.001 depth/2.png\n",
    )
    .unwrap();
    dir
}

#[test]
fn frames_decode_and_bad_frames_are_errors_naming_the_file() {
    let dir = tum_folder("bad-frames");
    let d = Dataset::open(&dir).unwrap();
    assert!(d.warnings.iter().any(|w| w.message.contains("ros-default")));
    // The fallback camera is 640x480: these 4x2 images do not fit it.
    let e = d.load_frame(0, true).unwrap_err().to_string();
    assert!(
        e.contains("rgb/1.png: image is 4x2, expected 640x480 as the camera says")
            && e.ends_with("(frame 0, t = 1.000000, listed at rgb.txt:2)"),
        "{e}"
    );
    let camera = platform::dataset::camera::Camera::pinhole(4, 2, 2.0, 2.0, 2.0, 1.0);
    let d = d.with_camera(camera, "test");
    let mut frames = d.frames();
    let f = frames.next().unwrap().unwrap();
    assert_eq!(f.gray.data, vec![200; 8]);
    assert_eq!(f.depth.unwrap().data[3], 3000.0 / 5000.0);
    let e = frames.next().unwrap().unwrap_err().to_string();
    assert!(
        e.contains("depth/2.png") && e.contains("expected a 16-bit gray PNG"),
        "{e}"
    );
    assert!(frames.next().is_none());

    // Truncated PNG.
    let bytes = std::fs::read(dir.join("rgb/1.png")).unwrap();
    std::fs::write(dir.join("rgb/1.png"), &bytes[..bytes.len() - 20]).unwrap();
    let e = d.load_frame(0, false).unwrap_err().to_string();
    assert!(e.contains("rgb/1.png: bad PNG"), "{e}");
    // A missing image.
    std::fs::remove_file(dir.join("rgb/2.png")).unwrap();
    let e = load_gray(&dir.join("rgb/2.png")).unwrap_err().to_string();
    assert!(e.contains("rgb/2.png"), "{e}");
    // A JPEG is not a depth image; random bytes are not an image.
    std::fs::write(dir.join("x.png"), [0xFF, 0xD8, 0xFF, 0xE0, 1, 2, 3]).unwrap();
    assert!(load_depth(&dir.join("x.png"), 5000.0, None).is_err());
    assert!(load_gray(&dir.join("x.png")).is_err());
    std::fs::write(dir.join("y.png"), b"\x89PNG\r\n\x1a\n garbage").unwrap();
    assert!(load_gray(&dir.join("y.png")).is_err());
}

#[test]
fn list_problems_are_errors_or_warnings_with_lines() {
    let dir = tum_folder("bad-lists");
    std::fs::write(
        dir.join("groundtruth.txt"),
        "# gt\n2.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n1.0 1 0 0 0 0 0 1\n3.0 nan 0 0 0 0 0 1\n",
    )
    .unwrap();
    let d = Dataset::open(&dir).unwrap();
    let warnings: Vec<String> = d.warnings.iter().map(|w| w.to_string()).collect();
    let has = |s: &str| warnings.iter().any(|w| w.contains(s));
    assert!(
        has("groundtruth.txt:4: timestamp 1.0 already listed on line 3"),
        "{warnings:?}"
    );
    assert!(has("groundtruth.txt:5: row has NaNs"), "{warnings:?}");
    assert!(
        has("groundtruth.txt:3: timestamps out of order"),
        "{warnings:?}"
    );
    assert_eq!(d.ground_truth.stamps(), vec![1.0, 2.0]);
    assert_eq!(d.ground_truth.poses[0].pose.translation.vector.x, 1.0);

    std::fs::write(dir.join("rgb.txt"), "1.0 rgb/1.png\nrgb/2.png 2.0\n").unwrap();
    let e = Dataset::open(&dir).unwrap_err().to_string();
    assert!(e.contains("rgb.txt:2: expected a timestamp"), "{e}");
    std::fs::write(dir.join("rgb.txt"), "# nothing\n").unwrap();
    let e = Dataset::open(&dir).unwrap_err().to_string();
    assert!(e.contains("no image listed"), "{e}");
    std::fs::write(dir.join("rgb.txt"), [0xFFu8, 0xFE, b'\n']).unwrap();
    let e = Dataset::open(&dir).unwrap_err().to_string();
    assert!(e.contains("rgb.txt:1: expected UTF-8 text"), "{e}");
    let e = Trajectory::read_tum(&dir.join("nope.txt"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("nope.txt"), "{e}");
}

#[test]
fn kitti_and_seven_scenes_problems_are_reported() {
    let dir = common::scratch("bad-kitti");
    std::fs::create_dir_all(dir.join("image_0")).unwrap();
    png(
        &dir.join("image_0/000000.png"),
        2,
        2,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        &[1; 4],
    );
    png(
        &dir.join("image_0/000001.png"),
        2,
        2,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        &[1; 4],
    );
    std::fs::write(dir.join("times.txt"), "0.0\n0.1\n").unwrap();
    std::fs::write(dir.join("calib.txt"), "P0: 1 0 1 0 0 1 1 0 0 0 1\n").unwrap();
    let e = Dataset::open(&dir).unwrap_err().to_string();
    assert!(
        e.contains("calib.txt:1: expected `P0:` followed by 12 numbers"),
        "{e}"
    );
    std::fs::write(dir.join("calib.txt"), "P0: 7 0 1 0 0 7 1 0 0 0 1 0\n").unwrap();
    std::fs::write(dir.join("times.txt"), "0.1\n0.0\n").unwrap();
    let e = Dataset::open(&dir).unwrap_err().to_string();
    assert!(e.contains("times.txt:2: expected a time later"), "{e}");
    std::fs::write(dir.join("times.txt"), "0.0\n0.1\n").unwrap();
    std::fs::write(
        dir.join("poses.txt"),
        "1 0 0 0 0 1 0 0 0 0 1 0\n2 0 0 0 0 1 0 0 0 0 1 0\n",
    )
    .unwrap();
    let e = Dataset::open(&dir).unwrap_err().to_string();
    assert!(e.contains("poses.txt:2: expected a rotation matrix"), "{e}");
    std::fs::write(
        dir.join("poses.txt"),
        "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 5 0 1 0 0 0 0 1 0\n",
    )
    .unwrap();
    let d = Dataset::open(&dir).unwrap();
    assert_eq!(d.ground_truth.poses[1].pose.translation.vector.x, 5.0);

    let dir = common::scratch("bad-7scenes");
    png(
        &dir.join("frame-000000.color.png"),
        2,
        2,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        &[1; 12],
    );
    std::fs::write(
        dir.join("frame-000000.pose.txt"),
        "1 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n",
    )
    .unwrap();
    let e = Dataset::open(&dir).unwrap_err().to_string();
    assert!(
        e.contains("frame-000000.pose.txt:1: expected 4 numbers (row 1 of a 4x4 matrix)"),
        "{e}"
    );
    std::fs::write(
        dir.join("frame-000000.pose.txt"),
        "-inf -inf -inf -inf\n0 1 0 0\n0 0 1 0\n0 0 0 1\n",
    )
    .unwrap();
    let d = Dataset::open(&dir).unwrap();
    assert!(d.ground_truth.is_empty());
    assert!(d.warnings.iter().any(|w| w.message.contains("not finite")));
    assert!(d
        .warnings
        .iter()
        .any(|w| w.message.contains("7-Scenes default")));
}

#[test]
fn a_camera_file_in_the_folder_wins_and_gaps_are_reported() {
    let dir = tum_folder("camera-file");
    let fr2 = platform::dataset::camera::Camera::preset("fr2").unwrap();
    fr2.write(&dir.join("camera.txt")).unwrap();
    std::fs::write(
        dir.join("rgb.txt"),
        "1.0 rgb/1.png\n1.1 rgb/2.png\n1.2 rgb/2.png\n1.9 rgb/2.png\n2.0 rgb/2.png\n",
    )
    .unwrap();
    let d = Dataset::open(&dir).unwrap();
    assert_eq!(d.camera, fr2);
    assert_eq!(d.camera_source, "camera.txt");
    let info = platform::dataset::info::DatasetInfo::of(&d);
    assert_eq!(info.frames, 5);
    assert_eq!(info.gaps.len(), 1);
    assert_eq!(info.gaps[0].after_index, 2);
    assert!((info.gaps[0].seconds - 0.7).abs() < 1e-9);
    assert!((info.rate - 4.0).abs() < 1e-9);
    assert_eq!(info.gt_coverage, 0.0);
    assert!(info.to_string().contains("1 longer than twice the median"));
}

#[test]
fn a_given_camera_wins_over_the_folders_camera_txt() {
    use platform::dataset::camera::Camera;
    use platform::dataset::{Layout, OpenOptions};
    let dir = tum_folder("camera-given");
    let given = |camera: &str| OpenOptions {
        layout: Some(Layout::Tum),
        camera: Some(camera.to_string()),
    };
    let fr3 = Camera::preset("fr3").unwrap();

    // A camera.txt of ours: a preset takes its depth factor, nothing else.
    let mut own = Camera::preset("fr2").unwrap();
    own.depth_factor = 1000.0;
    own.write(&dir.join("camera.txt")).unwrap();
    let d = Dataset::open_with(&dir, &given("fr3")).unwrap();
    assert_eq!(
        d.camera,
        Camera {
            depth_factor: 1000.0,
            ..fr3
        }
    );
    assert_eq!(d.camera_source, "--camera fr3");
    assert!(d.warnings.is_empty(), "{:?}", d.warnings);

    // Another tool's camera.txt: no error; a preset keeps TUM's factor, with a warning.
    let foreign = "fx=525 fy=525 cx=319.5 cy=239.5\n";
    std::fs::write(dir.join("camera.txt"), foreign).unwrap();
    let e = Dataset::open(&dir).unwrap_err().to_string();
    assert!(
        e.ends_with("camera.txt:1: expected `key value`, found `fx=525 fy=525 cx=319.5 cy=239.5`"),
        "{e}"
    );
    let d = Dataset::open_with(&dir, &given("fr3")).unwrap();
    assert_eq!(d.camera, fr3);
    let w = d.warnings.iter().map(|w| w.to_string()).collect::<Vec<_>>();
    assert!(
        w.iter().any(|w| w
            .contains("camera.txt: ignored with --camera fr3, depth factor 5000 assumed: ")
            && w.contains("camera.txt:1: expected `key value`")),
        "{w:?}"
    );

    // A camera file: its own values, depth factor included; the folder's is not read.
    let file = dir.join("mine.cam");
    own.write(&file).unwrap();
    let d = Dataset::open_with(&dir, &given(file.to_str().unwrap())).unwrap();
    assert_eq!(d.camera, own);
    assert!(d.warnings.is_empty(), "{:?}", d.warnings);
}
