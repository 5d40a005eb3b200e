//! Stage 3 of an ordinary frame, orientation culling: a point's intensity-centroid angle is
//! recomputed where the flow put it, and the point is dropped when the angle changed by more
//! than a threshold since its keyframe (60 degrees by default, the first seed study's rule):
//! it slid onto a different structure, or it is a mismatch. The change is the difference of
//! the two angles wrapped into `(-180, 180]` degrees, so that 170 to -170 is a change of 20.

use fixed::types::I4F12;

use crate::features::orientation::intensity_centroid_angle;
use crate::image::{FrameAccess, Pyramid};
use crate::tracking::correspondence::CorrespondenceSet;
use crate::tracking::keyframe::Keyframe;

/// Default largest accepted change of a point's angle, degrees.
pub const DEFAULT_MAX_ANGLE_CHANGE_DEG: f32 = 60.0;

/// Pi in the Q12 radians of [`I4F12`] angles (3.14160).
const PI_Q12: i16 = 12_868;

/// `degrees` as an [`I4F12`] angle in radians, clamped to `[0, pi]` (a change is never
/// larger than pi once wrapped); NaN gives 0.
pub fn max_angle_change(degrees: f32) -> I4F12 {
    let rad = degrees.clamp(0.0, 180.0) * (core::f32::consts::PI / 180.0);
    I4F12::checked_from_num(rad).map_or(I4F12::ZERO, |a| a.min(I4F12::from_bits(PI_Q12)))
}

/// The change from `reference` to `current` (radians in `(-pi, pi]`), wrapped into
/// `(-pi, pi]`.
pub fn angle_change(reference: I4F12, current: I4F12) -> I4F12 {
    let pi = i32::from(PI_Q12);
    let mut d = i32::from(current.to_bits()) - i32::from(reference.to_bits());
    if d > pi {
        d -= 2 * pi;
    } else if d <= -pi {
        d += 2 * pi;
    }
    // Both angles lie in (-pi, pi] (at most 4 rad in I4F12), so the wrapped change does too.
    I4F12::from_bits(i16::try_from(d).unwrap_or(i16::MAX))
}

/// Whether a point whose angle went from `reference` to `current` passes the culling: the
/// wrapped change is at most `max_change` (from [`max_angle_change`]).
pub fn orientation_consistent(reference: I4F12, current: I4F12, max_change: I4F12) -> bool {
    angle_change(reference, current).abs() <= max_change
}

/// Keeps the points whose angle in `current` (the frame's pyramid) changed by at most
/// `max_change` since their keyframe; returns how many are left. The angle is measured on the level the keyframe
/// detected the point on, over a disc of `radius_px` pixels of that level; a point whose disc
/// leaves the image is dropped.
pub fn cull_by_orientation<F: FrameAccess, const N: usize>(
    current: &Pyramid<'_, F>,
    keyframe: &Keyframe<N>,
    radius_px: usize,
    max_change: I4F12,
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
                Some(orientation_consistent(mp.angle, angle, max_change))
            })
            .unwrap_or(false);
    }
    set.retain_passed()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An angle in degrees as the I4F12 radians of `(-180, 180]`.
    fn rad(deg: f32) -> I4F12 {
        let mut r = deg.to_radians();
        while r > core::f32::consts::PI {
            r -= 2.0 * core::f32::consts::PI;
        }
        while r <= -core::f32::consts::PI {
            r += 2.0 * core::f32::consts::PI;
        }
        I4F12::from_num(r)
    }

    fn kept(from: f32, to: f32) -> bool {
        orientation_consistent(rad(from), rad(to), max_angle_change(60.0))
    }

    #[test]
    fn the_threshold_is_on_the_change_not_on_bins() {
        // Every reference angle around the circle, every 7 degrees: 59 kept, 61 dropped, in
        // both directions, wherever the angle sits (today's rule for bins did not).
        for base in (0..360).step_by(7) {
            let b = base as f32 - 180.0 + 0.5;
            assert!(kept(b, b + 59.0), "{b} -> +59");
            assert!(kept(b, b - 59.0), "{b} -> -59");
            assert!(!kept(b, b + 61.0), "{b} -> +61");
            assert!(!kept(b, b - 61.0), "{b} -> -61");
            assert!(kept(b, b), "{b} unchanged");
            assert!(!kept(b, b + 70.0) && !kept(b, b - 70.0), "{b} -> 70");
            assert!(!kept(b, b + 180.0), "{b} -> 180");
        }
    }

    #[test]
    fn the_change_wraps_at_180() {
        assert!(kept(170.0, -170.0)); // 20 degrees across the cut
        assert!(kept(-179.0, 179.0)); // 2 degrees
        assert!(kept(150.0, -151.0)); // 59
        assert!(!kept(150.0, -149.0)); // 61
        assert!(!kept(-150.0, 149.0)); // 61 the other way
        let d = angle_change(rad(170.0), rad(-170.0))
            .to_num::<f32>()
            .to_degrees();
        assert!((d - 20.0).abs() < 0.05, "{d}");
        let d = angle_change(rad(-170.0), rad(170.0))
            .to_num::<f32>()
            .to_degrees();
        assert!((d + 20.0).abs() < 0.05, "{d}");
    }

    #[test]
    fn thresholds_convert_and_clamp() {
        let sixty = max_angle_change(60.0).to_num::<f32>();
        assert!((sixty - core::f32::consts::FRAC_PI_3).abs() < 3e-4);
        assert_eq!(max_angle_change(-5.0), I4F12::ZERO);
        assert_eq!(max_angle_change(f32::NAN), I4F12::ZERO);
        assert_eq!(max_angle_change(400.0).to_bits(), PI_Q12);
        // 0 keeps only unchanged angles; 180 keeps everything.
        assert!(orientation_consistent(
            rad(10.0),
            rad(10.0),
            max_angle_change(0.0)
        ));
        assert!(!orientation_consistent(
            rad(10.0),
            rad(11.0),
            max_angle_change(0.0)
        ));
        assert!(orientation_consistent(
            rad(0.0),
            rad(180.0),
            max_angle_change(180.0)
        ));
    }
}
