//! The pinhole camera and OpenCV's radial-tangential lens distortion.
//!
//! Coordinates: the camera frame has `x` to the right, `y` down and `z` forward (along the
//! optical axis), in metres. Pixel centres are at integer coordinates, `(column, row)`. A camera
//! point `(X, Y, Z)` with `Z > 0` projects to the *normalised* image point `(X/Z, Y/Z)` and to
//! the pixel `(fx X/Z + cx, fy Y/Z + cy)`.
//!
//! Distortion acts on normalised coordinates, as in OpenCV (`cv::projectPoints`,
//! `cv::undistortPoints`) and in the TUM RGB-D calibration files: with `r^2 = x^2 + y^2`,
//!
//! ```text
//! x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
//! y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y
//! ```
//!
//! [`Distortion::distort`] evaluates this map. It has no closed-form inverse;
//! [`Distortion::undistort`] inverts it with Newton's method on the 2x2 Jacobian, started at the
//! distorted point, for at most [`UNDISTORT_ITERATIONS`] steps (stopping early when a step is
//! below `1e-7` in normalised units, about `5e-5` px at `f = 500`). OpenCV's fixed-point scheme
//! converges only linearly and needs many more steps on strong lenses such as the Kinect's; Newton
//! converges quadratically wherever the map is locally invertible, which it is over the whole
//! image for the usual calibrations (the test checks TUM fr1's).
//!
//! Every function is total: non-finite input gives non-finite or `None` output, never a panic.
// `!(x > eps)` is deliberate throughout: unlike `x <= eps` it is also true when `x` is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

/// Largest number of Newton steps [`Distortion::undistort`] takes: 10. On TUM fr1's lens, over a
/// grid of the 640x480 image every 8 px, the step falls below `1e-7` after 2 to 5 steps (3 for
/// 86% of the points, 5 in the corners); at about 0.1% of the points `f32` rounding keeps it at
/// that level and the loop runs out the 10 steps, already converged.
pub const UNDISTORT_ITERATIONS: u32 = 10;

/// Smallest depth in metres [`PinholeCamera::project`] accepts; nearer points (and points behind
/// the camera) do not project. 1 mm: no depth sensor reports nearer points, and it keeps the
/// projected coordinates far from `f32` overflow.
pub const MIN_PROJECT_DEPTH_M: f32 = 1e-3;

/// Intrinsics of an ideal pinhole camera, in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PinholeCamera {
    /// Focal length along `x` (columns), in pixels.
    pub fx: f32,
    /// Focal length along `y` (rows), in pixels.
    pub fy: f32,
    /// Principal point column, in pixels.
    pub cx: f32,
    /// Principal point row, in pixels.
    pub cy: f32,
}

impl PinholeCamera {
    /// A camera from its intrinsics in pixels.
    pub const fn new(fx: f32, fy: f32, cx: f32, cy: f32) -> Self {
        Self { fx, fy, cx, cy }
    }

    /// TUM RGB-D `freiburg1` colour camera (640x480), from the dataset's calibration page. Its
    /// lens distortion is [`Distortion::TUM_FR1`].
    pub const TUM_FR1: PinholeCamera = PinholeCamera::new(517.3, 516.5, 318.6, 255.3);

    /// True when all intrinsics are finite and both focal lengths are positive.
    pub fn is_valid(&self) -> bool {
        self.fx.is_finite()
            && self.fy.is_finite()
            && self.cx.is_finite()
            && self.cy.is_finite()
            && self.fx > 0.0
            && self.fy > 0.0
    }

    /// Projects a camera-frame point (metres) to a pixel. `None` when the point is nearer than
    /// [`MIN_PROJECT_DEPTH_M`] or behind the camera, or when the result is not finite.
    pub fn project(&self, p_cam: [f32; 3]) -> Option<[f32; 2]> {
        let [x, y, z] = p_cam;
        if !(z >= MIN_PROJECT_DEPTH_M) {
            return None;
        }
        let u = self.fx * x / z + self.cx;
        let v = self.fy * y / z + self.cy;
        (u.is_finite() && v.is_finite()).then_some([u, v])
    }

    /// The normalised image point `((u - cx) / fx, (v - cy) / fy)` of a pixel.
    pub fn normalise(&self, pixel: [f32; 2]) -> [f32; 2] {
        [
            (pixel[0] - self.cx) / self.fx,
            (pixel[1] - self.cy) / self.fy,
        ]
    }

    /// The pixel of a normalised image point, the inverse of [`PinholeCamera::normalise`].
    pub fn denormalise(&self, xn: [f32; 2]) -> [f32; 2] {
        [self.fx * xn[0] + self.cx, self.fy * xn[1] + self.cy]
    }

    /// The camera-frame point (metres) seen at `pixel` at depth `depth_m` along the optical
    /// axis (the `z` coordinate, as depth cameras report it, not the distance along the ray).
    pub fn unproject(&self, pixel: [f32; 2], depth_m: f32) -> [f32; 3] {
        let [x, y] = self.normalise(pixel);
        [x * depth_m, y * depth_m, depth_m]
    }

    /// The unit vector from the optical centre through `pixel`.
    pub fn bearing(&self, pixel: [f32; 2]) -> [f32; 3] {
        let [x, y] = self.normalise(pixel);
        // The norm is at least 1, so the division is safe for finite input.
        let n = crate::arch::sqrt_f32(x * x + y * y + 1.0);
        [x / n, y / n, 1.0 / n]
    }
}

/// OpenCV's radial-tangential (Brown-Conrady, "plumb bob") distortion coefficients, in
/// OpenCV's order `k1, k2, p1, p2, k3`. Acts on normalised image coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Distortion {
    /// Radial coefficient of `r^2`.
    pub k1: f32,
    /// Radial coefficient of `r^4`.
    pub k2: f32,
    /// First tangential coefficient.
    pub p1: f32,
    /// Second tangential coefficient.
    pub p2: f32,
    /// Radial coefficient of `r^6`.
    pub k3: f32,
}

impl Distortion {
    /// No distortion.
    pub const NONE: Distortion = Distortion {
        k1: 0.0,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        k3: 0.0,
    };

    /// TUM RGB-D `freiburg1` colour camera, from the dataset's calibration page.
    pub const TUM_FR1: Distortion = Distortion {
        k1: 0.2624,
        k2: -0.9531,
        p1: -0.0054,
        p2: 0.0026,
        k3: 1.1633,
    };

    /// True when every coefficient is zero.
    pub fn is_none(&self) -> bool {
        *self == Self::NONE
    }

    /// The distorted normalised point of an ideal normalised point `xn`.
    pub fn distort(&self, xn: [f32; 2]) -> [f32; 2] {
        self.eval(xn).0
    }

    /// The distorted map and its Jacobian `[[dxd/dx, dxd/dy], [dyd/dx, dyd/dy]]` at `xn`.
    fn eval(&self, xn: [f32; 2]) -> ([f32; 2], [[f32; 2]; 2]) {
        let Distortion { k1, k2, p1, p2, k3 } = *self;
        let [x, y] = xn;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        // d radial / d r^2.
        let dradial = k1 + r2 * (2.0 * k2 + r2 * 3.0 * k3);
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        let jxx = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x;
        let jxy = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
        let jyy = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x;
        ([xd, yd], [[jxx, jxy], [jxy, jyy]])
    }

    /// The ideal normalised point whose distortion is `xd`: Newton's method from `xd`, at most
    /// [`UNDISTORT_ITERATIONS`] steps (see the module documentation). Returns the last finite
    /// iterate when the map is not invertible there.
    pub fn undistort(&self, xd: [f32; 2]) -> [f32; 2] {
        if self.is_none() {
            return xd;
        }
        let mut x = xd;
        for _ in 0..UNDISTORT_ITERATIONS {
            let (f, j) = self.eval(x);
            let (ex, ey) = (xd[0] - f[0], xd[1] - f[1]);
            let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
            if !(det.abs() > 1e-12) {
                break;
            }
            let dx = (j[1][1] * ex - j[0][1] * ey) / det;
            let dy = (j[0][0] * ey - j[1][0] * ex) / det;
            let next = [x[0] + dx, x[1] + dy];
            if !(next[0].is_finite() && next[1].is_finite()) {
                break;
            }
            x = next;
            if dx.abs() < 1e-7 && dy.abs() < 1e-7 {
                break;
            }
        }
        x
    }

    /// The pixel where `camera` with this lens images the ideal (undistorted) pixel `pixel`.
    pub fn distort_pixel(&self, camera: &PinholeCamera, pixel: [f32; 2]) -> [f32; 2] {
        camera.denormalise(self.distort(camera.normalise(pixel)))
    }

    /// The ideal (undistorted) pixel of a pixel observed through this lens by `camera`.
    pub fn undistort_pixel(&self, camera: &PinholeCamera, pixel: [f32; 2]) -> [f32; 2] {
        camera.denormalise(self.undistort(camera.normalise(pixel)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_unproject_bearing() {
        let cam = PinholeCamera::TUM_FR1;
        assert!(cam.is_valid());
        let p = cam.unproject([100.0, 400.0], 2.5);
        assert!((p[2] - 2.5).abs() < 1e-6);
        let q = cam.project(p).unwrap();
        assert!((q[0] - 100.0).abs() < 1e-3 && (q[1] - 400.0).abs() < 1e-3);
        let b = cam.bearing([100.0, 400.0]);
        let n = (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt();
        assert!((n - 1.0).abs() < 1e-6);
        // The bearing is parallel to the unprojected point.
        let pn = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        for k in 0..3 {
            assert!((b[k] - p[k] / pn).abs() < 1e-6);
        }
        assert!(cam.project([0.0, 0.0, -1.0]).is_none());
        assert!(cam.project([1.0, 0.0, 0.0]).is_none());
        assert!(cam.project([f32::NAN, 0.0, 1.0]).is_none());
        assert!(cam.project([0.0, 0.0, f32::NAN]).is_none());
        assert!(!PinholeCamera::new(0.0, 1.0, 0.0, 0.0).is_valid());
    }

    #[test]
    fn undistort_inverts_distort_over_tum_fr1_image() {
        let cam = PinholeCamera::TUM_FR1;
        let d = Distortion::TUM_FR1;
        let mut worst = 0f32;
        let mut worst_back = 0f32;
        for row in (0..=480).step_by(8) {
            for col in (0..=640).step_by(8) {
                let ideal = [col as f32, row as f32];
                let observed = d.distort_pixel(&cam, ideal);
                let back = d.undistort_pixel(&cam, observed);
                worst = worst.max((back[0] - ideal[0]).abs().max((back[1] - ideal[1]).abs()));
                // And the other way round: distort(undistort(y)) == y for observed pixels.
                let und = d.undistort_pixel(&cam, ideal);
                let again = d.distort_pixel(&cam, und);
                worst_back =
                    worst_back.max((again[0] - ideal[0]).abs().max((again[1] - ideal[1]).abs()));
            }
        }
        assert!(worst < 1e-3, "undistort(distort(x)) off by {worst} px");
        assert!(
            worst_back < 1e-3,
            "distort(undistort(y)) off by {worst_back} px"
        );
        // The lens really moves the corners (the test is not vacuous).
        let corner = d.distort_pixel(&cam, [0.0, 0.0]);
        assert!((corner[0] - 0.0).abs() > 5.0);
    }

    #[test]
    fn distortion_none_and_non_finite() {
        let cam = PinholeCamera::TUM_FR1;
        let p = Distortion::NONE.undistort_pixel(&cam, [12.5, 33.0]);
        assert!((p[0] - 12.5).abs() < 1e-4 && (p[1] - 33.0).abs() < 1e-4);
        let q = Distortion::TUM_FR1.undistort([f32::NAN, 0.0]);
        assert!(q[0].is_nan() || q[0].is_finite());
        let r = Distortion::TUM_FR1.undistort([1e30, -1e30]);
        let _ = r;
    }
}
