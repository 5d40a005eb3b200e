//! The firmware's back end (`slam_core::backend::embedded`, what `backend-m7` runs) beside the
//! embedded tracker over a sequence three times as long as the firmware's recording
//! (`room-static` at 320x240, 90 frames, in the firmware's recording layout and read in place
//! through `MemorySource` as on the board): the map of 16 keyframes fills and retires its oldest
//! keyframes, counted, with no error; it never holds more than its capacities; every frame
//! keeps a pose; and the refined trajectory is no farther from the truth than the tracker's
//! alone.

use slam::platform::backend::RefinedTrajectory;
use slam::platform::eval::ate::{ate, AteOptions};
use slam::platform::image::to_gray;
use slam::platform::pose::isometry_from_pose;
use slam::platform::synth::scene::Scene;
use slam::platform::synth::{Scratch, Synthesizer};
use slam::platform::trajectory::{StampedPose, Trajectory};
use slam::slam_core::backend::embedded::{
    embedded_backend_config, EmbeddedBackendResources, EMBEDDED_MAP_KEYFRAMES,
    EMBEDDED_MAP_LANDMARKS, EMBEDDED_MAP_OBSERVATIONS,
};
use slam::slam_core::sensor::memory::{MemorySource, RecordingHeader};
use slam::slam_core::sensor::DepthFormat;
use slam::slam_core::tracking::embedded::{
    embedded_config, EmbeddedResources, EmbeddedTracker, EMBEDDED_HEIGHT, EMBEDDED_WIDTH,
};
use slam::slam_core::{LendingFrameSource, NoClock, PinholeCamera};

const FRAMES: usize = 90;

/// The recording (as `examples/firmware_recording.rs` writes it), the camera and the truth.
fn render() -> (Vec<u8>, PinholeCamera, Trajectory) {
    let (w, h) = (EMBEDDED_WIDTH, EMBEDDED_HEIGHT);
    let scene = Scene::preset("room-static").expect("preset");
    let synth = Synthesizer::new(scene, Some(w as u32), Some(h as u32), 1, None).expect("scene");
    let c = &synth.camera;
    let header = RecordingHeader {
        width: w as u16,
        height: h as u16,
        frame_count: FRAMES as u32,
        depth: Some(DepthFormat {
            units_per_metre: c.depth_factor.round() as u16,
            invalid: None,
        }),
    };
    let mut data = header.to_bytes().to_vec();
    let mut scratch = Scratch::default();
    let mut gt = Vec::new();
    for i in 0..FRAMES {
        let f = synth.frame(i, &mut scratch);
        let stamp = synth.stamp(i);
        data.extend_from_slice(&((stamp * 1e9).round() as u64).to_le_bytes());
        data.extend_from_slice(&to_gray(&f.rgb, 3));
        for d in &f.depth {
            data.extend_from_slice(&d.to_le_bytes());
        }
        gt.push(StampedPose {
            stamp,
            pose: synth.pose(i),
        });
    }
    let camera = PinholeCamera::new(c.fx as f32, c.fy as f32, c.cx as f32, c.cy as f32);
    (data, camera, Trajectory::from_poses(gt))
}

#[test]
fn the_embedded_back_end_retires_keyframes_and_refines() {
    let (data, camera, gt) = render();
    let run = |with_backend: bool| {
        let mut source = MemorySource::new(&data).expect("recording");
        let mut res = Box::new(EmbeddedResources::new());
        let mut tracker =
            EmbeddedTracker::new(&mut res, embedded_config(), camera).expect("tracker");
        let mut back_res = Box::new(EmbeddedBackendResources::new());
        let mut backend = back_res
            .backend(embedded_backend_config())
            .expect("back end");
        let mut refined = RefinedTrajectory::default();
        let mut online = Vec::new();
        let (mut keyframes, mut retired) = (0u32, 0u32);
        while let Some((info, frame)) = source.lend_frame().expect("frame") {
            let stamp = info.timestamp_ns.unwrap_or(0) as f64 * 1e-9;
            let out = tracker.process(frame, &mut NoClock).expect("process");
            if let (Some(p), Some(kf)) = (&out.world_from_camera, tracker.newest_keyframe()) {
                online.push(StampedPose {
                    stamp,
                    pose: isometry_from_pose(p),
                });
                refined.frame(stamp, p, kf.frame, &kf.world_from_camera);
                if out.keyframe {
                    refined.keyframe_made(kf.frame, stamp);
                }
            }
            if !with_backend {
                continue;
            }
            backend.frame_done(&tracker);
            if out.keyframe {
                let r = backend.keyframe_made(&mut tracker).expect("keyframe");
                keyframes += 1;
                retired += u32::from(r.insert.retired);
                assert!(
                    r.local_ba.is_some(),
                    "local BA mode runs a bundle adjustment"
                );
                let map = backend.map();
                assert!(map.len() <= EMBEDDED_MAP_KEYFRAMES);
                assert!(map.landmark_count() <= EMBEDDED_MAP_LANDMARKS);
                assert!(map.observation_count() <= EMBEDDED_MAP_OBSERVATIONS);
                refined.update(map);
            }
        }
        let stats = backend.map().stats();
        assert_eq!(stats.keyframes_inserted, keyframes);
        assert_eq!(stats.keyframes_retired, retired);
        println!(
            "map at the end: {} keyframes, {} landmarks, {} observations; {} landmarks refused",
            backend.map().len(),
            backend.map().landmark_count(),
            backend.map().observation_count(),
            stats.landmarks_refused
        );
        (online, refined.poses().0, keyframes, retired)
    };
    // The tracker alone may refuse a pose: the plausibility check refuses a few good frames
    // (11 of 17,645 in its sweep), and with the embedded LK profile of stop 27 it refuses frame
    // 78 here (0.110 m from the prediction, the limit 0.10 m), then tracks on. With the back
    // end every frame must keep its pose.
    let rmse = |est: Vec<StampedPose>, least: usize| {
        assert!(
            est.len() >= least,
            "{} of {FRAMES} frames kept a pose, expected at least {least}",
            est.len()
        );
        ate(&gt, &Trajectory::from_poses(est), &AteOptions::default())
            .expect("ate")
            .stats
            .rmse
    };
    let (alone, _, _, _) = run(false);
    let (online, refined, keyframes, retired) = run(true);
    let (a, o, r) = (
        rmse(alone, FRAMES - 1),
        rmse(online, FRAMES),
        rmse(refined, FRAMES),
    );
    println!(
        "{FRAMES} frames: {keyframes} keyframes, {retired} retired; ATE alone {:.2} cm, online {:.2} cm, refined {:.2} cm",
        a * 100.0,
        o * 100.0,
        r * 100.0
    );
    assert!(
        keyframes as usize > EMBEDDED_MAP_KEYFRAMES,
        "the sequence must outgrow the map ({keyframes} keyframes)"
    );
    assert_eq!(
        retired as usize,
        keyframes as usize - EMBEDDED_MAP_KEYFRAMES,
        "a full map retires one keyframe per new one"
    );
    assert!(r <= a, "refined {r} m against the tracker's {a} m");
}
