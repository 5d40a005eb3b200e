//! Stage 3 of an ordinary frame, orientation culling: a point's intensity-centroid angle is
//! recomputed where the flow put it, and the point is dropped when the angle moved too far
//! from the keyframe's: it slid onto a different structure, or it is a mismatch.
//!
//! Angles are put in [`ORIENTATION_BINS`] bins of 30 degrees; a point is kept when its new bin
//! is within `max_bin_distance` bins (cyclically) of its reference bin. With the default of 2
//! that drops points whose angle changed by more than about 60 degrees.

use fixed::types::I4F12;

use crate::features::orientation::intensity_centroid_angle;
use crate::image::{FrameAccess, Pyramid};
use crate::tracking::correspondence::CorrespondenceSet;
use crate::tracking::keyframe::Keyframe;

/// Number of orientation bins (30 degrees each).
pub const ORIENTATION_BINS: u8 = 12;

/// Default largest accepted bin distance (about 60 degrees of change).
pub const DEFAULT_MAX_BIN_DISTANCE: u8 = 2;

/// The 30-degree bin (`0..12`) of an angle in radians, `(-pi, pi]` or any value.
pub fn orientation_bin(angle: I4F12) -> u8 {
    // Work in Q12 radians: the bin width is 2 pi / 12 = pi / 6.
    let two_pi = I4F12::from_bits(25_736); // 6.2832 in Q12
    let mut a = angle;
    while a < I4F12::ZERO {
        a = a.saturating_add(two_pi);
    }
    while a >= two_pi {
        a = a.saturating_sub(two_pi);
    }
    let width = 25_736i32 / i32::from(ORIENTATION_BINS); // 2144.7 in Q12
    let bin = i32::from(a.to_bits()) / width;
    u8::try_from(bin.clamp(0, i32::from(ORIENTATION_BINS) - 1)).unwrap_or(0)
}

/// Cyclic distance between two bins (`0..=6`).
pub fn bin_distance(a: u8, b: u8) -> u8 {
    let d = a.abs_diff(b) % ORIENTATION_BINS;
    d.min(ORIENTATION_BINS - d)
}

/// Whether a point whose angle went from `reference` to `current` passes the culling.
pub fn orientation_consistent(reference: I4F12, current: I4F12, max_bin_distance: u8) -> bool {
    bin_distance(orientation_bin(reference), orientation_bin(current)) <= max_bin_distance
}

/// Keeps the points whose angle in `current` (the frame's pyramid) is consistent with their
/// keyframe angle; returns how many are left. The angle is measured on the level the keyframe
/// detected the point on, over a disc of `radius_px` pixels of that level; a point whose disc
/// leaves the image is dropped.
pub fn cull_by_orientation<F: FrameAccess, const N: usize>(
    current: &Pyramid<'_, F>,
    keyframe: &Keyframe<N>,
    radius_px: usize,
    max_bin_distance: u8,
    set: &mut CorrespondenceSet<N>,
) -> usize {
    let (c, status) = set.columns_mut();
    for ((&landmark, px), s) in c.landmark.iter().zip(c.current_px).zip(status.iter_mut()) {
        *s = keyframe
            .points
            .get(usize::from(landmark))
            .and_then(|mp| {
                let level = usize::from(mp.level);
                let img = current.level(level)?;
                let (x, y) = current.level_pixel(level, px.x, px.y)?;
                let angle = intensity_centroid_angle(&img, x, y, radius_px)?;
                Some(orientation_consistent(mp.angle, angle, max_bin_distance))
            })
            .unwrap_or(false);
    }
    set.retain_passed()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rad(deg: f32) -> I4F12 {
        let mut r = deg.to_radians();
        while r > core::f32::consts::PI {
            r -= 2.0 * core::f32::consts::PI;
        }
        I4F12::from_num(r)
    }

    #[test]
    fn bins_cover_the_circle() {
        assert_eq!(orientation_bin(rad(1.0)), 0);
        assert_eq!(orientation_bin(rad(31.0)), 1);
        assert_eq!(orientation_bin(rad(179.0)), 5);
        assert_eq!(orientation_bin(rad(-1.0)), 11);
        assert_eq!(orientation_bin(rad(-179.0)), 6);
        assert_eq!(bin_distance(0, 11), 1);
        assert_eq!(bin_distance(2, 8), 6);
    }

    #[test]
    fn culling_follows_the_angle_change() {
        for base in (0..360).step_by(7) {
            let b = base as f32 + 0.5;
            assert!(orientation_consistent(rad(b), rad(b + 25.0), 2));
            assert!(orientation_consistent(rad(b), rad(b - 25.0), 2));
            assert!(!orientation_consistent(rad(b), rad(b + 95.0), 2));
            assert!(!orientation_consistent(rad(b), rad(b - 95.0), 2));
            assert!(!orientation_consistent(rad(b), rad(b + 180.0), 2));
        }
    }
}
