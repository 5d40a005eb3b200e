//! Pyramidal Lucas-Kanade on analytic motion: a smooth, richly textured image rendered at a
//! known sub-pixel translation (and a small rotation) must be tracked to within a few
//! hundredths of a pixel, and bad cases must end in the documented statuses.

use fixed::types::I16F16;
use slam_core::config::{LkConfig, PyramidConfig};
use slam_core::flow::{track_points, TrackStatus, TrackedPoint};
use slam_core::geometry::Point2;
use slam_core::image::{pyramid_storage_bytes, ImageView, Pyramid};

/// A smooth random texture: a sum of oriented sinusoids with fixed random phases.
fn texture(x: f64, y: f64) -> f64 {
    let waves = [
        (0.11, 0.05, 0.3, 40.0),
        (-0.07, 0.13, 1.1, 35.0),
        (0.21, -0.17, 2.0, 20.0),
        (0.03, 0.29, 0.7, 15.0),
        (0.37, 0.23, 2.9, 10.0),
    ];
    128.0
        + waves
            .iter()
            .map(|&(kx, ky, ph, a)| a * (kx * x + ky * y + ph).sin())
            .sum::<f64>()
}

/// Renders the texture seen through a motion that maps image point p to texture point
/// `R(theta) * (p - c) + c - t`, i.e. the content moves by `+t` (and rotates by `-theta`).
fn render(w: usize, h: usize, tx: f64, ty: f64, theta: f64) -> Vec<u8> {
    let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
    let (s, c) = theta.sin_cos();
    let mut img = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let (dx, dy) = (x as f64 - cx, y as f64 - cy);
            let u = c * dx - s * dy + cx - tx;
            let v = s * dx + c * dy + cy - ty;
            img[y * w + x] = texture(u, v).round().clamp(0.0, 255.0) as u8;
        }
    }
    img
}

fn pyramid<'a>(img: &[u8], w: usize, h: usize, storage: &'a mut Vec<u8>) -> Pyramid<'a> {
    let cfg = PyramidConfig::default();
    storage.resize(pyramid_storage_bytes(w, h, cfg.levels, cfg.scale), 0);
    Pyramid::build(&ImageView::packed(img, w, h).unwrap(), &cfg, storage).unwrap()
}

fn grid_points(w: usize, h: usize, step: usize, margin: usize) -> Vec<Point2> {
    let mut pts = Vec::new();
    for y in (margin..h - margin).step_by(step) {
        for x in (margin..w - margin).step_by(step) {
            pts.push(Point2::from_f32(x as f32, y as f32));
        }
    }
    pts
}

#[test]
fn subpixel_translations_are_recovered() {
    let (w, h) = (320, 240);
    let base = render(w, h, 0.0, 0.0, 0.0);
    let mut s0 = Vec::new();
    let p0 = pyramid(&base, w, h, &mut s0);
    let pts = grid_points(w, h, 23, 30);
    // Small, sub-pixel, and large motions (the large ones need the pyramid).
    for &(tx, ty) in &[
        (0.25, -0.4),
        (1.7, 0.9),
        (-3.3, 2.45),
        (8.6, -6.2),
        (15.2, 11.7),
    ] {
        let moved = render(w, h, tx, ty, 0.0);
        let mut s1 = Vec::new();
        let p1 = pyramid(&moved, w, h, &mut s1);
        let mut out = vec![
            TrackedPoint {
                position: Point2::default(),
                status: TrackStatus::OutOfImage
            };
            pts.len()
        ];
        let n = track_points(&p0, &p1, &LkConfig::default(), &pts, None, &mut out).unwrap();
        assert!(
            n * 10 >= pts.len() * 9,
            "({tx}, {ty}): only {n} of {} tracked",
            pts.len()
        );
        let mut worst: f32 = 0.0;
        for (p, t) in pts.iter().zip(&out) {
            if t.status != TrackStatus::Tracked {
                continue;
            }
            let want = Point2::from_f32(
                p.x.to_num::<f32>() + tx as f32,
                p.y.to_num::<f32>() + ty as f32,
            );
            worst = worst.max(t.position.distance_sq(&want).sqrt());
        }
        assert!(worst < 0.05, "({tx}, {ty}): worst error {worst} px");
        println!(
            "translation ({tx}, {ty}): {n}/{} tracked, worst error {worst:.4} px",
            pts.len()
        );
    }
}

#[test]
fn small_rotation_is_followed() {
    let (w, h) = (320, 240);
    let theta = 2.0f64.to_radians();
    let a = render(w, h, 0.0, 0.0, 0.0);
    let b = render(w, h, 0.0, 0.0, theta);
    let (mut s0, mut s1) = (Vec::new(), Vec::new());
    let (p0, p1) = (pyramid(&a, w, h, &mut s0), pyramid(&b, w, h, &mut s1));
    let pts = grid_points(w, h, 29, 40);
    let mut out = vec![
        TrackedPoint {
            position: Point2::default(),
            status: TrackStatus::OutOfImage
        };
        pts.len()
    ];
    track_points(&p0, &p1, &LkConfig::default(), &pts, None, &mut out).unwrap();
    let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
    let (s, c) = theta.sin_cos();
    let mut errors = Vec::new();
    for (p, t) in pts.iter().zip(&out) {
        assert_eq!(t.status, TrackStatus::Tracked);
        // Content at texture point q appears where R(theta)(p - c) + c = q, so p moves to
        // R(-theta)(p - c) + c.
        let (dx, dy) = (p.x.to_num::<f64>() - cx, p.y.to_num::<f64>() - cy);
        let want = Point2::from_f32(
            (c * dx + s * dy + cx) as f32,
            (-s * dx + c * dy + cy) as f32,
        );
        errors.push(t.position.distance_sq(&want).sqrt());
    }
    errors.sort_by(f32::total_cmp);
    // A translational window only approximates a rotation: at the window's edge the 2-degree
    // rotation moves pixels by 0.35 px, so a tenth of a pixel is the expected accuracy.
    let median = errors[errors.len() / 2];
    println!("rotation 2 deg: median error {median:.4} px");
    assert!(median < 0.2, "median error {median} px");
}

#[test]
fn flat_images_and_far_guesses_are_lost_not_crashes() {
    let (w, h) = (160, 120);
    let flat = vec![90u8; w * h];
    let (mut s0, mut s1) = (Vec::new(), Vec::new());
    let p0 = pyramid(&flat, w, h, &mut s0);
    let p1 = pyramid(&flat, w, h, &mut s1);
    let pts = [Point2::from_f32(80.0, 60.0), Point2::from_f32(0.0, 0.0)];
    let mut out = [TrackedPoint {
        position: Point2::default(),
        status: TrackStatus::Tracked,
    }; 2];
    let n = track_points(&p0, &p1, &LkConfig::default(), &pts, None, &mut out).unwrap();
    assert_eq!(n, 0);
    assert!(out.iter().all(|t| t.status == TrackStatus::LowTexture));

    // A guess far outside the image ends outside, and an output shorter than the input errs.
    let tex = render(w, h, 0.0, 0.0, 0.0);
    let mut s2 = Vec::new();
    let p2 = pyramid(&tex, w, h, &mut s2);
    let far = [Point2::from_f32(5000.0, -5000.0)];
    let mut one = [out[0]];
    track_points(
        &p2,
        &p2,
        &LkConfig::default(),
        &pts[..1],
        Some(&far),
        &mut one,
    )
    .unwrap();
    assert_ne!(one[0].status, TrackStatus::Tracked);
    let mut none: [TrackedPoint; 0] = [];
    assert!(track_points(&p2, &p2, &LkConfig::default(), &pts, None, &mut none).is_err());
    let bad = LkConfig {
        window_radius: 11,
        ..LkConfig::default()
    };
    assert!(track_points(&p2, &p2, &bad, &pts[..1], None, &mut one).is_err());
    let _ = I16F16::ZERO;
}
