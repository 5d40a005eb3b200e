//! Bad input does not crash the tracker: a black frame, frames without depth, a repeated
//! frame, a jump in pose, and a frame of the wrong size each end in a defined state, and a
//! lost frame never gets a pose.

use slam::platform::image::to_gray;
use slam::platform::synth::scene::Scene;
use slam::platform::synth::{Scratch, Synthesizer};
use slam::slam_core::image::Copied;
use slam::slam_core::tracking::tracker_pixel_bytes;
use slam::slam_core::{
    DepthView, Frame, FrameOutput, ImageView, NoClock, PinholeCamera, Tracker, TrackerConfig,
    TrackerResources, TrackingState,
};

const W: usize = 320;
const H: usize = 240;

struct Sequence {
    synth: Synthesizer,
    scratch: Scratch,
}

impl Sequence {
    fn new() -> Self {
        let scene = Scene::preset("room-static").expect("preset");
        let synth =
            Synthesizer::new(scene, Some(W as u32), Some(H as u32), 3, None).expect("scene");
        Self {
            synth,
            scratch: Scratch::default(),
        }
    }

    fn camera(&self) -> PinholeCamera {
        let c = &self.synth.camera;
        PinholeCamera::new(c.fx as f32, c.fy as f32, c.cx as f32, c.cy as f32)
    }

    /// Gray image and raw depth (factor 5000) of frame `i`.
    fn frame(&mut self, i: usize) -> (Vec<u8>, Vec<u16>) {
        let f = self.synth.frame(i, &mut self.scratch);
        (to_gray(&f.rgb, 3), f.depth)
    }
}

fn step<const N: usize, const K: usize, const C: usize>(
    t: &mut Tracker<'_, N, K, C>,
    gray: &[u8],
    depth: Option<&[u16]>,
) -> FrameOutput {
    let img = ImageView::packed(gray, W, H).unwrap();
    let d = depth.map(|d| DepthView::new(d, W, H, W, 5000, None).unwrap());
    let out = t.process(&Frame::new(img, d), &mut NoClock).unwrap();
    // The invariant of every case: a pose exactly when tracking or relocalised.
    let has_pose = matches!(
        out.state,
        TrackingState::Tracking | TrackingState::Relocalised
    );
    assert_eq!(out.world_from_camera.is_some(), has_pose, "{out:?}");
    out
}

type Resources = TrackerResources<300, 4, 2048, Vec<u8>>;

fn resources() -> Box<Resources> {
    let cfg = TrackerConfig::new(W, H);
    let pixels = vec![0u8; tracker_pixel_bytes::<Copied>(W, H, &cfg.pyramid)];
    Box::new(Resources::with_pixels(pixels))
}

fn tracker(resources: &mut Resources, camera: PinholeCamera) -> Tracker<'_, 300, 4, 2048> {
    let mut cfg = TrackerConfig::new(W, H);
    cfg.extractor.max_features = 300;
    Tracker::new(resources, cfg, camera).unwrap()
}

#[test]
fn no_depth_keeps_initialising_then_tracking_goes_on_without_it() {
    let mut seq = Sequence::new();
    let mut res = resources();
    let mut t = tracker(&mut res, seq.camera());
    let (g0, d0) = seq.frame(0);
    assert_eq!(step(&mut t, &g0, None).state, TrackingState::Initialising);
    let zero = vec![0u16; W * H];
    assert_eq!(
        step(&mut t, &g0, Some(&zero)).state,
        TrackingState::Initialising
    );
    assert_eq!(step(&mut t, &g0, Some(&d0)).state, TrackingState::Tracking);
    for i in 1..6 {
        let (g, _) = seq.frame(i);
        let out = step(&mut t, &g, None);
        assert_eq!(
            out.state,
            TrackingState::Tracking,
            "frame {i} without depth"
        );
        assert!(!out.keyframe, "no keyframe can be made without depth");
    }
}

/// A repeated frame keeps tracking, and a camera that stops does not drift: the first repeat
/// may move the pose by the frame-to-frame noise (the constant-velocity prediction starts the
/// flow 1-2 px away, and at 320x240 a few hundredths of a pixel move the PnP pose by a
/// centimetre along its weakly constrained direction), after which the pose settles.
#[test]
fn repeated_frame_keeps_tracking_and_settles() {
    let mut seq = Sequence::new();
    let mut res = resources();
    let mut t = tracker(&mut res, seq.camera());
    for i in 0..4 {
        let (g, d) = seq.frame(i);
        step(&mut t, &g, Some(&d));
    }
    let (g, d) = seq.frame(4);
    let mut poses = Vec::new();
    for _ in 0..5 {
        let out = step(&mut t, &g, Some(&d));
        assert_eq!(out.state, TrackingState::Tracking);
        poses.push(out.world_from_camera.unwrap().translation);
    }
    let first = (poses[0] - poses[1]).norm();
    let last = (poses[3] - poses[4]).norm();
    assert!(
        first < 0.03,
        "the first repeat moved the camera by {first} m"
    );
    assert!(
        last < 0.001,
        "a static camera still drifts by {last} m per frame"
    );
}

#[test]
fn black_frame_loses_tracking_and_the_next_frames_relocalise() {
    let mut seq = Sequence::new();
    let mut res = resources();
    let mut t = tracker(&mut res, seq.camera());
    for i in 0..5 {
        let (g, d) = seq.frame(i);
        assert_ne!(step(&mut t, &g, Some(&d)).state, TrackingState::Lost);
    }
    let black = vec![0u8; W * H];
    let (_, d) = seq.frame(5);
    let out = step(&mut t, &black, Some(&d));
    assert_eq!(out.state, TrackingState::Lost, "{:?}", out.counts);
    // Another black frame stays lost; real frames come back.
    assert_eq!(step(&mut t, &black, Some(&d)).state, TrackingState::Lost);
    let mut states = Vec::new();
    for i in 6..12 {
        let (g, d) = seq.frame(i);
        states.push(step(&mut t, &g, Some(&d)).state);
    }
    assert_eq!(states[0], TrackingState::Relocalised, "{states:?}");
    assert!(
        states[1..].iter().all(|s| *s == TrackingState::Tracking),
        "{states:?}"
    );
}

#[test]
fn jump_in_pose_ends_in_a_defined_state() {
    let mut seq = Sequence::new();
    let mut res = resources();
    let mut t = tracker(&mut res, seq.camera());
    for i in 0..3 {
        let (g, d) = seq.frame(i);
        step(&mut t, &g, Some(&d));
    }
    // Skip 60 frames (2 s of motion) at once, then carry on.
    for i in [63usize, 64, 65, 66] {
        let (g, d) = seq.frame(i);
        let out = step(&mut t, &g, Some(&d));
        assert!(
            matches!(
                out.state,
                TrackingState::Tracking | TrackingState::Lost | TrackingState::Relocalised
            ),
            "{out:?}"
        );
    }
}

#[test]
fn wrong_frame_size_is_an_error() {
    let seq = Sequence::new();
    let mut res = resources();
    let mut t = tracker(&mut res, seq.camera());
    let small = vec![0u8; 100 * 80];
    let img = ImageView::packed(&small, 100, 80).unwrap();
    assert!(t.process(&Frame::new(img, None), &mut NoClock).is_err());
    let gray = vec![0u8; W * H];
    let img = ImageView::packed(&gray, W, H).unwrap();
    let depth = vec![0u16; 10 * 10];
    let d = DepthView::new(&depth, 10, 10, 10, 5000, None).unwrap();
    assert!(t.process(&Frame::new(img, Some(d)), &mut NoClock).is_err());
    assert_eq!(t.state(), TrackingState::Initialising);
}
