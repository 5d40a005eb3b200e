//! Horn/Umeyama alignment of two point sets: the rotation, translation and (for Sim(3)) scale
//! that best map the estimate onto the ground truth in the least-squares sense, as TUM's
//! `evaluate_ate.py` (SE(3)) and evo's `umeyama_alignment` (SE(3) and Sim(3)) compute them.

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::error::{Error, Result};

/// A similarity transform `p -> scale * rotation * p + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Alignment {
    /// The rotation.
    pub rotation: Rotation3<f64>,
    /// The translation.
    pub translation: Vector3<f64>,
    /// The scale (1 for SE(3)).
    pub scale: f64,
}

impl Alignment {
    /// The identity.
    pub fn identity() -> Self {
        Alignment {
            rotation: Rotation3::identity(),
            translation: Vector3::zeros(),
            scale: 1.0,
        }
    }

    /// Maps one point.
    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.scale * (self.rotation * p) + self.translation
    }
}

/// Finds the alignment that maps `model` (the estimate) onto `data` (the ground truth), with
/// scale when `with_scale`. Needs at least two pairs, and a model that is not a single point
/// when `with_scale`.
pub fn umeyama(
    model: &[Vector3<f64>],
    data: &[Vector3<f64>],
    with_scale: bool,
) -> Result<Alignment> {
    if model.len() != data.len() {
        return Err(Error::data(format!(
            "alignment needs as many estimated as reference points ({} and {})",
            model.len(),
            data.len()
        )));
    }
    if model.len() < 2 {
        return Err(Error::data(format!(
            "alignment needs at least 2 point pairs, found {}",
            model.len()
        )));
    }
    let n = model.len() as f64;
    let mean_m = model.iter().sum::<Vector3<f64>>() / n;
    let mean_d = data.iter().sum::<Vector3<f64>>() / n;
    let mut cov = Matrix3::zeros();
    let mut sigma_m = 0.0;
    for (m, d) in model.iter().zip(data) {
        let mc = m - mean_m;
        cov += (d - mean_d) * mc.transpose();
        sigma_m += mc.norm_squared();
    }
    cov /= n;
    sigma_m /= n;
    if !cov.iter().all(|v| v.is_finite()) {
        return Err(Error::data("alignment: the points hold non-finite values"));
    }
    let svd = cov.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(Error::data("alignment: the SVD did not converge"));
    };
    let mut s = Matrix3::identity();
    if u.determinant() * v_t.determinant() < 0.0 {
        s[(2, 2)] = -1.0;
    }
    let r = u * s * v_t;
    let scale = if with_scale {
        if sigma_m <= 0.0 {
            return Err(Error::data(
                "Sim(3) alignment: the estimated positions are all the same point",
            ));
        }
        (Matrix3::from_diagonal(&svd.singular_values) * s).trace() / sigma_m
    } else {
        1.0
    };
    let rotation = Rotation3::from_matrix_unchecked(r);
    let translation = mean_d - scale * (rotation * mean_m);
    Ok(Alignment {
        rotation,
        translation,
        scale,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_similarity() {
        let pts: Vec<Vector3<f64>> = (0..20)
            .map(|i| {
                let t = i as f64 * 0.3;
                Vector3::new(t.sin(), (2.0 * t).cos(), 0.1 * t * t)
            })
            .collect();
        let r = Rotation3::from_euler_angles(0.3, -0.2, 1.1);
        let t = Vector3::new(1.0, -2.0, 0.5);
        let data: Vec<_> = pts.iter().map(|p| 2.5 * (r * p) + t).collect();
        let a = umeyama(&pts, &data, true).unwrap();
        assert!((a.scale - 2.5).abs() < 1e-12);
        assert!(a.rotation.angle_to(&r) < 1e-12);
        assert!((a.translation - t).norm() < 1e-12);
        let a = umeyama(&pts, &data, false).unwrap();
        assert_eq!(a.scale, 1.0);
        assert!(a.rotation.angle_to(&r) < 1e-12);
    }

    #[test]
    fn reflections_are_avoided_and_bad_input_is_an_error() {
        let pts: Vec<Vector3<f64>> =
            vec![Vector3::x(), Vector3::y(), Vector3::z(), Vector3::zeros()];
        let mirrored: Vec<_> = pts.iter().map(|p| Vector3::new(-p.x, p.y, p.z)).collect();
        let a = umeyama(&pts, &mirrored, false).unwrap();
        assert!((a.rotation.matrix().determinant() - 1.0).abs() < 1e-12);
        assert!(umeyama(&pts[..1], &mirrored[..1], false).is_err());
        assert!(umeyama(&pts, &mirrored[..2], false).is_err());
        let same = vec![Vector3::x(); 3];
        assert!(umeyama(&same, &same, true).is_err());
    }
}
