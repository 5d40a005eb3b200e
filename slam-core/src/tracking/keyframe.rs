//! The keyframe decision of the first seed study: a new keyframe is made when the motion since
//! the last keyframe, `d = a * |t| + b * |theta|`, passes a threshold, or when fewer than 75%
//! of the keyframe's points are still tracked.
//!
//! `t` is the relative translation in metres and `theta` the vector of Euler angles (radians)
//! of the relative rotation, with `a + b = 1`. The weights and threshold are in
//! [`KeyframePolicy`] with their defaults.

/// When to make a new keyframe.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct KeyframePolicy {
    /// Weight `a` of the translation norm (metres); the rotation weight is `1 - a`.
    /// Default 0.5.
    pub translation_weight: f32,
    /// Threshold on `d`. Default 0.1: 0.2 m of pure translation or 0.2 rad (11.5 degrees) of
    /// pure rotation.
    pub threshold: f32,
    /// Make a keyframe when fewer than this fraction of the keyframe's points are tracked.
    /// Default 0.75.
    pub min_tracked_fraction: f32,
}

impl Default for KeyframePolicy {
    fn default() -> Self {
        Self {
            translation_weight: 0.5,
            threshold: 0.1,
            min_tracked_fraction: 0.75,
        }
    }
}

/// Why a keyframe is (or is not) made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum KeyframeReason {
    /// Neither rule fired.
    NotNeeded,
    /// `d` passed the threshold.
    Motion,
    /// Too few reference points are tracked.
    TrackedFraction,
}

impl KeyframePolicy {
    /// The motion measure `d = a |t| + (1 - a) |theta|` for a relative translation `t` (metres)
    /// and relative Euler angles `theta` (radians).
    pub fn motion(&self, t: [f32; 3], theta: [f32; 3]) -> f32 {
        let a = self.translation_weight.clamp(0.0, 1.0);
        let norm =
            |v: [f32; 3]| nalgebra::ComplexField::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        a * norm(t) + (1.0 - a) * norm(theta)
    }

    /// The decision for the given relative motion and tracking counts.
    pub fn decide(
        &self,
        t: [f32; 3],
        theta: [f32; 3],
        tracked: usize,
        reference: usize,
    ) -> KeyframeReason {
        if reference > 0 && (tracked as f32) < self.min_tracked_fraction * reference as f32 {
            return KeyframeReason::TrackedFraction;
        }
        if self.motion(t, theta) > self.threshold {
            return KeyframeReason::Motion;
        }
        KeyframeReason::NotNeeded
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_rules_fire_where_documented() {
        let p = KeyframePolicy::default();
        let z = [0.0; 3];
        assert_eq!(p.decide(z, z, 100, 100), KeyframeReason::NotNeeded);
        assert_eq!(
            p.decide([0.19, 0.0, 0.0], z, 100, 100),
            KeyframeReason::NotNeeded
        );
        assert_eq!(
            p.decide([0.0, 0.21, 0.0], z, 100, 100),
            KeyframeReason::Motion
        );
        assert_eq!(
            p.decide(z, [0.0, 0.0, 0.21], 100, 100),
            KeyframeReason::Motion
        );
        assert_eq!(
            p.decide([0.09, 0.0, 0.0], [0.09, 0.0, 0.0], 100, 100),
            KeyframeReason::NotNeeded
        );
        assert_eq!(p.decide(z, z, 74, 100), KeyframeReason::TrackedFraction);
        assert_eq!(p.decide(z, z, 75, 100), KeyframeReason::NotNeeded);
        assert!((p.motion([0.3, 0.4, 0.0], [0.0; 3]) - 0.25).abs() < 1e-6);
    }
}
