//! The epipolar filter of dynamic-point rejection (the Xi'an study's third stage): with the
//! fundamental matrix of the static scene between the keyframe and this frame, a point whose
//! pixel now lies farther than a threshold from the epipolar line of its keyframe pixel is
//! removed (point-to-line distance, pixels).

use crate::geometry::fundamental::Fundamental;
use crate::geometry::Point2;

/// Clears the status of the points `keyframe_px[i] -> current_px[i]` farther than
/// `threshold_px` from their epipolar line under `f` (and of those whose line is undefined);
/// returns how many it cleared. Points already cleared are left alone.
pub fn epipolar_filter(
    f: &Fundamental,
    keyframe_px: &[Point2],
    current_px: &[Point2],
    threshold_px: f32,
    status: &mut [bool],
) -> usize {
    let mut removed = 0;
    for ((a, b), s) in keyframe_px.iter().zip(current_px).zip(status.iter_mut()) {
        if !*s {
            continue;
        }
        let ([ax, ay], [bx, by]) = (a.to_f32(), b.to_f32());
        let near = f
            .epipolar_distance((ax, ay), (bx, by))
            .is_some_and(|d| d <= threshold_px);
        if !near {
            *s = false;
            removed += 1;
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    #[test]
    fn the_distance_is_to_the_line() {
        // A pure translation along x: F = [t]x with t = (1, 0, 0); the epipolar lines are the
        // rows y = const, so the distance is |y' - y|.
        let f = Fundamental(Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0));
        let p = |x: f32, y: f32| Point2::from_f32(x, y);
        let kf = [p(10.0, 20.0), p(50.0, 60.0), p(5.0, 5.0)];
        let cur = [p(30.0, 20.5), p(70.0, 63.0), p(9.0, 5.0)];
        let mut status = [true, true, false];
        assert!((f.epipolar_distance((10.0, 20.0), (30.0, 20.5)).unwrap() - 0.5).abs() < 1e-5);
        assert_eq!(epipolar_filter(&f, &kf, &cur, 1.0, &mut status), 1);
        assert_eq!(status, [true, false, false]);
    }
}
