//! The RGB-D tracker on a synthetic sequence with exact ground truth (the renderer's
//! `room-static` preset at 320x240): every frame must keep a pose, and the trajectory must
//! follow the ground truth closely. The tracker's world is its first camera; the estimate is
//! mapped into the ground-truth frame by the first ground-truth pose (no fitting).

use std::time::Instant;

use slam::platform::image::to_gray;
use slam::platform::synth::scene::Scene;
use slam::platform::synth::{Scratch, Synthesizer};
use slam::slam_core::image::Copied;
use slam::slam_core::tracking::tracker_pixel_bytes;
use slam::slam_core::{
    Clock, DepthView, Frame, ImageView, PinholeCamera, Tracker, TrackerConfig, TrackerResources,
    TrackingState,
};

struct HostClock(Instant);

impl Clock for HostClock {
    fn now_ns(&mut self) -> u64 {
        self.0.elapsed().as_nanos() as u64
    }
}

/// Tracks `frames` frames of `preset` (seed `seed`, `w x h`) and returns, per frame, the
/// state and the position error in metres (the estimate mapped into the ground-truth frame by
/// the first ground-truth pose), and the keyframe count.
fn track_preset(
    preset: &str,
    seed: u64,
    (w, h): (usize, usize),
    frames: usize,
) -> (Vec<(TrackingState, Option<f64>)>, usize) {
    let scene = Scene::preset(preset).expect("preset");
    let synth = Synthesizer::new(scene, Some(w as u32), Some(h as u32), seed, None).expect("scene");
    let c = &synth.camera;
    let camera = PinholeCamera::new(c.fx as f32, c.fy as f32, c.cx as f32, c.cy as f32);
    let factor = c.depth_factor.round() as u16;
    let cfg = TrackerConfig::new(w, h);
    let pixels = vec![0u8; tracker_pixel_bytes::<Copied>(w, h, &cfg.pyramid)];
    let mut resources = Box::new(TrackerResources::<500, 4, 4096, _>::with_pixels(pixels));
    let mut tracker: Tracker<'_, 500, 4, 4096> =
        Tracker::new(&mut resources, cfg, camera).expect("tracker");
    let mut scratch = Scratch::default();
    let mut clock = HostClock(Instant::now());
    let gt0 = synth.pose(0);
    let mut keyframes = 0;
    let mut out = Vec::new();
    for i in 0..frames {
        let f = synth.frame(i, &mut scratch);
        let gray = to_gray(&f.rgb, 3);
        let img = ImageView::packed(&gray, w, h).unwrap();
        let depth = DepthView::new(&f.depth, w, h, w, factor, None).unwrap();
        let o = tracker
            .process(&Frame::new(img, Some(depth)), &mut clock)
            .unwrap();
        keyframes += usize::from(o.keyframe);
        let error = o.world_from_camera.map(|pose| {
            let t = pose.translation;
            let est =
                gt0.transform_point(&nalgebra::Point3::new(t.x as f64, t.y as f64, t.z as f64));
            (est.coords - synth.pose(i).translation.vector).norm()
        });
        out.push((o.state, error));
    }
    (out, keyframes)
}

#[test]
fn room_static_is_tracked_without_loss() {
    let frames = 90;
    let (per_frame, keyframes) = track_preset("room-static", 1, (320, 240), frames);
    let mut sq = 0.0;
    let mut worst: f64 = 0.0;
    for (i, (state, error)) in per_frame.iter().enumerate() {
        assert!(
            matches!(state, TrackingState::Tracking),
            "frame {i}: state {state:?}"
        );
        let e = error.expect("a tracked frame has a pose");
        sq += e * e;
        worst = worst.max(e);
    }
    let rmse = (sq / frames as f64).sqrt();
    println!("room-static 320x240, {frames} frames: ATE RMSE {:.4} m, max {:.4} m, {keyframes} keyframes", rmse, worst);
    assert!(rmse < 0.03, "ATE RMSE {rmse} m");
}

/// `corridor-fast` seed 3 starts with 4 cm and 2 degrees per frame past a checkerboard: with
/// "no motion" as the first frame's prediction, the flow locked one checker period off and
/// every pose after was 25-29 cm per frame wrong (ATE 64 cm over 300 frames at 640x480). The
/// reference prior (descriptor matches to the first keyframe) starts the flow right.
#[test]
fn a_fast_first_motion_over_a_checkerboard_is_tracked() {
    let (per_frame, _) = track_preset("corridor-fast", 3, (320, 240), 12);
    for (i, (state, error)) in per_frame.iter().enumerate() {
        let e = error.unwrap_or_else(|| panic!("frame {i}: no pose, state {state:?}"));
        println!("corridor-fast seed 3, frame {i}: error {e:.4} m");
        assert!(e < 0.05, "frame {i}: position error {e:.3} m");
    }
}
