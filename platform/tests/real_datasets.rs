//! The real KITTI, TUM fr3 and 7-Scenes folders in `../shared/data`: counts, stamps,
//! intrinsics, pixels and depth in metres (reference pixel values read with Pillow).

mod common;

use platform::dataset::{Dataset, Layout};
use platform::eval::{ate, AteOptions};
use platform::image::load_gray;
use platform::trajectory::Trajectory;

#[test]
fn kitti07_reads_images_times_calibration_and_poses() {
    let Some(dir) = common::shared("kitti07") else {
        return;
    };
    let d = Dataset::open(&dir).unwrap();
    assert_eq!(d.layout, Layout::Kitti);
    assert_eq!(d.len(), 80);
    assert!(d.warnings.is_empty(), "{:?}", d.warnings);
    assert_eq!(d.frames[1].stamp, 0.1038752);
    let c = d.camera;
    assert_eq!((c.width, c.height), (1226, 370));
    assert_eq!(
        (c.fx, c.fy, c.cx, c.cy),
        (707.0912, 707.0912, 601.8873, 183.1104)
    );
    assert!(!c.is_distorted());
    assert_eq!(d.ground_truth.len(), 80);
    // poses.txt (read here) and the TUM copy groundtruth.txt describe the same trajectory; the
    // copy's quaternions differ from the matrices by up to 1.4e-4 rad (0.008 degrees, checked with scipy).
    let tum = Trajectory::read_tum(&dir.join("groundtruth.txt")).unwrap();
    for (a, b) in d.ground_truth.poses.iter().zip(&tum.poses) {
        assert!((a.stamp - b.stamp).abs() < 1e-6);
        assert!((a.pose.translation.vector - b.pose.translation.vector).norm() < 1e-6);
        assert!(
            a.pose.rotation.angle_to(&b.pose.rotation) < 1.5e-4,
            "{} {:?} {:?}",
            a.stamp,
            a.pose.rotation,
            b.pose.rotation
        );
    }
    let frame = d.frames().next().unwrap().unwrap();
    assert_eq!((frame.gray.width, frame.gray.height), (1226, 370));
    assert!(frame.depth.is_none());
    assert_eq!(frame.gray.get(320, 240), Some(15));
    assert_eq!(frame.gray.get(600, 300), Some(104));
    let sum: u64 = frame.gray.data.iter().map(|&v| v as u64).sum();
    assert_eq!(sum, 40596680);
}

#[test]
fn fr3_walking_frames_decode_to_gray_and_metric_depth() {
    let Some(dir) = common::shared("tum_fr3_walking_xyz_frames") else {
        return;
    };
    let d = Dataset::open(&dir).unwrap();
    assert_eq!(d.len(), 3);
    assert_eq!(d.camera.fx, 535.4);
    assert_eq!(d.camera.fy, 539.2);
    assert_eq!(d.ground_truth.len(), 2884);
    let frames: Vec<_> = d.frames().collect::<Result<_, _>>().unwrap();
    assert_eq!(frames[0].stamp, 1341846313.592026);
    assert!(frames[2].depth.is_none());
    let g = &frames[0].gray;
    // OpenCV's integer luma computed independently from Pillow's RGB pixels.
    assert_eq!(g.get(320, 240), Some(129));
    assert_eq!(g.get(100, 100), Some(159));
    assert_eq!(g.get(0, 0), Some(251));
    let sum: u64 = g.data.iter().map(|&v| v as u64).sum();
    assert_eq!(sum, 34422493);
    let depth = frames[0].depth.as_ref().unwrap();
    assert_eq!(depth.get(320, 240), Some((15745.0f64 / 5000.0) as f32));
    assert_eq!(depth.get(600, 400), Some((16825.0f64 / 5000.0) as f32));
    assert_eq!(depth.get(0, 0), Some(0.0));
    assert!((depth.valid_fraction() - (1.0 - 0.2940266927083333)).abs() < 1e-9);
}

#[test]
fn seven_scenes_reads_jpeg_depth_poses_and_intrinsics() {
    let Some(dir) = common::shared("7scenes_redkitchen") else {
        return;
    };
    let d = Dataset::open(&dir).unwrap();
    assert_eq!(d.layout, Layout::SevenScenes);
    assert_eq!(d.len(), 300);
    assert_eq!(d.frames[30].stamp, 1.0);
    assert_eq!(d.frames[299].stamp, 299.0 / 30.0);
    let c = d.camera;
    assert_eq!(
        (c.fx, c.fy, c.cx, c.cy, c.depth_factor),
        (585.0, 585.0, 320.0, 240.0, 1000.0)
    );
    assert_eq!(d.ground_truth.len(), 300);
    let t = d.ground_truth.poses[0].pose.translation.vector;
    assert!((t.x + 0.340_456_34).abs() < 1e-15 && (t.z - 0.296_569_17).abs() < 1e-15);

    let f = d.frames().next().unwrap().unwrap();
    let depth = f.depth.unwrap();
    assert_eq!(depth.get(320, 240), Some(1.382));
    assert_eq!(depth.get(100, 100), Some(2.215));
    assert_eq!(depth.get(600, 400), Some(1.007));
    assert_eq!(depth.get(0, 0), Some(0.0));
    // JPEG decoders may differ by an IDCT rounding: within 2 grey levels of libjpeg's pixels.
    for (x, y, v) in [
        (320, 240, 215i32),
        (100, 100, 50),
        (0, 0, 80),
        (600, 400, 84),
    ] {
        let ours = f.gray.get(x, y).unwrap() as i32;
        assert!((ours - v).abs() <= 2, "pixel ({x}, {y}): {ours} vs {v}");
    }
    let mean = f.gray.data.iter().map(|&v| v as f64).sum::<f64>() / f.gray.data.len() as f64;
    assert!((mean - 112.72353515625).abs() < 0.2, "mean {mean}");
}

#[test]
fn seven_scenes_poses_written_as_tum_evaluate_to_zero() {
    let Some(dir) = common::shared("7scenes_redkitchen") else {
        return;
    };
    let d = Dataset::open(&dir).unwrap();
    let out = common::scratch("7scenes-tum").join("groundtruth.txt");
    d.ground_truth.write_tum(&out).unwrap();
    let back = Trajectory::read_tum(&out).unwrap();
    assert_eq!(back.len(), 300);
    let r = ate(&back, &d.ground_truth, &AteOptions::default()).unwrap();
    assert_eq!(r.stats.count, 300);
    assert!(r.stats.rmse < 1e-8, "{}", r.stats.rmse);
    let r = ate(&back, &back, &AteOptions::default()).unwrap();
    assert!(r.stats.max < 1e-12);
}

#[test]
fn lazy_iteration_decodes_only_what_is_asked() {
    let Some(dir) = common::shared("7scenes_redkitchen") else {
        return;
    };
    let d = Dataset::open(&dir).unwrap();
    let mut it = d.frames().without_depth();
    assert_eq!(it.len(), 300);
    let f = it.nth(150).unwrap().unwrap();
    assert_eq!(f.index, 150);
    assert!(f.depth.is_none());
    assert_eq!(it.len(), 149);
    assert_eq!(load_gray(&d.frames[150].image).unwrap(), f.gray);
}
