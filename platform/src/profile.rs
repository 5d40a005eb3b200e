//! Tracker profiles for `slam run --profile`: the host's full tracker, or the firmware's
//! embedded one run on the host.
//!
//! The embedded profile is the Cortex-M7 firmware's tracker (`slam_core::tracking::embedded`:
//! 320x240, 200 points per keyframe, 2 keyframes, 1024 extractor candidates, a 7x7 LK window)
//! with the same configuration, so a host run computes what the firmware would on the same
//! frames. A 640x480 dataset is first scaled to 320x240 on the host:
//!
//! - gray: the mean of each 2x2 block, rounded to nearest (`(a + b + c + d + 2) / 4`), what
//!   OpenCV's `resize(INTER_AREA)` gives for an exact halving;
//! - depth: the mean of the block's valid samples when they lie within 3% of each other (a
//!   smooth surface), else none: averaging across a depth edge would make a point in the air;
//! - masks of moving objects: a block is moving when any of its pixels is;
//! - intrinsics: `f' = f / 2`, and `c' = (c + 0.5) / 2 - 0.5` for the pixel-centre convention.

use slam_core::tracking::embedded::{EMBEDDED_HEIGHT, EMBEDDED_WIDTH};

use crate::dataset::camera::Camera;
use crate::error::{Error, Result};

/// Which tracker `slam run` uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Profile {
    /// The host tracker at the dataset's resolution (1000 points per keyframe, 8 keyframes).
    #[default]
    Full,
    /// The firmware's tracker at 320x240, the dataset scaled down to it.
    Embedded,
}

/// Largest relative spread of a 2x2 depth block that is averaged (3%).
pub const DEPTH_BLOCK_SPREAD: f64 = 0.03;

/// The factor by which a `width x height` dataset is scaled down for the embedded profile: 1
/// for 320x240 and 2 for 640x480. Other sizes are an error naming `what` (the dataset).
pub fn embedded_factor(width: u32, height: u32, what: &str) -> Result<usize> {
    let (w, h) = (EMBEDDED_WIDTH, EMBEDDED_HEIGHT);
    match (usize::try_from(width), usize::try_from(height)) {
        (Ok(a), Ok(b)) if (a, b) == (w, h) => Ok(1),
        (Ok(a), Ok(b)) if (a, b) == (2 * w, 2 * h) => Ok(2),
        _ => Err(Error::data(format!(
            "{what}: the embedded profile tracks {w}x{h} frames and scales 640x480 ones down to \
             them; the camera is {width}x{height}"
        ))),
    }
}

/// The intrinsics of `camera` scaled down by `factor` (1 or 2), pixel centres kept.
pub fn scaled_camera(camera: &Camera, factor: usize) -> Camera {
    let k = u32::try_from(factor.max(1)).unwrap_or(1);
    let s = f64::from(k);
    Camera {
        width: camera.width / k,
        height: camera.height / k,
        fx: camera.fx / s,
        fy: camera.fy / s,
        cx: (camera.cx + 0.5) / s - 0.5,
        cy: (camera.cy + 0.5) / s - 0.5,
        ..*camera
    }
}

/// A `width x height` gray image (row-major, packed) halved: each pixel the rounded mean of
/// its 2x2 block. `width` and `height` must be even and `gray` that size.
pub fn halve_gray(gray: &[u8], width: usize, height: usize) -> Vec<u8> {
    halve_with(gray, width, height, |[a, b, c, d]| {
        let sum = u16::from(a) + u16::from(b) + u16::from(c) + u16::from(d);
        u8::try_from((sum + 2) / 4).unwrap_or(u8::MAX)
    })
}

/// A depth image in millimetres (0 = none) halved: the mean of each block's valid samples
/// when they lie within [`DEPTH_BLOCK_SPREAD`] of each other, else 0.
pub fn halve_depth_mm(depth: &[u16], width: usize, height: usize) -> Vec<u16> {
    halve_with(depth, width, height, |block| {
        let valid = block.iter().filter(|&&d| d > 0);
        let (mut lo, mut hi, mut sum, mut n) = (u16::MAX, 0u16, 0u32, 0u32);
        for &d in valid {
            lo = lo.min(d);
            hi = hi.max(d);
            sum += u32::from(d);
            n += 1;
        }
        if n == 0 || f64::from(hi - lo) > DEPTH_BLOCK_SPREAD * f64::from(lo) {
            return 0;
        }
        u16::try_from((sum + n / 2) / n).unwrap_or(u16::MAX)
    })
}

/// A mask (non-zero = moving) halved: a block is moving when any of its pixels is.
pub fn halve_mask(mask: &[u8], width: usize, height: usize) -> Vec<u8> {
    halve_with(mask, width, height, |b| {
        if b.iter().any(|&v| v != 0) {
            255
        } else {
            0
        }
    })
}

/// Each 2x2 block of a `width x height` image reduced to one value by `f` (top-left,
/// top-right, bottom-left, bottom-right). Rows or columns past the last whole block, and
/// pixels missing from a short image, are left out.
fn halve_with<T: Copy>(img: &[T], width: usize, height: usize, f: impl Fn([T; 4]) -> T) -> Vec<T> {
    let (w2, h2) = (width / 2, height / 2);
    let mut out = Vec::with_capacity(w2 * h2);
    if width == 0 {
        return out;
    }
    for rows in img.chunks_exact(2 * width).take(h2) {
        let (top, bottom) = rows.split_at(width);
        for (t, b) in top.chunks_exact(2).zip(bottom.chunks_exact(2)).take(w2) {
            out.push(f([t[0], t[1], b[0], b[1]]));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gray_blocks_are_rounded_means() {
        // 4x2: blocks (0, 1, 2, 3) -> 6 / 4 = 1.5 -> 2, and (10, 20, 30, 41) -> 25.25 -> 25.
        let img = [0, 1, 10, 20, 2, 3, 30, 41];
        assert_eq!(halve_gray(&img, 4, 2), vec![2, 25]);
        assert_eq!(halve_gray(&[255; 16], 4, 4), vec![255; 4]);
    }

    #[test]
    fn depth_blocks_average_only_smooth_surfaces() {
        // (1000, 1010, 1020, 0): within 3%, the mean of the three valid = 1010;
        // (1000, 2000, 1000, 1000): an edge, none; (0, 0, 0, 0): none.
        let d = [1000, 1010, 1000, 2000, 0, 0, 1020, 0, 1000, 1000, 0, 0];
        assert_eq!(halve_depth_mm(&d, 6, 2), vec![1010, 0, 0]);
    }

    #[test]
    fn a_block_with_one_moving_pixel_is_moving() {
        assert_eq!(halve_mask(&[0, 0, 0, 9, 0, 0, 0, 0], 4, 2), vec![0, 255]);
    }

    #[test]
    fn intrinsics_keep_pixel_centres() {
        let cam = Camera::pinhole(640, 480, 525.0, 520.0, 319.5, 239.5);
        let s = scaled_camera(&cam, 2);
        assert_eq!((s.width, s.height), (320, 240));
        assert_eq!((s.fx, s.fy, s.cx, s.cy), (262.5, 260.0, 159.5, 119.5));
        // A point projecting to pixel (x, y) at full size projects to ((x + 0.5) / 2 - 0.5)
        // at half size.
        let (x, z) = (0.3, 2.0);
        let full = cam.fx * x / z + cam.cx;
        let half = s.fx * x / z + s.cx;
        assert!((half - ((full + 0.5) / 2.0 - 0.5)).abs() < 1e-12);
        assert_eq!(scaled_camera(&cam, 1), cam);
    }

    #[test]
    fn only_the_two_sizes_are_accepted() {
        assert_eq!(embedded_factor(320, 240, "d").unwrap(), 1);
        assert_eq!(embedded_factor(640, 480, "d").unwrap(), 2);
        let e = embedded_factor(1280, 720, "dir/x").unwrap_err().to_string();
        assert!(e.contains("dir/x") && e.contains("1280x720"), "{e}");
    }
}
