//! Why the embedded tracker's flow loses points between consecutive frames (issue 13): on
//! every pair `(k, k + 1)` of a 320x240 folder with depth and ground truth (a 640x480 one is
//! halved as `slam run --profile embedded` halves it), the embedded
//! extractor's keypoints of frame `k` are tracked into frame `k + 1` with the embedded LK
//! configuration, and each is compared with where the ground truth (depth of frame `k`, the
//! two true poses) puts it. Prints, over all pairs, how many points end in each status, how
//! many the forward-backward check rejected although the forward track was within 1 px of the
//! truth, and why the others failed.
//!
//!     cargo run --release -p slam --example flow_loss -- DIR [FRAMES] [GUESS] [CSV] [RADIUS]
//!
//! GUESS is `truth` (each point starts at its true position: the flow's own error) or `none`
//! (it starts where it was in frame `k`: no motion model); default `truth`. CSV, when given,
//! gets one row per point (`frame,x,y,level,truth_u,truth_v,status,u,v,forward_u,forward_v`)
//! for `benches/peers/flow_loss_cv.py`, which runs OpenCV's LK on the same points. RADIUS
//! replaces the embedded LK window radius (3, a 7x7 window).

use nalgebra::{Isometry3, Point3};
use slam::platform::dataset::Dataset;
use slam::platform::mapping::{depth_mm, nearest_pose};
use slam::platform::profile::{embedded_factor, halve_depth_mm, halve_gray, scaled_camera};
use slam::slam_core::config::LkConfig;
use slam::slam_core::features::{Extractor, KeypointBuffer};
use slam::slam_core::flow::{track_points, TrackStatus, TrackedPoint};
use slam::slam_core::geometry::Point2;
use slam::slam_core::image::{Copied, ImageView, Pyramid};
use slam::slam_core::tracking::embedded::{embedded_config, EMBEDDED_MAX_POINTS};
use slam::slam_core::tracking::tracker_pixel_bytes;

fn die(msg: String) -> ! {
    eprintln!("flow_loss: {msg}");
    std::process::exit(1);
}

/// Counts over all pairs.
#[derive(Default)]
struct Tally {
    points: usize,
    no_depth: usize,
    leaves_view: usize,
    tracked: usize,
    tracked_within_1px: usize,
    out_of_image: usize,
    low_texture: usize,
    forward_backward: usize,
    fb_forward_within_1px: usize,
    fb_forward_errors: Vec<f64>,
    fb_near_depth_edge: usize,
    fb_by_level: [usize; 4],
    by_level: [usize; 4],
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = args
        .get(1)
        .unwrap_or_else(|| die("usage: flow_loss DIR [FRAMES] [truth|none]".into()));
    let dataset = Dataset::open(std::path::Path::new(dir)).unwrap_or_else(|e| die(e.to_string()));
    let frames: usize = args
        .get(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(30)
        .min(dataset.len());
    let guess_truth = args.get(3).is_none_or(|s| s != "none");
    let cfg = embedded_config();
    // A 640x480 folder is halved as `slam run --profile embedded` halves it.
    let factor = embedded_factor(dataset.camera.width, dataset.camera.height, dir)
        .unwrap_or_else(|e| die(e.to_string()));
    let cam = &scaled_camera(&dataset.camera, factor);
    let (w, h) = (cam.width as usize, cam.height as usize);
    let lk = LkConfig {
        window_radius: args
            .get(5)
            .and_then(|s| s.parse().ok())
            .unwrap_or(cfg.lk.window_radius),
        ..cfg.lk
    };
    let no_fb = LkConfig {
        forward_backward_px: fixed::types::I16F16::ZERO,
        ..lk
    };
    let bytes = tracker_pixel_bytes::<Copied>(w, h, &cfg.pyramid);
    let mut store = vec![0u8; bytes];
    let pyr_bytes = Pyramid::<Copied>::storage_bytes(w, h, &cfg.pyramid);
    let (a, rest) = store.split_at_mut(pyr_bytes);
    let (b, scratch) = rest.split_at_mut(pyr_bytes);
    let mut prev = Pyramid::<Copied>::new(w, h, &cfg.pyramid, a).unwrap();
    let mut next = Pyramid::<Copied>::new(w, h, &cfg.pyramid, b).unwrap();
    let mut extractor: Box<Extractor<1024>> = Box::new(Extractor::new());
    let mut kps: KeypointBuffer<EMBEDDED_MAX_POINTS> = KeypointBuffer::new();
    let mut t = Tally::default();
    let mut csv = String::from("frame,x,y,level,truth_u,truth_v,status,u,v,forward_u,forward_v\n");
    let (fw, fh) = (w * factor, h * factor);
    let load = |i: usize| -> (Vec<u8>, Vec<f32>) {
        let f = dataset
            .load_frame(i, true)
            .unwrap_or_else(|e| die(e.to_string()));
        let d = f
            .depth
            .as_ref()
            .unwrap_or_else(|| die(format!("{dir}: frame {i} has no depth")));
        if factor == 1 {
            return (f.gray.data, d.data.clone());
        }
        let mut mm = Vec::new();
        depth_mm(d, &mut mm);
        let depth = halve_depth_mm(&mm, fw, fh)
            .iter()
            .map(|&v| f32::from(v) / 1000.0)
            .collect();
        (halve_gray(&f.gray.data, fw, fh), depth)
    };
    let pose = |i: usize| -> Isometry3<f64> {
        nearest_pose(&dataset.ground_truth, dataset.frames[i].stamp, 0.02)
            .unwrap_or_else(|| die(format!("{dir}: frame {i} has no ground truth")))
    };
    for k in 0..frames.saturating_sub(1) {
        let (f0, f1) = (load(k), load(k + 1));
        prev.rebuild(&ImageView::packed(&f0.0, w, h).unwrap())
            .unwrap();
        next.rebuild(&ImageView::packed(&f1.0, w, h).unwrap())
            .unwrap();
        extractor
            .extract(&prev, &cfg.extractor, scratch, &mut kps)
            .unwrap_or_else(|e| die(format!("extract: {e}")));
        let depth = &f0.1;
        let rel = pose(k + 1).inverse() * pose(k);
        let mut pts = Vec::new();
        let mut truth = Vec::new();
        let mut levels = Vec::new();
        let mut edge = Vec::new();
        for kp in kps.iter() {
            t.points += 1;
            let (x, y) = (kp.x.to_num::<f64>(), kp.y.to_num::<f64>());
            let (xi, yi) = (x.round() as usize, y.round() as usize);
            let z = f64::from(depth[yi.min(h - 1) * w + xi.min(w - 1)]);
            if z <= 0.0 {
                t.no_depth += 1;
                continue;
            }
            let p = Point3::new((x - cam.cx) / cam.fx * z, (y - cam.cy) / cam.fy * z, z);
            let q = rel * p;
            let (u, v) = (cam.fx * q.x / q.z + cam.cx, cam.fy * q.y / q.z + cam.cy);
            if q.z <= 0.0 || u < 4.0 || v < 4.0 || u > (w - 5) as f64 || v > (h - 5) as f64 {
                t.leaves_view += 1;
                continue;
            }
            // A depth edge: a 4-neighbour at a depth 5% away.
            let near_edge = [(-2i64, 0i64), (2, 0), (0, -2), (0, 2)]
                .iter()
                .any(|&(dx, dy)| {
                    let (nx, ny) = (xi as i64 + dx, yi as i64 + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        return false;
                    }
                    let d = f64::from(depth[ny as usize * w + nx as usize]);
                    d <= 0.0 || (d - z).abs() > 0.05 * z
                });
            pts.push(Point2::new(kp.x, kp.y));
            truth.push((u, v));
            levels.push(usize::from(kp.level).min(3));
            edge.push(near_edge);
        }
        let guesses: Vec<Point2> = if guess_truth {
            truth
                .iter()
                .map(|&(u, v)| Point2::from_f32(u as f32, v as f32))
                .collect()
        } else {
            pts.clone()
        };
        let blank = TrackedPoint {
            position: Point2::from_f32(0.0, 0.0),
            status: TrackStatus::OutOfImage,
        };
        let mut out = vec![blank; pts.len()];
        let mut fwd = vec![blank; pts.len()];
        track_points(&prev, &next, &lk, &pts, Some(&guesses), &mut out).unwrap();
        track_points(&prev, &next, &no_fb, &pts, Some(&guesses), &mut fwd).unwrap();
        for i in 0..pts.len() {
            let [x, y] = pts[i].to_f32();
            let [u, v] = out[i].position.to_f32();
            let [fu, fv] = fwd[i].position.to_f32();
            csv += &format!(
                "{k},{x},{y},{},{:.4},{:.4},{:?},{u},{v},{fu},{fv}\n",
                levels[i], truth[i].0, truth[i].1, out[i].status
            );
            let err = |tp: &TrackedPoint| {
                let [x, y] = tp.position.to_f32();
                ((f64::from(x) - truth[i].0).powi(2) + (f64::from(y) - truth[i].1).powi(2)).sqrt()
            };
            t.by_level[levels[i]] += 1;
            match out[i].status {
                TrackStatus::Tracked => {
                    t.tracked += 1;
                    t.tracked_within_1px += usize::from(err(&out[i]) <= 1.0);
                }
                TrackStatus::OutOfImage => t.out_of_image += 1,
                TrackStatus::LowTexture => t.low_texture += 1,
                TrackStatus::ForwardBackward => {
                    t.forward_backward += 1;
                    t.fb_by_level[levels[i]] += 1;
                    t.fb_near_depth_edge += usize::from(edge[i]);
                    if fwd[i].status == TrackStatus::Tracked {
                        let e = err(&fwd[i]);
                        t.fb_forward_errors.push(e);
                        t.fb_forward_within_1px += usize::from(e <= 1.0);
                    }
                }
            }
        }
    }
    if let Some(path) = args.get(4) {
        std::fs::write(path, &csv).unwrap_or_else(|e| die(format!("{path}: {e}")));
    }
    let pct = |a: usize, b: usize| 100.0 * a as f64 / b.max(1) as f64;
    let tracked_set = t.points - t.no_depth - t.leaves_view;
    println!(
        "{dir}: {} pairs, LK window {}x{}, guess = {}",
        frames.saturating_sub(1),
        2 * lk.window_radius + 1,
        2 * lk.window_radius + 1,
        if guess_truth { "truth" } else { "none" }
    );
    println!(
        "keypoints {}: no depth {}, leave the view {}, tracked by LK {}",
        t.points, t.no_depth, t.leaves_view, tracked_set
    );
    println!(
        "  kept {} ({:.1}%), of which within 1 px of the truth {} ({:.1}%)",
        t.tracked,
        pct(t.tracked, tracked_set),
        t.tracked_within_1px,
        pct(t.tracked_within_1px, t.tracked)
    );
    println!(
        "  lost: out of image {}, low texture {}, forward-backward {} ({:.1}%)",
        t.out_of_image,
        t.low_texture,
        t.forward_backward,
        pct(t.forward_backward, tracked_set)
    );
    t.fb_forward_errors.sort_by(f64::total_cmp);
    let med = t
        .fb_forward_errors
        .get(t.fb_forward_errors.len() / 2)
        .copied()
        .unwrap_or(f64::NAN);
    println!(
        "  forward-backward rejects: forward track within 1 px of the truth {} ({:.1}%), median forward error {med:.2} px, near a depth edge {} ({:.1}%)",
        t.fb_forward_within_1px,
        pct(t.fb_forward_within_1px, t.forward_backward),
        t.fb_near_depth_edge,
        pct(t.fb_near_depth_edge, t.forward_backward)
    );
    for l in 0..4 {
        println!(
            "  level {l}: {} points, forward-backward rejects {} ({:.1}%)",
            t.by_level[l],
            t.fb_by_level[l],
            pct(t.fb_by_level[l], t.by_level[l])
        );
    }
}
