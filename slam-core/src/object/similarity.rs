//! The box's motion between two frames: a 2-D similarity transform (translation, scale and
//! in-plane rotation) fitted to the tracked corners by RANSAC.
//!
//! The model is `x' = a x - b y + tx`, `y' = b x + a y + ty`, with scale `sqrt(a^2 + b^2)`
//! and angle `atan2(b, a)`. Two correspondences determine it; RANSAC
//! ([`crate::geometry::ransac::ransac_loop`]) draws pairs, counts the corners whose transfer
//! error is under [`RansacConfig::threshold_px`] and refits the best model by least squares on
//! its inliers (closed form, in coordinates centred on the inliers' centroids). The fit
//! reports the RMS transfer error of its inliers, which the tracker uses to detect loss.

use crate::geometry::ransac::ransac_loop;
use crate::geometry::{Point2, RansacConfig};
use crate::Error;

/// Fewest correspondences for a similarity.
pub const SIMILARITY_SAMPLE: usize = 2;

/// A 2-D similarity `x' = a x - b y + tx`, `y' = b x + a y + ty`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Similarity {
    /// `scale * cos(angle)`.
    pub a: f32,
    /// `scale * sin(angle)`.
    pub b: f32,
    /// Translation along x, pixels.
    pub tx: f32,
    /// Translation along y, pixels.
    pub ty: f32,
}

impl Similarity {
    /// The identity.
    pub const IDENTITY: Similarity = Similarity {
        a: 1.0,
        b: 0.0,
        tx: 0.0,
        ty: 0.0,
    };

    /// The similarity of scale `s`, angle `theta` (radians) and translation `(tx, ty)`.
    pub fn from_parts(s: f32, theta: f32, tx: f32, ty: f32) -> Self {
        let (sin, cos) = (libm_sin(theta), libm_cos(theta));
        Self {
            a: s * cos,
            b: s * sin,
            tx,
            ty,
        }
    }

    /// Maps a point.
    pub fn apply(&self, p: [f32; 2]) -> [f32; 2] {
        [
            self.a * p[0] - self.b * p[1] + self.tx,
            self.b * p[0] + self.a * p[1] + self.ty,
        ]
    }

    /// Scale factor.
    pub fn scale(&self) -> f32 {
        nalgebra::ComplexField::sqrt(self.a * self.a + self.b * self.b)
    }

    /// Rotation angle, radians, in `(-pi, pi]`.
    pub fn angle(&self) -> f32 {
        nalgebra::RealField::atan2(self.b, self.a)
    }

    /// Whether every parameter is finite.
    pub fn is_finite(&self) -> bool {
        self.a.is_finite() && self.b.is_finite() && self.tx.is_finite() && self.ty.is_finite()
    }

    /// The exact similarity taking `p0 -> q0` and `p1 -> q1`, or `None` when `p0` and `p1`
    /// (nearly) coincide.
    pub fn from_two(p0: [f32; 2], p1: [f32; 2], q0: [f32; 2], q1: [f32; 2]) -> Option<Self> {
        Self::least_squares([(p0, q0), (p1, q1)].into_iter())
    }

    /// The least-squares similarity of the pairs `(p, q)` (minimises `sum |S p - q|^2`), or
    /// `None` for fewer than two distinct points.
    pub fn least_squares(
        pairs: impl Iterator<Item = ([f32; 2], [f32; 2])> + Clone,
    ) -> Option<Self> {
        let mut n = 0f32;
        let (mut px, mut py, mut qx, mut qy) = (0f32, 0f32, 0f32, 0f32);
        for (p, q) in pairs.clone() {
            n += 1.0;
            px += p[0];
            py += p[1];
            qx += q[0];
            qy += q[1];
        }
        if n < 2.0 {
            return None;
        }
        let (px, py, qx, qy) = (px / n, py / n, qx / n, qy / n);
        // With centred u = p - pbar, v = q - qbar: a = sum(u.v) / sum|u|^2,
        // b = sum(u x v) / sum|u|^2.
        let (mut uu, mut dot, mut cross) = (0f32, 0f32, 0f32);
        for (p, q) in pairs {
            let (ux, uy) = (p[0] - px, p[1] - py);
            let (vx, vy) = (q[0] - qx, q[1] - qy);
            uu += ux * ux + uy * uy;
            dot += ux * vx + uy * vy;
            cross += ux * vy - uy * vx;
        }
        if !(uu > 1e-6) {
            return None;
        }
        let (a, b) = (dot / uu, cross / uu);
        let s = Self {
            a,
            b,
            tx: qx - (a * px - b * py),
            ty: qy - (b * px + a * py),
        };
        s.is_finite().then_some(s)
    }
}

fn libm_sin(v: f32) -> f32 {
    nalgebra::ComplexField::sin(v)
}

fn libm_cos(v: f32) -> f32 {
    nalgebra::ComplexField::cos(v)
}

/// A RANSAC similarity and its support.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SimilarityFit {
    /// The model, refitted on its inliers.
    pub model: Similarity,
    /// Number of inliers.
    pub inliers: usize,
    /// RMS transfer error of the inliers, pixels.
    pub rms_px: f32,
}

/// Squared transfer error of `src -> dst` under `s`.
fn transfer_sq(s: &Similarity, src: &Point2, dst: &Point2) -> f32 {
    let p = s.apply(src.to_f32());
    let q = dst.to_f32();
    (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1])
}

/// Fits the similarity taking `src[i]` to `dst[i]` by RANSAC (see the module
/// documentation) and marks its inliers in `inliers`. Returns `Ok(None)` (every mark false)
/// when no model has two inliers.
///
/// Fails when `src` and `dst` differ in length, `inliers` is shorter, or the threshold is not
/// positive and finite.
pub fn ransac_similarity(
    src: &[Point2],
    dst: &[Point2],
    cfg: &RansacConfig,
    inliers: &mut [bool],
) -> Result<Option<SimilarityFit>, Error> {
    let n = src.len();
    if dst.len() != n || inliers.len() < n {
        return Err(Error::BadParameter(
            "ransac_similarity: src, dst and inliers differ in length",
        ));
    }
    if !(cfg.threshold_px > 0.0) || !cfg.threshold_px.is_finite() {
        return Err(Error::BadParameter("ransac_similarity: threshold_px"));
    }
    let inliers = inliers.get_mut(..n).unwrap_or_default();
    inliers.fill(false);
    let thr2 = cfg.threshold_px * cfg.threshold_px;
    let pair = |i: usize| -> Option<([f32; 2], [f32; 2])> {
        Some((src.get(i)?.to_f32(), dst.get(i)?.to_f32()))
    };
    let hypothesis = |idx: &[usize; SIMILARITY_SAMPLE]| {
        let (p0, q0) = pair(idx[0])?;
        let (p1, q1) = pair(idx[1])?;
        Similarity::from_two(p0, p1, q0, q1)
    };
    let score = |s: &Similarity, marks: &mut [bool]| {
        let mut count = 0;
        for ((m, a), b) in marks.iter_mut().zip(src).zip(dst) {
            *m = transfer_sq(s, a, b) < thr2;
            count += usize::from(*m);
        }
        count
    };
    let refit = |marks: &[bool]| {
        let pairs = src
            .iter()
            .zip(dst)
            .zip(marks)
            .filter(|(_, &m)| m)
            .map(|((a, b), _)| (a.to_f32(), b.to_f32()));
        Similarity::least_squares(pairs)
    };
    let Some((model, count)) =
        ransac_loop::<Similarity, SIMILARITY_SAMPLE>(n, cfg, hypothesis, score, refit, inliers)
    else {
        inliers.fill(false);
        return Ok(None);
    };
    if count < SIMILARITY_SAMPLE {
        inliers.fill(false);
        return Ok(None);
    }
    let mut sum = 0f32;
    for ((a, b), _) in src.iter().zip(dst).zip(inliers.iter()).filter(|(_, &m)| m) {
        sum += transfer_sq(&model, a, b);
    }
    // count >= 2, exactly representable.
    let rms_px = nalgebra::ComplexField::sqrt(sum / count as f32);
    Ok(Some(SimilarityFit {
        model,
        inliers: count,
        rms_px,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::random::XorShift32;

    #[test]
    fn two_points_give_the_exact_transform() {
        let s = Similarity::from_parts(1.3, 0.4, 12.0, -7.0);
        let (p0, p1) = ([10.0, 20.0], [-35.0, 44.0]);
        let got = Similarity::from_two(p0, p1, s.apply(p0), s.apply(p1)).unwrap();
        assert!((got.scale() - 1.3).abs() < 1e-5);
        assert!((got.angle() - 0.4).abs() < 1e-5);
        assert!((got.tx - 12.0).abs() < 1e-3 && (got.ty + 7.0).abs() < 1e-3);
        assert!(Similarity::from_two(p0, p0, p0, p1).is_none());
    }

    #[test]
    fn ransac_recovers_the_motion_among_outliers() {
        let truth = Similarity::from_parts(0.92, -0.15, 30.5, 4.25);
        let mut rng = XorShift32::new(7);
        let mut src = Vec::new();
        let mut dst = Vec::new();
        let mut is_outlier = Vec::new();
        for i in 0..60 {
            let p = [
                100.0 + (rng.below(2000) as f32) / 10.0,
                80.0 + (rng.below(1500) as f32) / 10.0,
            ];
            let mut q = truth.apply(p);
            // Every third point is a gross outlier (a corner that slid onto the background).
            let outlier = i % 3 == 0;
            if outlier {
                q = [q[0] + 15.0 + (rng.below(300) as f32) / 10.0, q[1] - 20.0];
            }
            src.push(Point2::from_f32(p[0], p[1]));
            dst.push(Point2::from_f32(q[0], q[1]));
            is_outlier.push(outlier);
        }
        let mut marks = vec![false; 60];
        let fit = ransac_similarity(&src, &dst, &RansacConfig::default(), &mut marks)
            .unwrap()
            .unwrap();
        assert_eq!(fit.inliers, 40);
        for (m, o) in marks.iter().zip(&is_outlier) {
            assert_eq!(*m, !o);
        }
        assert!((fit.model.scale() - 0.92).abs() < 1e-4);
        assert!((fit.model.angle() + 0.15).abs() < 1e-4);
        // Only the Q16 rounding of the points remains.
        assert!(fit.rms_px < 1e-3, "rms {}", fit.rms_px);
    }

    #[test]
    fn degenerate_and_bad_inputs() {
        let p = [Point2::from_f32(5.0, 5.0); 10];
        let mut marks = [false; 10];
        // Coincident points: no similarity.
        assert_eq!(
            ransac_similarity(&p, &p, &RansacConfig::default(), &mut marks).unwrap(),
            None
        );
        assert!(marks.iter().all(|m| !m));
        assert!(ransac_similarity(&p, &p[..3], &RansacConfig::default(), &mut marks).is_err());
        let cfg = RansacConfig {
            threshold_px: f32::NAN,
            ..RansacConfig::default()
        };
        assert!(ransac_similarity(&p, &p, &cfg, &mut marks).is_err());
        assert_eq!(
            ransac_similarity(&[], &[], &RansacConfig::default(), &mut []).unwrap(),
            None
        );
    }
}
