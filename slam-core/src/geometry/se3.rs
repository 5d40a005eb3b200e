//! Rigid motions: the pose type [`Pose`] (a rotation and a translation), its composition and
//! inverse, the exponential and logarithm maps of SE(3), and Euler angles of a rotation.
//!
//! ## Conventions
//!
//! A `Pose` maps points of a *source* frame into a *target* frame: `p_target = R p_source + t`.
//! Name variables after what they map, `a_from_b`, so that composition reads like a chain:
//! `a_from_b.compose(&b_from_c)` is `a_from_c`. The tracker's per-frame output is
//! `world_from_camera`; PnP estimates `camera_from_world`; one is the [`Pose::inverse`] of the
//! other.
//!
//! Tangent vectors are `[rho, omega]`, translation part first, in the order of Sophus and of
//! Barfoot's book: `exp([rho, omega]) = (exp(omega^), V(omega) rho)` with Rodrigues' formula
//!
//! ```text
//! exp(omega^) = I + A w^ + B w^2,     V(omega) = I + B w^ + C w^2,     theta = |omega|,
//! A = sin(theta)/theta,  B = (1 - cos(theta))/theta^2,  C = (theta - sin(theta))/theta^3,
//! ```
//!
//! where `w^` is the cross-product matrix of `omega`. For `theta < 1e-2` the coefficients come from
//! their Taylor series (to `theta^4`), which are exact to `f32` precision there and avoid the
//! cancellation of the closed forms. The logarithm finds `theta = atan2(sin, cos)` from the
//! skew and trace parts of `R` (precise everywhere, unlike `acos` near 0), and near `theta = pi`
//! recovers the axis from the symmetric part `(R + R^T)/2 - cos(theta) I = (1 - cos(theta)) n n^T`.
//!
//! Everything is `f32`: the Cortex-M7 FPU is single precision, and `f32` rotations are
//! orthonormal to about `1e-7`, far below the image noise. [`Pose::renormalised`] removes the
//! drift that long chains of compositions accumulate.
// `!(x > eps)` is deliberate throughout: unlike `x <= eps` it is also true when `x` is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{ComplexField, Matrix3, RealField, Rotation3, Vector3};

/// Below this rotation angle (radians) the exp/log maps use Taylor series.
const SMALL_ANGLE: f32 = 1e-2;

/// A rigid motion `p_target = rotation * p_source + translation` (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation from the source frame to the target frame.
    pub rotation: Rotation3<f32>,
    /// Origin of the source frame in target-frame coordinates, in metres.
    pub translation: Vector3<f32>,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// The cross-product matrix `v^` with `v^ x = v x x`.
pub fn hat(v: &Vector3<f32>) -> Matrix3<f32> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The Rodrigues coefficients `(A, B, C)` of the module documentation for `theta^2`.
fn rodrigues_coefficients(theta2: f32) -> (f32, f32, f32) {
    let theta = crate::arch::sqrt_f32(theta2);
    if theta < SMALL_ANGLE {
        let t4 = theta2 * theta2;
        (
            1.0 - theta2 / 6.0 + t4 / 120.0,
            0.5 - theta2 / 24.0 + t4 / 720.0,
            1.0 / 6.0 - theta2 / 120.0 + t4 / 5040.0,
        )
    } else {
        let (s, c) = (ComplexField::sin(theta), ComplexField::cos(theta));
        (
            s / theta,
            (1.0 - c) / theta2,
            (theta - s) / (theta2 * theta),
        )
    }
}

/// The rotation `exp(omega^)` of a rotation vector (axis times angle in radians).
pub fn exp_so3(omega: &Vector3<f32>) -> Rotation3<f32> {
    let (a, b, _) = rodrigues_coefficients(omega.norm_squared());
    let w = hat(omega);
    Rotation3::from_matrix_unchecked(Matrix3::identity() + w * a + w * w * b)
}

/// The rotation vector of a rotation, with angle in `[0, pi]`.
pub fn log_so3(r: &Rotation3<f32>) -> Vector3<f32> {
    let m = r.matrix();
    // 2 sin(theta) n.
    let skew = Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    );
    let cos = ((m.trace() - 1.0) * 0.5).clamp(-1.0, 1.0);
    let sin = (skew.norm() * 0.5).min(1.0);
    let theta = RealField::atan2(sin, cos);
    if theta < SMALL_ANGLE {
        // theta / (2 sin(theta)) = 1/2 + theta^2/12 + ...
        return skew * (0.5 + theta * theta / 12.0);
    }
    if cos > -0.5 {
        return skew * (theta / (2.0 * sin));
    }
    // Near pi the skew part vanishes: take the axis from (R + R^T)/2 - cos I = (1 - cos) n n^T,
    // from the column of its largest diagonal entry, with the sign of the skew part.
    let s = (m + m.transpose()) * 0.5 - Matrix3::identity() * cos;
    let mut k = 0;
    for i in 1..3 {
        if s[(i, i)] > s[(k, k)] {
            k = i;
        }
    }
    let col = s.column(k).into_owned();
    let norm = col.norm();
    if !(norm > 0.0) {
        return Vector3::zeros();
    }
    let mut n = col / norm;
    if n.dot(&skew) < 0.0 {
        n = -n;
    }
    n * theta
}

/// ZYX Euler angles of a rotation, `[roll, pitch, yaw]` in radians, such that
/// `R = Rz(yaw) * Ry(pitch) * Rx(roll)` (rotate about `x` first, then `y`, then `z`, all about
/// the fixed axes; nalgebra's `Rotation3::from_euler_angles` convention). Pitch is in
/// `[-pi/2, pi/2]`, roll and yaw in `(-pi, pi]`. At gimbal lock (`|pitch| = pi/2`) roll is set to
/// 0 and the whole rotation about the vertical goes to yaw.
pub fn euler_zyx(r: &Rotation3<f32>) -> [f32; 3] {
    let m = r.matrix();
    let cp = ComplexField::sqrt(m[(0, 0)] * m[(0, 0)] + m[(1, 0)] * m[(1, 0)]);
    let pitch = RealField::atan2(-m[(2, 0)], cp);
    if cp > 1e-6 {
        let roll = RealField::atan2(m[(2, 1)], m[(2, 2)]);
        let yaw = RealField::atan2(m[(1, 0)], m[(0, 0)]);
        [roll, pitch, yaw]
    } else {
        let yaw = RealField::atan2(-m[(0, 1)], m[(1, 1)]);
        [0.0, pitch, yaw]
    }
}

impl Pose {
    /// The identity motion.
    pub const IDENTITY: Pose = Pose {
        rotation: Rotation3::from_matrix_unchecked(Matrix3::new(
            1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,
        )),
        translation: Vector3::new(0.0, 0.0, 0.0),
    };

    /// A pose from its rotation and translation.
    pub const fn new(rotation: Rotation3<f32>, translation: Vector3<f32>) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// `self * other`: first `other`, then `self` (`a_from_b.compose(&b_from_c) = a_from_c`).
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    /// The inverse motion (`a_from_b.inverse() = b_from_a`).
    pub fn inverse(&self) -> Pose {
        let rt = self.rotation.inverse();
        Pose {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// Maps a source-frame point to the target frame.
    pub fn transform(&self, p: &Vector3<f32>) -> Vector3<f32> {
        self.rotation * p + self.translation
    }

    /// [`Pose::transform`] on arrays.
    pub fn transform_array(&self, p: [f32; 3]) -> [f32; 3] {
        let q = self.transform(&Vector3::from(p));
        [q.x, q.y, q.z]
    }

    /// The exponential map: the pose of the tangent vector `[rho (m), omega (rad)]`.
    pub fn exp(xi: &[f32; 6]) -> Pose {
        let rho = Vector3::new(xi[0], xi[1], xi[2]);
        let omega = Vector3::new(xi[3], xi[4], xi[5]);
        let (a, b, c) = rodrigues_coefficients(omega.norm_squared());
        let w = hat(&omega);
        let w2 = w * w;
        let rotation = Rotation3::from_matrix_unchecked(Matrix3::identity() + w * a + w2 * b);
        let v = Matrix3::identity() + w * b + w2 * c;
        Pose {
            rotation,
            translation: v * rho,
        }
    }

    /// The logarithm map, the inverse of [`Pose::exp`] for rotation angles below `pi`.
    pub fn log(&self) -> [f32; 6] {
        let omega = log_so3(&self.rotation);
        let theta2 = omega.norm_squared();
        let w = hat(&omega);
        // V^-1 = I - w^/2 + (1/theta^2) (1 - A / (2 B)) w^2.
        let theta = crate::arch::sqrt_f32(theta2);
        let d = if theta < SMALL_ANGLE {
            1.0 / 12.0 + theta2 / 720.0
        } else {
            let (a, b, _) = rodrigues_coefficients(theta2);
            (1.0 - a / (2.0 * b)) / theta2
        };
        let vinv = Matrix3::identity() - w * 0.5 + w * w * d;
        let rho = vinv * self.translation;
        [rho.x, rho.y, rho.z, omega.x, omega.y, omega.z]
    }

    /// Rotation angle in radians, in `[0, pi]`.
    pub fn angle(&self) -> f32 {
        log_so3(&self.rotation).norm()
    }

    /// ZYX Euler angles of the rotation, see [`euler_zyx`].
    pub fn euler_zyx(&self) -> [f32; 3] {
        euler_zyx(&self.rotation)
    }

    /// The same pose with its rotation re-orthonormalised (nearest rotation, through a unit
    /// quaternion), for use after long chains of compositions.
    pub fn renormalised(&self) -> Pose {
        let mut r = self.rotation;
        r.renormalize();
        Pose {
            rotation: r,
            translation: self.translation,
        }
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.rotation.matrix().iter().all(|v| v.is_finite())
            && self.translation.iter().all(|v| v.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::random::XorShift32;

    fn uniform(rng: &mut XorShift32, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * (rng.next_u32() as f32 / u32::MAX as f32)
    }

    fn rot_close(a: &Rotation3<f32>, b: &Rotation3<f32>, tol: f32) -> bool {
        (a.matrix() - b.matrix()).abs().max() < tol
    }

    #[test]
    fn exp_log_round_trip() {
        let mut rng = XorShift32::new(7);
        for trial in 0..2000 {
            // Angles from tiny (series branch) to nearly pi.
            let scale = match trial % 4 {
                0 => 1e-5,
                1 => 5e-3,
                2 => 1.0,
                _ => 3.0,
            };
            let mut xi = [0f32; 6];
            for v in xi.iter_mut() {
                *v = uniform(&mut rng, -1.0, 1.0);
            }
            let w = Vector3::new(xi[3], xi[4], xi[5]);
            let n = w.norm().max(1e-9);
            let theta = (scale * uniform(&mut rng, 0.1, 1.0)).min(3.1);
            for v in xi.iter_mut().skip(3) {
                *v *= theta / n;
            }
            let p = Pose::exp(&xi);
            // exp gives a rotation.
            let rrt = p.rotation.matrix() * p.rotation.matrix().transpose();
            assert!((rrt - Matrix3::identity()).abs().max() < 1e-5);
            let back = p.log();
            for k in 0..6 {
                assert!(
                    (back[k] - xi[k]).abs() < 2e-4 * (1.0 + xi[k].abs()),
                    "trial {trial}: {back:?} vs {xi:?}"
                );
            }
        }
    }

    #[test]
    fn log_near_pi_and_identity() {
        let axis = Vector3::new(0.3f32, -0.5, 0.8).normalize();
        for theta in [
            core::f32::consts::PI - 1e-4,
            core::f32::consts::PI - 0.3,
            1e-7,
            0.0,
        ] {
            let r = exp_so3(&(axis * theta));
            let w = log_so3(&r);
            assert!((w - axis * theta).norm() < 1e-3, "theta {theta}: {w:?}");
        }
        // Exactly pi: either sign of the axis is the same rotation.
        let r = exp_so3(&(axis * core::f32::consts::PI));
        let w = log_so3(&r);
        assert!((w.norm() - core::f32::consts::PI).abs() < 1e-3);
        assert!(rot_close(&exp_so3(&w), &r, 1e-3));
    }

    #[test]
    fn compose_inverse_transform() {
        let a = Pose::exp(&[0.1, -0.2, 0.3, 0.4, -0.1, 0.2]);
        let b = Pose::exp(&[-1.0, 0.5, 2.0, -0.3, 0.7, 0.1]);
        let p = Vector3::new(0.5, -1.5, 3.0);
        let ab = a.compose(&b);
        assert!((ab.transform(&p) - a.transform(&b.transform(&p))).norm() < 1e-5);
        let id = a.compose(&a.inverse());
        assert!((id.translation).norm() < 1e-6);
        assert!(rot_close(&id.rotation, &Rotation3::identity(), 1e-6));
        assert!((a.inverse().transform(&a.transform(&p)) - p).norm() < 1e-5);
        assert_eq!(Pose::default(), Pose::IDENTITY);
        assert!(Pose::IDENTITY.log().iter().all(|v| *v == 0.0));
        let r = a.renormalised();
        assert!(rot_close(&r.rotation, &a.rotation, 1e-6));
        assert!(a.is_finite());
    }

    #[test]
    fn euler_zyx_matches_nalgebra_convention() {
        let mut rng = XorShift32::new(3);
        for _ in 0..500 {
            let roll = uniform(&mut rng, -3.1, 3.1);
            let pitch = uniform(&mut rng, -1.5, 1.5);
            let yaw = uniform(&mut rng, -3.1, 3.1);
            let r = Rotation3::from_euler_angles(roll, pitch, yaw);
            // Rz(yaw) Ry(pitch) Rx(roll).
            let manual = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
                * Rotation3::from_axis_angle(&Vector3::y_axis(), pitch)
                * Rotation3::from_axis_angle(&Vector3::x_axis(), roll);
            assert!(rot_close(&r, &manual, 1e-5));
            let e = euler_zyx(&r);
            assert!((e[0] - roll).abs() < 1e-3, "{e:?} vs {roll} {pitch} {yaw}");
            assert!((e[1] - pitch).abs() < 1e-3);
            assert!((e[2] - yaw).abs() < 1e-3);
        }
        // Gimbal lock: still a valid decomposition of the same rotation.
        let r = Rotation3::from_euler_angles(0.3, core::f32::consts::FRAC_PI_2, 0.5);
        let e = euler_zyx(&r);
        assert!(rot_close(
            &Rotation3::from_euler_angles(e[0], e[1], e[2]),
            &r,
            1e-3
        ));
    }
}
