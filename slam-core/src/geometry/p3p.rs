//! The minimal absolute-pose solver: the camera pose from three bearing vectors and the three
//! world points they see (P3P), following the formulation of Persson and Nordberg, "Lambda Twist:
//! An Accurate Fast Robust Perspective Three Point (P3P) Solver" (ECCV 2018), derived afresh
//! here.
//!
//! ## Method
//!
//! Let `y_i` be the unit bearings and `x_i` the world points. The camera-frame points are
//! `lambda_i y_i` with unknown depths `lambda_i > 0` along the rays. A rigid motion keeps
//! distances, so with `b_ij = y_i . y_j` and `a_ij = |x_i - x_j|^2`
//!
//! ```text
//! lambda_i^2 + lambda_j^2 - 2 b_ij lambda_i lambda_j = a_ij,    ij = 12, 13, 23,
//! ```
//!
//! three quadrics `L^T M_ij L = a_ij` in `L = (lambda_1, lambda_2, lambda_3)`. Eliminating the
//! right-hand sides gives two homogeneous conics, `D1 = a23 M12 - a12 M23` and
//! `D2 = a23 M13 - a13 M23`, with `L^T D1 L = L^T D2 L = 0`, and so `L^T D0 L = 0` for every
//! member `D0 = D1 + g D2` of their pencil. The cubic `det(D1 + g D2) = 0` picks the degenerate
//! members: each is a pair of planes through the origin (a pair of lines in the projective
//! plane), one for each way of pairing the four (complex) solutions. One real root always gives
//! a real pair of planes containing every real solution; we take the real root whose `D0` is
//! farthest from having complex planes (largest `-det K / |K|^2` for the 2x2 restriction `K` of
//! `D0` to the complement of its null vector).
//!
//! On each plane the homogeneous conics `D1` and `D2` are proportional, and restricted to the
//! plane they become binary quadratic forms whose two zero directions are candidate rays of `L`.
//! A ray with all components of one sign gives depths, scaled so that the three distance
//! equations hold on average; three Gauss-Newton steps on the three equations then polish the
//! depths to full precision, and a candidate whose equations are not met to `1e-6` (relative)
//! is dropped. Up to four solutions result.
//!
//! The pose follows from the camera points `lambda_i y_i` and the world points by absolute
//! orientation for three (hence coplanar) points, Horn's (1987) coplanar case: rotate the world
//! triangle's plane onto the camera triangle's, then solve the in-plane rotation in closed form
//! by least squares (2-D Procrustes), and the translation from the centroids. It is the exact
//! rigid motion when the triangles are congruent, which the polished depths make them.
//!
//! ## Precision
//!
//! The solver runs in `f64`. P3P is often ill-conditioned: in the random test scenes, changing
//! one bearing coordinate by a single `f32` rounding (`2e-7`) moves the pose by up to `1e-3`,
//! a condition number of several thousand, and the cubic's roots and the split of nearly
//! degenerate conics lose further digits near configurations where two solutions merge. `f32`
//! arithmetic (7 digits) would leave nothing of the `1e-4` accuracy the test asks for there;
//! in `f64` the solver's own rounding is negligible and the only misses (0.4% of random
//! trials) are the ill-conditioned inputs themselves. Inputs and outputs stay `f32`. On an FPU
//! without double precision (the Cortex-M7's single-precision variant) this costs software
//! floating point for a few hundred operations per call.
//!
//! ## Degenerate input
//!
//! Collinear or coincident world points, parallel or non-finite bearings give no solution.
//! Nothing here panics or returns non-finite poses.
// `!(x > eps)` is deliberate throughout: unlike `x <= eps` it is also true when `x` is NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::geometry::se3::Pose;
use heapless::Vec;
use nalgebra::{ComplexField, Matrix3, Rotation3, Vector3};

/// Up to four P3P solutions, each `camera_from_world`.
pub type P3pSolutions = Vec<Pose, 4>;

/// Relative residual of the distance equations above which a candidate is dropped.
const MAX_RELATIVE_RESIDUAL: f64 = 1e-6;

/// Solves P3P. `bearings[i]` is the direction (any positive length) from the optical centre
/// towards the world point `world[i]` (metres), in camera coordinates. Returns every pose
/// `camera_from_world` (up to four) that puts the three points in front of the camera on their
/// rays; none when the input is degenerate (see the module documentation).
pub fn p3p(bearings: &[[f32; 3]; 3], world: &[[f32; 3]; 3]) -> P3pSolutions {
    let mut out = P3pSolutions::new();
    let Some(y) = unit_bearings(bearings) else {
        return out;
    };
    let x = world.map(|p| Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])));
    if x.iter().any(|p| !p.iter().all(|v| v.is_finite())) {
        return out;
    }
    // Scale the world so that the longest side is 1: the conics are then of order one.
    let a_raw = [
        (x[0] - x[1]).norm_squared(),
        (x[0] - x[2]).norm_squared(),
        (x[1] - x[2]).norm_squared(),
    ];
    let longest = a_raw[0].max(a_raw[1]).max(a_raw[2]);
    if !(longest > 1e-18) || !longest.is_finite() {
        return out;
    }
    // Collinear or coincident points: the triangle's area is negligible against its size.
    let area2 = (x[1] - x[0]).cross(&(x[2] - x[0])).norm_squared();
    if !(area2 > 1e-10 * longest * longest) {
        return out;
    }
    let a = a_raw.map(|v| v / longest);
    let b = [y[0].dot(&y[1]), y[0].dot(&y[2]), y[1].dot(&y[2])];
    // Parallel bearings: two points on one ray.
    if b.iter().any(|v| *v > 1.0 - 1e-12) {
        return out;
    }

    for lambda in solve_depths(&a, &b) {
        let scale = ComplexField::sqrt(longest);
        let cam = [
            y[0] * (lambda[0] * scale),
            y[1] * (lambda[1] * scale),
            y[2] * (lambda[2] * scale),
        ];
        if let Some(pose) = absolute_orientation(&x, &cam) {
            if out.push(pose).is_err() {
                break;
            }
        }
    }
    out
}

/// The bearings as `f64` unit vectors; `None` when one is zero or not finite.
fn unit_bearings(bearings: &[[f32; 3]; 3]) -> Option<[Vector3<f64>; 3]> {
    let mut y = [Vector3::zeros(); 3];
    for (yi, b) in y.iter_mut().zip(bearings) {
        let v = Vector3::new(f64::from(b[0]), f64::from(b[1]), f64::from(b[2]));
        let n = v.norm();
        if !(n > 1e-12) || !n.is_finite() {
            return None;
        }
        *yi = v / n;
    }
    Some(y)
}

/// The matrices of the quadrics `L^T M_ij L = a_ij`, in the order 12, 13, 23.
fn distance_quadrics(b: &[f64; 3]) -> [Matrix3<f64>; 3] {
    let [b12, b13, b23] = *b;
    [
        Matrix3::new(1.0, -b12, 0.0, -b12, 1.0, 0.0, 0.0, 0.0, 0.0),
        Matrix3::new(1.0, 0.0, -b13, 0.0, 0.0, 0.0, -b13, 0.0, 1.0),
        Matrix3::new(0.0, 0.0, 0.0, 0.0, 1.0, -b23, 0.0, -b23, 1.0),
    ]
}

/// Depth triples `(lambda_1, lambda_2, lambda_3)` solving the distance equations (`a` scaled so
/// that its largest entry is 1), each positive and polished; at most four.
fn solve_depths(a: &[f64; 3], b: &[f64; 3]) -> Vec<[f64; 3], 4> {
    let mut out: Vec<[f64; 3], 4> = Vec::new();
    let m = distance_quadrics(b);
    let d1 = normalised(m[0] * a[2] - m[2] * a[0]);
    let d2 = normalised(m[1] * a[2] - m[2] * a[1]);
    let (Some(d1), Some(d2)) = (d1, d2) else {
        return out;
    };

    // det(D1 + g D2) = c0 + c1 g + c2 g^2 + c3 g^3.
    let c0 = d1.determinant();
    let c1 = (adjugate(&d1) * d2).trace();
    let c2 = (d1 * adjugate(&d2)).trace();
    let c3 = d2.determinant();
    // Solve in g or in 1/g, whichever keeps the leading coefficient the larger.
    let swap = c0.abs() > c3.abs();
    let roots = if swap {
        cubic_real_roots(c0, c1, c2, c3)
    } else {
        cubic_real_roots(c3, c2, c1, c0)
    };

    // The degenerate member with the most clearly real pair of planes.
    let mut best: Option<(f64, Vector3<f64>, [Vector3<f64>; 2])> = None;
    for &g in roots.iter() {
        let d0 = if swap { d1 * g + d2 } else { d1 + d2 * g };
        let Some((quality, e3, planes)) = split_degenerate_conic(&d0) else {
            continue;
        };
        if best.as_ref().is_none_or(|(q, _, _)| quality > *q) {
            best = Some((quality, e3, planes));
        }
    }
    let Some((_, e3, planes)) = best else {
        return out;
    };

    let sum_a = a[0] + a[1] + a[2];
    let msum = m[0] + m[1] + m[2];
    for w in planes {
        // Basis of the plane: e3 and w (orthonormal). D1 and D2 are proportional on it; use
        // the one that is larger there.
        let restrict = |d: &Matrix3<f64>| [e3.dot(&(d * e3)), e3.dot(&(d * w)), w.dot(&(d * w))];
        let q1 = restrict(&d1);
        let q2 = restrict(&d2);
        let n1 = q1[0] * q1[0] + 2.0 * q1[1] * q1[1] + q1[2] * q1[2];
        let n2 = q2[0] * q2[0] + 2.0 * q2[1] * q2[1] + q2[2] * q2[2];
        let q = if n1 >= n2 { q1 } else { q2 };
        let Some((dirs, _)) = zero_directions(q[0], q[1], q[2]) else {
            continue;
        };
        for z in dirs {
            let mut dir = e3 * z[0] + w * z[1];
            if dir.sum() < 0.0 {
                dir = -dir;
            }
            if dir.iter().any(|v| *v <= 0.0) {
                continue;
            }
            let denom = dir.dot(&(msum * dir));
            if !(denom > 1e-300) {
                continue;
            }
            let l = dir * ComplexField::sqrt(sum_a / denom);
            let Some(l) = polish_depths([l.x, l.y, l.z], a, b) else {
                continue;
            };
            let duplicate = out
                .iter()
                .any(|o| (0..3).all(|k| (o[k] - l[k]).abs() <= 1e-9 * (1.0 + l[k].abs())));
            if !duplicate && out.push(l).is_err() {
                return out;
            }
        }
    }
    out
}

/// `m / |m|_F`; `None` when `m` is zero or not finite.
fn normalised(m: Matrix3<f64>) -> Option<Matrix3<f64>> {
    let n = m.norm();
    (n > 1e-300 && n.is_finite()).then(|| m / n)
}

/// The adjugate (transposed cofactor matrix) of a 3x3 matrix.
fn adjugate(m: &Matrix3<f64>) -> Matrix3<f64> {
    let c = |r0: usize, r1: usize, c0: usize, c1: usize| {
        m[(r0, c0)] * m[(r1, c1)] - m[(r0, c1)] * m[(r1, c0)]
    };
    Matrix3::new(
        c(1, 2, 1, 2),
        -c(0, 2, 1, 2),
        c(0, 1, 1, 2),
        -c(1, 2, 0, 2),
        c(0, 2, 0, 2),
        -c(0, 1, 0, 2),
        c(1, 2, 0, 1),
        -c(0, 2, 0, 1),
        c(0, 1, 0, 1),
    )
}

/// Splits a rank-2 symmetric `d0` into its pair of planes `L^T d0 L = 0`. Returns the quality
/// `-det K / |K|^2` (positive for a real pair, at most 1/2), the null vector `e3` (the planes'
/// common line) and a unit vector `w_k` orthogonal to `e3` in each plane.
fn split_degenerate_conic(d0: &Matrix3<f64>) -> Option<(f64, Vector3<f64>, [Vector3<f64>; 2])> {
    let r = [
        d0.row(0).transpose(),
        d0.row(1).transpose(),
        d0.row(2).transpose(),
    ];
    // The null vector: the largest cross product of two rows.
    let mut e3 = Vector3::zeros();
    let mut best = 0.0;
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        let c = r[i].cross(&r[j]);
        let n = c.norm_squared();
        if n > best {
            best = n;
            e3 = c;
        }
    }
    if !(best > 1e-24) {
        return None;
    }
    let e3 = e3 / ComplexField::sqrt(best);
    // An orthonormal basis (u, v) of the complement.
    let axis = if e3.x.abs() < 0.6 {
        Vector3::x()
    } else if e3.y.abs() < 0.6 {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let u = e3.cross(&axis).normalize();
    let v = e3.cross(&u);
    let k11 = u.dot(&(d0 * u));
    let k12 = u.dot(&(d0 * v));
    let k22 = v.dot(&(d0 * v));
    let (dirs, quality) = zero_directions(k11, k12, k22)?;
    let planes = dirs.map(|z| {
        let w = u * z[0] + v * z[1];
        w / w.norm()
    });
    if !planes.iter().all(|p| p.iter().all(|c| c.is_finite())) {
        return None;
    }
    Some((quality, e3, planes))
}

/// The two zero directions `(s, t)` of the binary form `k11 s^2 + 2 k12 s t + k22 t^2`, and the
/// quality `-det / |K|^2`. A slightly negative discriminant (relative `1e-9`, rounding) is
/// taken as a double root; a clearly negative one (complex directions) gives `None`.
fn zero_directions(k11: f64, k12: f64, k22: f64) -> Option<([[f64; 2]; 2], f64)> {
    let norm2 = k11 * k11 + 2.0 * k12 * k12 + k22 * k22;
    if !(norm2 > 1e-300) || !norm2.is_finite() {
        return None;
    }
    let disc = k12 * k12 - k11 * k22;
    let quality = disc / norm2;
    if quality < -1e-9 {
        return None;
    }
    let sq = ComplexField::sqrt(disc.max(0.0));
    // The root without cancellation, then the other from the product of the roots:
    // s/t = q/k11 and s/t = k22/q, i.e. the directions (q, k11) and (k22, q).
    let q = -(k12 + if k12 >= 0.0 { sq } else { -sq });
    let dirs = if q != 0.0 {
        [[q, k11], [k22, q]]
    } else if k11 != 0.0 {
        // k12 = 0 and k22 = 0: the form is k11 s^2, a double direction s = 0.
        [[0.0, 1.0], [0.0, 1.0]]
    } else {
        [[1.0, 0.0], [1.0, 0.0]]
    };
    Some((dirs, quality))
}

/// Real roots of `a x^3 + b x^2 + c x + d` (Cardano / the trigonometric form, then two Newton
/// steps each). Falls back to the quadratic when `a` is negligible.
fn cubic_real_roots(a: f64, b: f64, c: f64, d: f64) -> Vec<f64, 3> {
    // Each branch below pushes at most three roots (two for the quadratic, one for the linear
    // case, one or three for the cubic), so no push can fail.
    let mut out: Vec<f64, 3> = Vec::new();
    let scale = b.abs().max(c.abs()).max(d.abs());
    if !(a.abs() > 1e-12 * scale) {
        // Quadratic b x^2 + c x + d (or linear).
        if b.abs() > 1e-12 * scale {
            let disc = c * c - 4.0 * b * d;
            if disc >= 0.0 {
                let sq = ComplexField::sqrt(disc);
                let q = -0.5 * (c + if c >= 0.0 { sq } else { -sq });
                if q != 0.0 {
                    let _ = out.push(d / q);
                }
                let _ = out.push(q / b);
            }
        } else if c.abs() > 0.0 {
            let _ = out.push(-d / c);
        }
        out.retain(|r| r.is_finite());
        return out;
    }
    let (b, c, d) = (b / a, c / a, d / a);
    let shift = b / 3.0;
    let p = c - b * shift;
    let q = 2.0 * shift * shift * shift - shift * c + d;
    let half_q = 0.5 * q;
    let third_p = p / 3.0;
    let disc = half_q * half_q + third_p * third_p * third_p;
    if disc > 0.0 {
        let sq = ComplexField::sqrt(disc);
        let u = ComplexField::cbrt(-half_q - if half_q >= 0.0 { sq } else { -sq });
        let t = if u != 0.0 { u - third_p / u } else { 0.0 };
        let _ = out.push(t - shift);
    } else if third_p < 0.0 {
        let r = ComplexField::sqrt(-third_p);
        let cos_arg = (-half_q / (r * r * r)).clamp(-1.0, 1.0);
        let phi = ComplexField::acos(cos_arg) / 3.0;
        for k in 0..3 {
            let angle = phi - 2.0 * core::f64::consts::PI * f64::from(k) / 3.0;
            let _ = out.push(2.0 * r * ComplexField::cos(angle) - shift);
        }
    } else {
        // p = q = 0: a triple root.
        let _ = out.push(-shift);
    }
    for root in out.iter_mut() {
        for _ in 0..2 {
            let f = ((*root + b) * *root + c) * *root + d;
            let df = (3.0 * *root + 2.0 * b) * *root + c;
            if df.abs() > 1e-300 {
                let next = *root - f / df;
                if next.is_finite() {
                    *root = next;
                }
            }
        }
    }
    out.retain(|r| r.is_finite());
    out
}

/// Gauss-Newton on the three distance equations from `l`; returns the polished depths when they
/// are positive and meet the equations to [`MAX_RELATIVE_RESIDUAL`].
fn polish_depths(mut l: [f64; 3], a: &[f64; 3], b: &[f64; 3]) -> Option<[f64; 3]> {
    let pairs = [(0usize, 1usize), (0, 2), (1, 2)];
    let residual = |l: &[f64; 3]| {
        let mut r = [0f64; 3];
        for (k, &(i, j)) in pairs.iter().enumerate() {
            r[k] = l[i] * l[i] + l[j] * l[j] - 2.0 * b[k] * l[i] * l[j] - a[k];
        }
        r
    };
    let norm = |r: &[f64; 3]| r[0].abs().max(r[1].abs()).max(r[2].abs());
    let mut r = residual(&l);
    for _ in 0..3 {
        let mut j = [[0f64; 3]; 3];
        for (k, &(i, jj)) in pairs.iter().enumerate() {
            j[k][i] = 2.0 * (l[i] - b[k] * l[jj]);
            j[k][jj] = 2.0 * (l[jj] - b[k] * l[i]);
        }
        let jm = Matrix3::from_fn(|r_, c_| j[r_][c_]);
        let Some(step) = jm.lu().solve(&Vector3::new(r[0], r[1], r[2])) else {
            break;
        };
        let next = [l[0] - step.x, l[1] - step.y, l[2] - step.z];
        let rn = residual(&next);
        if !(norm(&rn) < norm(&r)) {
            break;
        }
        l = next;
        r = rn;
    }
    let ok = l.iter().all(|v| *v > 0.0 && v.is_finite()) && norm(&r) <= MAX_RELATIVE_RESIDUAL;
    ok.then_some(l)
}

/// The rigid motion taking the three world points onto the three camera points (Horn's coplanar
/// case, see the module documentation), as an `f32` pose; `None` when a triangle is degenerate.
fn absolute_orientation(world: &[Vector3<f64>; 3], cam: &[Vector3<f64>; 3]) -> Option<Pose> {
    let cw = (world[0] + world[1] + world[2]) / 3.0;
    let cc = (cam[0] + cam[1] + cam[2]) / 3.0;
    let xw = world.map(|p| p - cw);
    let xc = cam.map(|p| p - cc);
    let frame = |p: &[Vector3<f64>; 3]| -> Option<Matrix3<f64>> {
        let n = (p[1] - p[0]).cross(&(p[2] - p[0]));
        let nn = n.norm();
        // The centred point farthest from the centroid fixes the in-plane axis.
        let mut u = p[0];
        for q in &p[1..] {
            if q.norm_squared() > u.norm_squared() {
                u = *q;
            }
        }
        let un = u.norm();
        if !(nn > 1e-300 && un > 1e-300) {
            return None;
        }
        let n = n / nn;
        let u = u / un;
        let v = n.cross(&u);
        Some(Matrix3::from_columns(&[u, v, n]))
    };
    let fw = frame(&xw)?;
    let fc = frame(&xc)?;
    // In-plane coordinates, then the 2-D rotation that best aligns them.
    let (mut sc, mut ss) = (0.0, 0.0);
    for (pw, pc) in xw.iter().zip(&xc) {
        let w2 = fw.transpose() * pw;
        let c2 = fc.transpose() * pc;
        sc += w2.x * c2.x + w2.y * c2.y;
        ss += w2.x * c2.y - w2.y * c2.x;
    }
    let h = ComplexField::sqrt(sc * sc + ss * ss);
    if !(h > 1e-300) {
        return None;
    }
    let (cos, sin) = (sc / h, ss / h);
    let rz = Matrix3::new(cos, -sin, 0.0, sin, cos, 0.0, 0.0, 0.0, 1.0);
    let r = fc * rz * fw.transpose();
    let t = cc - r * cw;
    let pose = Pose::new(
        Rotation3::from_matrix_unchecked(r.cast::<f32>()),
        t.cast::<f32>(),
    );
    pose.is_finite().then_some(pose)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::random::XorShift32;

    fn uniform(rng: &mut XorShift32, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (f64::from(rng.next_u32()) / f64::from(u32::MAX))
    }

    /// A random rotation (uniform axis, angle up to pi) and a translation.
    fn random_pose(rng: &mut XorShift32) -> Pose {
        let axis = Vector3::new(
            uniform(rng, -1.0, 1.0),
            uniform(rng, -1.0, 1.0),
            uniform(rng, -1.0, 1.0),
        );
        let angle = uniform(rng, 0.0, core::f64::consts::PI);
        let omega = (axis.normalize() * angle).cast::<f32>();
        let t = Vector3::new(
            uniform(rng, -2.0, 2.0),
            uniform(rng, -2.0, 2.0),
            uniform(rng, -2.0, 2.0),
        )
        .cast::<f32>();
        Pose::new(crate::geometry::se3::exp_so3(&omega), t)
    }

    /// Relative pose error: rotation (max entry difference) and translation relative to the
    /// scene scale.
    fn pose_error(a: &Pose, b: &Pose, scale: f32) -> f32 {
        let dr = (a.rotation.matrix() - b.rotation.matrix()).abs().max();
        let dt = (a.translation - b.translation).norm() / scale;
        dr.max(dt)
    }

    /// A random scene: points in front of the camera at 0.5..6 m, seen through `pose`.
    fn scene(rng: &mut XorShift32, pose: &Pose) -> ([[f32; 3]; 3], [[f32; 3]; 3]) {
        let inv = pose.inverse();
        let mut bearings = [[0f32; 3]; 3];
        let mut world = [[0f32; 3]; 3];
        for i in 0..3 {
            let z = uniform(rng, 0.5, 6.0);
            let pc = Vector3::new(
                (uniform(rng, -0.6, 0.6) * z) as f32,
                (uniform(rng, -0.45, 0.45) * z) as f32,
                z as f32,
            );
            let pw = inv.transform(&pc);
            world[i] = [pw.x, pw.y, pw.z];
            // Bearing from the world point through the (f32) pose, so the data are consistent.
            let back = pose.transform(&pw);
            bearings[i] = [back.x, back.y, back.z];
        }
        (bearings, world)
    }

    /// How far the solution nearest to `pose` moves when one bearing coordinate changes by
    /// `2e-7` (relative, about one `f32` rounding): the conditioning of the problem itself.
    fn sensitivity(bearings: &[[f32; 3]; 3], world: &[[f32; 3]; 3], pose: &Pose) -> f32 {
        let nearest = |sols: &P3pSolutions| {
            sols.iter()
                .min_by(|a, b| {
                    pose_error(a, pose, 1.0)
                        .partial_cmp(&pose_error(b, pose, 1.0))
                        .unwrap()
                })
                .copied()
        };
        let mut b2 = *bearings;
        b2[0][0] *= 1.0 + 2e-7;
        match (nearest(&p3p(bearings, world)), nearest(&p3p(&b2, world))) {
            (Some(a), Some(b)) => pose_error(&a, &b, 1.0),
            _ => f32::INFINITY,
        }
    }

    #[test]
    fn true_pose_is_among_the_solutions() {
        let mut rng = XorShift32::new(12345);
        let trials = 1000;
        let mut found = 0;
        let mut skipped = 0;
        let mut ill_conditioned = 0;
        let mut worst_found = 0f32;
        let mut count_hist = [0usize; 5];
        for _ in 0..trials {
            let pose = random_pose(&mut rng);
            let (bearings, world) = scene(&mut rng, &pose);
            // Skip thin triangles (area under 5% of the longest side squared): nearly
            // collinear points, degenerate for P3P.
            let w = world.map(|p| Vector3::new(p[0], p[1], p[2]));
            let area = (w[1] - w[0]).cross(&(w[2] - w[0])).norm();
            let longest = (w[0] - w[1])
                .norm()
                .max((w[0] - w[2]).norm())
                .max((w[1] - w[2]).norm());
            if area < 0.05 * longest * longest {
                skipped += 1;
                continue;
            }
            let sols = p3p(&bearings, &world);
            count_hist[sols.len()] += 1;
            let scale = pose.translation.norm().max(1.0);
            let best = sols
                .iter()
                .map(|s| pose_error(s, &pose, scale))
                .fold(f32::INFINITY, f32::min);
            for s in &sols {
                assert!(s.is_finite());
                let rrt = s.rotation.matrix() * s.rotation.matrix().transpose();
                assert!((rrt - Matrix3::identity()).abs().max() < 1e-4);
                assert!(s.rotation.matrix().determinant() > 0.0);
            }
            if best < 1e-4 {
                found += 1;
                worst_found = worst_found.max(best);
            } else {
                // Only a problem whose solution moves by 1e-5 or more under one rounding of
                // the input may miss: there the f32 input, not the solver, limits accuracy.
                let moved = sensitivity(&bearings, &world, &pose);
                assert!(
                    moved > 1e-5,
                    "missed a well-conditioned pose: error {best:e}, sensitivity {moved:e}, \
                     {} solutions, bearings {bearings:?}, world {world:?}",
                    sols.len()
                );
                ill_conditioned += 1;
            }
        }
        let tested = trials - skipped;
        let rate = found as f64 / tested as f64;
        std::println!(
            "p3p: true pose found to 1e-4 in {found}/{tested} trials ({:.2}%; {skipped} thin \
             triangles skipped, {ill_conditioned} misses all ill-conditioned), worst error \
             {worst_found:e}, solution counts 0..4: {count_hist:?}",
            rate * 100.0
        );
        assert!(rate > 0.99, "pass rate {rate}");
    }

    #[test]
    fn solutions_reproject_the_three_points() {
        let mut rng = XorShift32::new(99);
        for _ in 0..200 {
            let pose = random_pose(&mut rng);
            let (bearings, world) = scene(&mut rng, &pose);
            for s in p3p(&bearings, &world) {
                for i in 0..3 {
                    let pc = s.transform(&Vector3::from(world[i]));
                    let b = Vector3::from(bearings[i]).normalize();
                    assert!(pc.z > 0.0);
                    assert!((pc.normalize() - b).norm() < 1e-3);
                }
            }
        }
    }

    #[test]
    fn degenerate_input_gives_no_solution() {
        let b = [[0.1, 0.0, 1.0], [0.0, 0.1, 1.0], [-0.1, -0.1, 1.0]];
        // Collinear world points.
        let collinear = [[0.0, 0.0, 2.0], [0.5, 0.5, 2.0], [1.0, 1.0, 2.0]];
        assert!(p3p(&b, &collinear).is_empty());
        // Coincident world points.
        let same = [[1.0, 2.0, 3.0]; 3];
        assert!(p3p(&b, &same).is_empty());
        let world = [[0.0, 0.0, 2.0], [1.0, 0.0, 2.0], [0.0, 1.0, 2.0]];
        // Coincident bearings.
        let b2 = [[0.1, 0.0, 1.0], [0.1, 0.0, 1.0], [-0.1, -0.1, 1.0]];
        assert!(p3p(&b2, &world).is_empty());
        // Zero and non-finite bearings or points.
        let b3 = [[0.0, 0.0, 0.0], [0.1, 0.0, 1.0], [-0.1, -0.1, 1.0]];
        assert!(p3p(&b3, &world).is_empty());
        let b4 = [[f32::NAN, 0.0, 1.0], [0.1, 0.0, 1.0], [-0.1, -0.1, 1.0]];
        assert!(p3p(&b4, &world).is_empty());
        let w5 = [[f32::INFINITY, 0.0, 2.0], [1.0, 0.0, 2.0], [0.0, 1.0, 2.0]];
        assert!(p3p(&b, &w5).is_empty());
        // Arbitrary junk: finite poses or nothing, never a panic.
        let mut rng = XorShift32::new(5);
        for _ in 0..2000 {
            let mut bb = [[0f32; 3]; 3];
            let mut ww = [[0f32; 3]; 3];
            for i in 0..3 {
                for k in 0..3 {
                    bb[i][k] = uniform(&mut rng, -1.0, 1.0) as f32;
                    ww[i][k] = uniform(&mut rng, -1.0, 1.0) as f32;
                }
            }
            for s in p3p(&bb, &ww) {
                assert!(s.is_finite());
            }
        }
    }

    #[test]
    fn binary_form_zero_directions() {
        let on_form = |k: [f64; 3], z: [f64; 2]| {
            let v = k[0] * z[0] * z[0] + 2.0 * k[1] * z[0] * z[1] + k[2] * z[1] * z[1];
            let n = z[0] * z[0] + z[1] * z[1];
            n > 0.0 && v.abs() < 1e-12 * n
        };
        for k in [
            [1.0, 0.5, -2.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 3.0],
            [3.0, 0.0, 0.0],
            [1.0, 1.0, 1.0],
            [-1e-8, 2.0, 1e8],
        ] {
            let (dirs, quality) = zero_directions(k[0], k[1], k[2]).unwrap();
            assert!(quality >= 0.0);
            for z in dirs {
                assert!(on_form(k, z), "{k:?}: {z:?}");
            }
        }
        // Complex directions.
        assert!(zero_directions(1.0, 0.0, 1.0).is_none());
        assert!(zero_directions(0.0, 0.0, 0.0).is_none());
        assert!(zero_directions(f64::NAN, 0.0, 1.0).is_none());
    }

    #[test]
    fn cubic_roots() {
        // (x - 1)(x - 2)(x + 3) = x^3 - 7x + 6.
        let mut r = cubic_real_roots(1.0, 0.0, -7.0, 6.0);
        r.sort_unstable_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(r.len(), 3);
        for (got, want) in r.iter().zip([-3.0, 1.0, 2.0]) {
            assert!((got - want).abs() < 1e-12);
        }
        // x^3 + x + 1: one real root.
        let r = cubic_real_roots(1.0, 0.0, 1.0, 1.0);
        assert_eq!(r.len(), 1);
        assert!((r[0] * r[0] * r[0] + r[0] + 1.0).abs() < 1e-12);
        // Degenerate leading coefficient: 2x^2 - 8 = 0.
        let mut r = cubic_real_roots(0.0, 2.0, 0.0, -8.0);
        r.sort_unstable_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(r.len(), 2);
        assert!((r[0] + 2.0).abs() < 1e-12 && (r[1] - 2.0).abs() < 1e-12);
    }
}
