//! The back end on a synthetic sequence with exact ground truth (`room-static` at 320x240):
//! with the keyframe map, local bundle adjustment and loop closing, every frame keeps a pose,
//! the refined trajectory is closer to the truth than the tracker's alone (by a quarter at
//! least), and the run's keyframes share landmarks.

use slam::platform::backend::BackendTally;
use slam::platform::image::to_gray;
use slam::platform::run::{track_frames, BackendChoice, FrameSource, HostFrame, MapFiles, Tracked};
use slam::platform::synth::scene::Scene;
use slam::platform::synth::{Scratch, Synthesizer};
use slam::platform::trajectory::Trajectory;
use slam::slam_core::backend::BackendMode;
use slam::slam_core::{PinholeCamera, TrackerConfig};

/// RMSE of the position error of `tracked`'s trajectory against `synth`'s ground truth, the
/// estimate mapped into the ground-truth frame by the first ground-truth pose (no fitting).
fn position_rmse(tracked: &Tracked, synth: &Synthesizer, frames: usize) -> f64 {
    let gt0 = synth.pose(0);
    let mut sq = 0.0;
    let mut n = 0;
    for p in &tracked.trajectory.poses {
        let i = (0..frames)
            .min_by(|&a, &b| {
                (synth.stamp(a) - p.stamp)
                    .abs()
                    .total_cmp(&(synth.stamp(b) - p.stamp).abs())
            })
            .unwrap();
        let est = gt0 * p.pose;
        sq += (est.translation.vector - synth.pose(i).translation.vector).norm_squared();
        n += 1;
    }
    (sq / n as f64).sqrt()
}

#[test]
fn the_back_end_refines_room_static() {
    let (w, h, frames) = (320usize, 240usize, 150usize);
    let scene = Scene::preset("room-static").expect("preset");
    let synth = Synthesizer::new(scene, Some(w as u32), Some(h as u32), 1, None).expect("scene");
    let c = &synth.camera;
    let camera = PinholeCamera::new(c.fx as f32, c.fy as f32, c.cx as f32, c.cy as f32);
    let factor = c.depth_factor.round() as u16;
    let mut scratch = Scratch::default();
    let rendered: Vec<HostFrame> = (0..frames)
        .map(|i| {
            let f = synth.frame(i, &mut scratch);
            HostFrame {
                stamp: synth.stamp(i),
                gray: to_gray(&f.rgb, 3),
                depth: Some(f.depth),
                depth_units_per_metre: factor,
                mask: None,
            }
        })
        .collect();
    let run = |backend: Option<BackendChoice>| {
        let mut load = |i: usize| Ok(rendered[i].clone());
        let place = |i: usize, _: f64| format!("room-static frame {i}");
        let source = FrameSource {
            name: "room-static",
            load: &mut load,
            place: &place,
            mask_prior: false,
            keep_points: false,
            first_index: 0,
        };
        track_frames(
            camera,
            TrackerConfig::new(w, h),
            frames,
            source,
            backend,
            &MapFiles::default(),
            &mut |_, _| {},
        )
        .expect("run")
    };
    let off = run(None);
    let on = run(Some(BackendChoice {
        mode: BackendMode::LocalBundleAdjustment,
        loop_closing: true,
        worker_thread: true,
    }));
    // The back end's thread changes where its work runs, not what it gives.
    let frame_path = run(Some(BackendChoice {
        mode: BackendMode::LocalBundleAdjustment,
        loop_closing: true,
        worker_thread: false,
    }));
    let poses = |t: &Trajectory| -> Vec<(f64, [f64; 7])> {
        t.poses
            .iter()
            .map(|p| {
                let (v, q) = (p.pose.translation.vector, p.pose.rotation.coords);
                (p.stamp, [v.x, v.y, v.z, q.x, q.y, q.z, q.w])
            })
            .collect()
    };
    assert_eq!(
        poses(&on.trajectory),
        poses(&frame_path.trajectory),
        "the thread must give the frame path's trajectory"
    );
    assert_eq!(poses(&on.keyframes), poses(&frame_path.keyframes));
    let untimed = |t: &Tracked| {
        t.backend.map(|b| BackendTally {
            seconds: 0.0,
            slowest_loop_seconds: 0.0,
            ..b
        })
    };
    assert_eq!(untimed(&on), untimed(&frame_path));
    assert_eq!(on.loops, frame_path.loops);
    assert_eq!(off.trajectory.len(), frames, "tracker alone lost frames");
    assert_eq!(
        on.trajectory.len(),
        frames,
        "with the back end, frames lost"
    );
    let (e_off, e_on) = (
        position_rmse(&off, &synth, frames),
        position_rmse(&on, &synth, frames),
    );
    let b = on.backend.expect("back-end tally");
    println!(
        "room-static 320x240, {frames} frames: RMSE {:.2} mm alone, {:.2} mm with the back end; \
         {} keyframes, {:.1}% of points associated, {} local BAs",
        e_off * 1e3,
        e_on * 1e3,
        b.keyframes,
        100.0 * b.association_rate(),
        b.local_ba
    );
    assert!(off.backend.is_none());
    assert_eq!(b.keyframes, on.keyframes.len());
    assert!(
        b.local_ba + 1 >= b.keyframes,
        "a local BA per keyframe after the first"
    );
    assert!(
        b.association_rate() > 0.2,
        "keyframes share landmarks: {:.3} of their points associated",
        b.association_rate()
    );
    // Measured: 48.9 mm alone, 27.4 mm with the back end.
    assert!(
        e_on < 0.75 * e_off,
        "the back end must refine by a quarter at least: {e_on:.4} m against {e_off:.4} m alone"
    );
    assert!(e_on < 0.04, "RMSE {e_on:.4} m with the back end");
}
