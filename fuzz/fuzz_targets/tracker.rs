//! The tracker through slam-core's public API: a frame size (up to 96x96), pyramid, camera
//! and a few configuration values, then up to eight frames whose images are a blocky
//! texture moved from frame to frame (so that tracking, keyframes and relocalisation are
//! reached), bytes of the input or a flat grey, with no depth, a plane, a ramp or depth
//! values from the input, and now and then a frame of the wrong size.
//!
//! Checked on every frame: a frame of the configured size is processed without error, one of
//! another size is refused, and a frame has a pose exactly when it is tracking or
//! relocalised, a finite one.
#![no_main]

use libfuzzer_sys::fuzz_target;
use slam_core::image::Copied;
use slam_core::tracking::{tracker_pixel_bytes, GeometricGate};
use slam_core::{
    DepthView, Frame, ImageView, NoClock, PinholeCamera, Tracker, TrackerConfig, TrackerResources,
    TrackingState,
};
use slam_fuzz::Bytes;

/// Points per keyframe, keyframes kept, extractor candidates: small, so that an execution
/// takes a millisecond or less.
const N: usize = 64;
const K: usize = 2;
const C: usize = 256;
const MAX_SIDE: usize = 96;

/// A texture of 4x4-pixel blocks of pseudo-random grey levels, seen shifted by `(dx, dy)`.
fn texture(seed: u32, w: usize, h: usize, dx: i32, dy: i32, out: &mut Vec<u8>) {
    out.clear();
    for y in 0..h as i32 {
        for x in 0..w as i32 {
            let (bx, by) = ((x + dx).div_euclid(4) as u32, (y + dy).div_euclid(4) as u32);
            let mut v = seed ^ bx.wrapping_mul(0x9E37_79B9) ^ by.wrapping_mul(0x85EB_CA6B);
            v ^= v >> 15;
            v = v.wrapping_mul(0x2C1B_3C6D);
            v ^= v >> 12;
            out.push((v >> 24) as u8);
        }
    }
}

fn camera(b: &mut Bytes<'_>, w: usize, h: usize) -> PinholeCamera {
    if b.u8() & 15 == 15 {
        return PinholeCamera::new(b.f32_bits(), b.f32_bits(), b.f32_bits(), b.f32_bits());
    }
    let f = 20.0 + f32::from(b.u8());
    let cx = w as f32 * f32::from(b.u8()) / 255.0;
    let cy = h as f32 * f32::from(b.u8()) / 255.0;
    PinholeCamera::new(f, f, cx, cy)
}

fn config(b: &mut Bytes<'_>, w: usize, h: usize) -> TrackerConfig {
    let mut cfg = TrackerConfig::new(w, h);
    cfg.pyramid.levels = b.range(1, 4);
    cfg.extractor.max_features = b.range(1, N);
    cfg.min_inliers = b.range(3, 30);
    cfg.lk.window_radius = b.range(1, 16);
    let g = b.u8();
    cfg.gate = match g % 3 {
        0 => GeometricGate::Off,
        1 => cfg.gate,
        _ => GeometricGate::Fundamental(slam_core::geometry::RansacConfig {
            threshold_px: 1.0 + f32::from(g >> 2),
            ..Default::default()
        }),
    };
    cfg
}

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes::new(data);
    let (w, h) = (b.range(8, MAX_SIDE), b.range(8, MAX_SIDE));
    let cfg = config(&mut b, w, h);
    let cam = camera(&mut b, w, h);
    let bytes = tracker_pixel_bytes::<Copied>(w, h, &cfg.pyramid);
    let mut res = Box::new(TrackerResources::<N, K, C, _>::with_pixels(vec![
        0u8;
        bytes
    ]));
    let Ok(mut tracker) = Tracker::<N, K, C, Copied>::new(&mut res, cfg, cam) else {
        return;
    };
    let seed = b.u32();
    let frames = b.range(1, 8);
    let (mut dx, mut dy) = (0i32, 0i32);
    let mut gray = Vec::new();
    let mut depth = Vec::new();
    for _ in 0..frames {
        let mode = b.u8();
        // One frame in 32 is of another size.
        let (fw, fh) = if mode & 31 == 31 { (w + 1, h) } else { (w, h) };
        match (mode >> 5) & 3 {
            0 | 1 => {
                dx += i32::from(b.u8() as i8 >> 4);
                dy += i32::from(b.u8() as i8 >> 4);
                texture(seed, fw, fh, dx, dy, &mut gray);
            }
            2 => {
                let src = b.take(fw * fh);
                gray.clear();
                gray.extend(
                    (0..fw * fh).map(|i| src.get(i % src.len().max(1)).copied().unwrap_or(0)),
                );
            }
            _ => {
                gray.clear();
                gray.resize(fw * fh, b.u8());
            }
        }
        let d = b.u8();
        depth.clear();
        let units = match d >> 6 {
            0 => 5000,
            1 => 1000,
            2 => 1,
            _ => b.u16(),
        };
        let has_depth = match d & 3 {
            0 => false,
            1 => {
                depth.resize(fw * fh, b.u16());
                true
            }
            2 => {
                let (base, slope) = (b.u16(), b.u8());
                depth.extend(
                    (0..fw * fh).map(|i| base.wrapping_add((i % fw) as u16 * u16::from(slope))),
                );
                true
            }
            _ => {
                let src = b.take(2 * fw * fh);
                depth.extend((0..fw * fh).map(|i| {
                    let lo = src.get(2 * i).copied().unwrap_or(0);
                    let hi = src.get(2 * i + 1).copied().unwrap_or(0);
                    u16::from_le_bytes([lo, hi])
                }));
                true
            }
        };
        let invalid = (d & 4 == 4).then_some(65535);
        let img = ImageView::packed(&gray, fw, fh).expect("a packed image of its size");
        let dv = if has_depth {
            match DepthView::new(&depth, fw, fh, fw, units, invalid) {
                Ok(v) => Some(v),
                Err(_) => {
                    assert_eq!(units, 0, "a depth view of its size is refused");
                    None
                }
            }
        } else {
            None
        };
        let out = tracker.process(&Frame::new(img, dv), &mut NoClock);
        if (fw, fh) != (w, h) {
            assert!(out.is_err(), "a frame of another size was taken");
            continue;
        }
        let out = out.expect("a frame of the configured size is processed");
        let has_pose = matches!(
            out.state,
            TrackingState::Tracking | TrackingState::Relocalised
        );
        assert_eq!(out.world_from_camera.is_some(), has_pose, "{out:?}");
        assert_eq!(out.state, tracker.state());
        if let Some(p) = out.world_from_camera {
            assert!(p.translation.iter().all(|v| v.is_finite()), "{p:?}");
            assert!(p.rotation.matrix().iter().all(|v| v.is_finite()), "{p:?}");
        }
    }
});
