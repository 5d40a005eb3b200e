//! Criterion benchmark of whole tracker frames at 640x480: 30 frames of the synthetic
//! `room-static` sequence (rendered once, in memory, by the platform's renderer with seed 1),
//! tracked from a fresh tracker each iteration (the first frame makes the keyframe). Divide
//! by 30 for the time per frame; `slam run` reports the per-frame median and p99 directly.
//!
//! Run: `cargo bench --bench tracker`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use slam::platform::image::to_gray;
use slam::platform::synth::scene::Scene;
use slam::platform::synth::{Scratch, Synthesizer};
use slam::slam_core::image::Copied;
use slam::slam_core::tracking::tracker_pixel_bytes;
use slam::slam_core::{
    DepthView, Frame, ImageView, NoClock, PinholeCamera, Tracker, TrackerConfig, TrackerResources,
};

const W: usize = 640;
const H: usize = 480;
const FRAMES: usize = 30;

fn bench(c: &mut Criterion) {
    let scene = Scene::preset("room-static").expect("preset");
    let synth = Synthesizer::new(scene, Some(W as u32), Some(H as u32), 1, None).expect("scene");
    let cam = &synth.camera;
    let camera = PinholeCamera::new(cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
    let factor = cam.depth_factor.round() as u16;
    let mut scratch = Scratch::default();
    let frames: Vec<(Vec<u8>, Vec<u16>)> = (0..FRAMES)
        .map(|i| {
            let f = synth.frame(i, &mut scratch);
            (to_gray(&f.rgb, 3), f.depth)
        })
        .collect();
    let cfg = TrackerConfig::new(W, H);
    let pixels = vec![0u8; tracker_pixel_bytes::<Copied>(W, H, &cfg.pyramid)];
    let mut resources = Box::new(TrackerResources::<500, 4, 4096, _>::with_pixels(pixels));
    let mut g = c.benchmark_group("tracker/room_static_640x480");
    g.throughput(Throughput::Elements(FRAMES as u64));
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(8));
    g.bench_function("30_frames", |b| {
        b.iter(|| {
            let mut t: Tracker<'_, 500, 4, 4096> =
                Tracker::new(&mut resources, cfg, camera).expect("tracker");
            let mut inliers = 0;
            for (gray, depth) in &frames {
                let img = ImageView::packed(gray, W, H).expect("frame");
                let d = DepthView::new(depth, W, H, W, factor, None).expect("depth");
                let out = t
                    .process(&Frame::new(img, Some(d)), &mut NoClock)
                    .expect("process");
                inliers += out.counts.pnp_inliers;
            }
            black_box(inliers)
        })
    });
    g.finish();
}

criterion_group!(tracker, bench);
criterion_main!(tracker);
