//! Frames reach the tracker through the `FrameSource` trait: a synthetic RGB-D sequence is
//! written as a recording (the layout of `sensor::memory`), read back through
//! `MemorySource` (copying and in place), and tracked. The poses must equal, bit for bit, those
//! of the same frames given to the tracker directly. The last path, frames and depth viewed in
//! the recording and used as level 0 of the pyramids (`Tracker<.., InPlace>`), is the
//! firmware's path under QEMU: its outputs and integer checksums must equal the copying
//! tracker's. Which of the two a tracker is, is its type: handing one the other's frames does
//! not compile.

use slam::platform::image::to_gray;
use slam::platform::synth::scene::Scene;
use slam::platform::synth::{Scratch, Synthesizer};
use slam::slam_core::conformance::FrameChecksums;
use slam::slam_core::image::{Copied, InPlace};
use slam::slam_core::sensor::memory::{MemorySource, RecordingHeader};
use slam::slam_core::sensor::DepthFormat;
use slam::slam_core::tracking::tracker_pixel_bytes;
use slam::slam_core::{
    DepthView, Frame, FrameOutput, FrameSource, ImageView, LendingFrameSource, NoClock,
    PinholeCamera, Tracker, TrackerConfig, TrackerResources, TrackingState,
};

const W: usize = 320;
const H: usize = 240;
const FRAMES: usize = 6;
const PERIOD_NS: u64 = 33_333_333;

type Resources = TrackerResources<300, 4, 2048, Vec<u8>>;

fn config() -> TrackerConfig {
    let mut cfg = TrackerConfig::new(W, H);
    cfg.extractor.max_features = 300;
    cfg
}

/// Resources for a tracker that holds frames as `F` says.
fn resources<F: slam::slam_core::image::FrameAccess>() -> Box<Resources> {
    let pixels = vec![0u8; tracker_pixel_bytes::<F>(W, H, &config().pyramid)];
    Box::new(Resources::with_pixels(pixels))
}

fn tracker(resources: &mut Resources, camera: PinholeCamera) -> Tracker<'_, 300, 4, 2048> {
    Tracker::new(resources, config(), camera).unwrap()
}

#[test]
fn memory_source_feeds_the_tracker_like_direct_frames() {
    let scene = Scene::preset("room-static").expect("preset");
    let synth = Synthesizer::new(scene, Some(W as u32), Some(H as u32), 3, None).expect("scene");
    let c = &synth.camera;
    let camera = PinholeCamera::new(c.fx as f32, c.fy as f32, c.cx as f32, c.cy as f32);
    let mut scratch = Scratch::default();
    let frames: Vec<(Vec<u8>, Vec<u16>)> = (0..FRAMES)
        .map(|i| {
            let f = synth.frame(i, &mut scratch);
            (to_gray(&f.rgb, 3), f.depth)
        })
        .collect();

    // The recording: header, then per frame the timestamp, gray and little-endian depth.
    let depth_format = DepthFormat {
        units_per_metre: 5000,
        invalid: None,
    };
    let header = RecordingHeader {
        width: W as u16,
        height: H as u16,
        frame_count: FRAMES as u32,
        depth: Some(depth_format),
    };
    let mut rec = header.to_bytes().to_vec();
    for (i, (gray, depth)) in frames.iter().enumerate() {
        rec.extend_from_slice(&(i as u64 * PERIOD_NS).to_le_bytes());
        rec.extend_from_slice(gray);
        rec.extend(depth.iter().flat_map(|d| d.to_le_bytes()));
    }
    assert_eq!(rec.len(), 24 + FRAMES * (8 + 3 * W * H));

    // Directly.
    let mut res = resources::<Copied>();
    let mut direct = tracker(&mut res, camera);
    let (expected, sums): (Vec<FrameOutput>, Vec<FrameChecksums>) = frames
        .iter()
        .map(|(g, d)| {
            let img = ImageView::packed(g, W, H).unwrap();
            let dv = DepthView::new(d, W, H, W, 5000, None).unwrap();
            let out = direct
                .process(&Frame::new(img, Some(dv)), &mut NoClock)
                .unwrap();
            (out, direct.checksums())
        })
        .unzip();
    assert_eq!(expected[0].state, TrackingState::Tracking);
    assert!(expected.iter().all(|o| o.world_from_camera.is_some()));

    // Through the trait, with caller buffers as on firmware.
    let mut source = MemorySource::new(&rec).unwrap();
    assert_eq!((source.frame_size(), source.has_depth()), ((W, H), true));
    let mut res = resources::<Copied>();
    let mut t = tracker(&mut res, camera);
    let (mut gray, mut depth) = (vec![0u8; W * H], vec![0u16; W * H]);
    let mut n = 0;
    while let Some(info) = source.next_frame(&mut gray, Some(&mut depth)).unwrap() {
        assert_eq!(info.timestamp_ns, Some(n as u64 * PERIOD_NS));
        let out = t
            .process(&info.frame(&gray, &depth).unwrap(), &mut NoClock)
            .unwrap();
        assert_eq!(out, expected[n], "frame {n}");
        n += 1;
    }
    assert_eq!(n, FRAMES);

    // Frames and depth lent in place, as level 0 of the pyramids: no frame is copied.
    source.rewind();
    let cfg = config();
    let in_place = tracker_pixel_bytes::<InPlace>(W, H, &cfg.pyramid);
    assert_eq!(
        in_place + 2 * W * H,
        tracker_pixel_bytes::<Copied>(W, H, &cfg.pyramid)
    );
    // Resources too small for the kind of tracker are refused, naming the bytes needed.
    let mut small = Box::new(Resources::with_pixels(vec![0u8; in_place - 1]));
    assert!(Tracker::<'_, 300, 4, 2048, InPlace>::new(&mut small, cfg, camera).is_err());
    let mut res = resources::<InPlace>();
    let mut t: Tracker<'_, 300, 4, 2048, InPlace> = Tracker::new(&mut res, cfg, camera).unwrap();
    let mut n = 0;
    while let Some((_, frame)) = source.lend_frame().unwrap() {
        let out = t.process(frame, &mut NoClock).unwrap();
        assert_eq!(out, expected[n], "frame {n} in place, no copy");
        assert_eq!(t.checksums(), sums[n], "frame {n} checksums");
        n += 1;
    }
    assert_eq!(n, FRAMES);
}
