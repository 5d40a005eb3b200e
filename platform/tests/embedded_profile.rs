//! `slam run --profile embedded` is the firmware's tracker: on a 640x480 synthetic sequence,
//! the run gives, frame for frame, what the firmware's in-place `EmbeddedTracker` gives on the
//! same frames halved here by a plain reference (2x2 means, depth averaged only on smooth
//! blocks, intrinsics halved about pixel centres).

mod common;

use platform::dataset::Dataset;
use platform::profile::Profile;
use platform::run::{run_dataset, RunOptions};
use slam_core::image::{DepthView, Frame, ImageView};
use slam_core::tracking::embedded::{embedded_config, EmbeddedResources, EmbeddedTracker};
use slam_core::{NoClock, PinholeCamera};

/// 2x2 means of a gray image, written out per pixel (the reference for `halve_gray`).
fn reference_gray(g: &[u8], w: usize, h: usize) -> Vec<u8> {
    let mut out = vec![0u8; (w / 2) * (h / 2)];
    for y in 0..h / 2 {
        for x in 0..w / 2 {
            let at = |dx: usize, dy: usize| u32::from(g[(2 * y + dy) * w + 2 * x + dx]);
            let s = at(0, 0) + at(1, 0) + at(0, 1) + at(1, 1);
            out[y * (w / 2) + x] = ((s + 2) / 4) as u8;
        }
    }
    out
}

/// Depth in mm halved: the mean of the valid samples of a block whose spread is within 3%.
fn reference_depth(d: &[u16], w: usize, h: usize) -> Vec<u16> {
    let mut out = vec![0u16; (w / 2) * (h / 2)];
    for y in 0..h / 2 {
        for x in 0..w / 2 {
            let v: Vec<u32> = [(0, 0), (1, 0), (0, 1), (1, 1)]
                .iter()
                .map(|&(dx, dy)| u32::from(d[(2 * y + dy) * w + 2 * x + dx]))
                .filter(|&v| v > 0)
                .collect();
            if v.is_empty() {
                continue;
            }
            let (lo, hi) = (*v.iter().min().unwrap(), *v.iter().max().unwrap());
            if f64::from(hi - lo) <= 0.03 * f64::from(lo) {
                let n = v.len() as u32;
                out[y * (w / 2) + x] = ((v.iter().sum::<u32>() + n / 2) / n) as u16;
            }
        }
    }
    out
}

#[test]
fn the_embedded_profile_is_the_firmware_tracker_on_halved_frames() {
    let dir = common::scratch("embedded-profile");
    let seq = common::room_static(&dir.join("seq"), 40, None);
    let dataset = Dataset::open(&seq).unwrap();
    assert_eq!((dataset.camera.width, dataset.camera.height), (640, 480));
    // The firmware runs the tracker alone: no back end.
    let options = RunOptions {
        profile: Profile::Embedded,
        backend: None,
        ..RunOptions::default()
    };
    let summary = run_dataset(&dataset, &options, &mut |_, _| {}).unwrap();
    assert_eq!(summary.frames.len(), 40);

    // The firmware's tracker, reading the reference-halved frames in place.
    let (w, h) = (640usize, 480usize);
    let mut frames = Vec::new();
    for i in 0..40 {
        let f = dataset.load_frame(i, true).unwrap();
        let mut mm = Vec::new();
        platform::mapping::depth_mm(f.depth.as_ref().unwrap(), &mut mm);
        frames.push((
            reference_gray(&f.gray.data, w, h),
            reference_depth(&mm, w, h),
        ));
    }
    let c = &dataset.camera;
    let camera = PinholeCamera::new(
        (c.fx / 2.0) as f32,
        (c.fy / 2.0) as f32,
        ((c.cx + 0.5) / 2.0 - 0.5) as f32,
        ((c.cy + 0.5) / 2.0 - 0.5) as f32,
    );
    let mut resources = Box::new(EmbeddedResources::new());
    let mut tracker = EmbeddedTracker::new(&mut resources, embedded_config(), camera).unwrap();
    let mut posed = 0;
    for (i, (gray, depth)) in frames.iter().enumerate() {
        let img = ImageView::packed(gray, 320, 240).unwrap();
        let d = DepthView::new(depth, 320, 240, 320, 1000, None).unwrap();
        let out = tracker
            .process(Frame::new(img, Some(d)), &mut NoClock)
            .unwrap();
        let rec = &summary.frames[i].output;
        assert_eq!(out.state, rec.state, "frame {i}: state");
        assert_eq!(out.counts, rec.counts, "frame {i}: stage counts");
        assert_eq!(out.keyframe, rec.keyframe, "frame {i}: keyframe");
        assert_eq!(
            out.world_from_camera, rec.world_from_camera,
            "frame {i}: pose"
        );
        posed += usize::from(out.world_from_camera.is_some());
    }
    assert!(posed >= 38, "only {posed} of 40 frames posed");
    let ate = summary.report.as_ref().unwrap().ate.stats.rmse;
    assert!(ate < 0.05, "embedded profile ATE {ate} m on room-static");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_embedded_profile_refuses_other_sizes() {
    let dir = common::scratch("embedded-profile-size");
    let seq = common::room_static(&dir.join("seq"), 3, Some((400, 300)));
    let dataset = Dataset::open(&seq).unwrap();
    // The firmware runs the tracker alone: no back end.
    let options = RunOptions {
        profile: Profile::Embedded,
        backend: None,
        ..RunOptions::default()
    };
    let e = run_dataset(&dataset, &options, &mut |_, _| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("400x300") && e.contains("320x240"), "{e}");
    let o = common::slam(&[
        "run",
        "--dataset",
        &seq.display().to_string(),
        "--profile",
        "embedded",
        "--out",
        &dir.join("out").display().to_string(),
    ]);
    assert!(!o.status.success());
    assert!(
        common::stderr(&o).contains("400x300"),
        "{}",
        common::stderr(&o)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
