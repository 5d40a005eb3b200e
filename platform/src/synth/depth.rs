//! A Kinect-like depth sensor: range limits, noise whose standard deviation grows with the
//! square of the depth, quantised disparity, holes on the far side of depth edges, and the
//! 16-bit raw values of a depth PNG (`depth * factor`, TUM's factor is 5000).

use crate::synth::noise::{gaussian, hash, stream_key, uniform};
use crate::synth::scene::DepthSpec;

/// Noise streams of the depth model (the colour noise uses stream 1).
const STREAM_DEPTH: u64 = 2;
const STREAM_HOLES: u64 = 3;

/// The measured depth of one true depth `z` (metres) with the Gaussian sample `g`: noise, then
/// disparity quantisation; `None` outside the range.
#[inline]
pub fn measure(spec: &DepthSpec, z: f32, g: f32) -> Option<f32> {
    if !(z >= spec.min_m && z <= spec.max_m) {
        return None;
    }
    let mut m = z + (spec.noise_m + spec.noise_z2 * z * z) * g;
    if spec.disparity_step > 0.0 && m > 0.0 {
        // floor(x + 0.5) by truncation: x is positive here (and `as` saturates).
        let q = ((1.0 / m / spec.disparity_step + 0.5) as u32) as f32 * spec.disparity_step;
        m = if q > 0.0 { 1.0 / q } else { 0.0 };
    }
    (m >= spec.min_m && m <= spec.max_m).then_some(m)
}

/// The raw 16-bit value of a measured depth: `round(m * factor)`, clamped to 1..65535 (0 is
/// reserved for "no depth").
#[inline]
pub fn raw(m: f32, factor: f64) -> u16 {
    (m as f64 * factor + 0.5).clamp(1.0, 65535.0) as u16
}

/// The raw depth image of true depths `z` (`width * height`, row-major) for frame `frame`.
pub fn depth_image(
    spec: &DepthSpec,
    z: &[f32],
    width: usize,
    height: usize,
    seed: u64,
    frame: u64,
) -> Vec<u16> {
    let kd = stream_key(seed, frame, STREAM_DEPTH);
    let kh = stream_key(seed, frame, STREAM_HOLES);
    let mut out = vec![0u16; z.len()];
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            let zi = z[i];
            // On the far side of a depth edge: a neighbour is nearer by more than the threshold.
            let limit = zi * (1.0 - spec.edge_threshold);
            let edge = (x > 0 && z[i - 1] < limit)
                || (x + 1 < width && z[i + 1] < limit)
                || (y > 0 && z[i - width] < limit)
                || (y + 1 < height && z[i + width] < limit);
            if edge && uniform(hash(kh, i as u64)) < spec.edge_hole_probability {
                continue;
            }
            if let Some(m) = measure(spec, zi, gaussian(hash(kd, i as u64))) {
                out[i] = raw(m, spec.factor);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_and_quantisation() {
        let spec = DepthSpec {
            noise_m: 0.0,
            noise_z2: 0.0,
            ..DepthSpec::default()
        };
        assert_eq!(measure(&spec, 0.1, 0.0), None);
        assert_eq!(measure(&spec, 9.0, 0.0), None);
        let m = measure(&spec, 3.0, 0.0).unwrap();
        // The disparity step at 3 m is about z^2 * step = 2.6 cm.
        assert!(
            (m - 3.0).abs() <= 0.5 * 9.0 * spec.disparity_step * 1.01,
            "{m}"
        );
        assert_eq!(raw(1.0, 5000.0), 5000);
        assert_eq!(raw(0.00001, 5000.0), 1);
    }

    #[test]
    fn noise_grows_with_depth_squared() {
        let spec = DepthSpec {
            disparity_step: 0.0,
            ..DepthSpec::default()
        };
        let near = measure(&spec, 1.0, 1.0).unwrap() - 1.0;
        let far = measure(&spec, 4.0, 1.0).unwrap() - 4.0;
        assert!((near - (0.0005 + 0.0019)).abs() < 1e-6);
        assert!((far - (0.0005 + 0.0019 * 16.0)).abs() < 1e-5);
    }

    #[test]
    fn far_side_of_edges_has_holes() {
        let spec = DepthSpec {
            edge_hole_probability: 1.0,
            ..DepthSpec::default()
        };
        let z = [1.0, 1.0, 3.0, 3.0];
        let d = depth_image(&spec, &z, 4, 1, 1, 0);
        assert!(d[1] > 0 && d[2] == 0 && d[3] > 0, "{d:?}");
    }
}
