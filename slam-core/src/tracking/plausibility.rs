//! Stage 6 of an ordinary frame, the plausibility check: before a pose is reported, it is
//! measured against what a camera on a robot can do and against the frame's own depth. A
//! pose that fails a rule is not reported: the frame is Lost, and relocalisation takes over.
//! A trajectory may have gaps, never invented poses.
//!
//! Measured on every tracked frame ([`PoseCheck`]), whether or not the rules are enforced:
//!
//! - the step: the camera's translation (metres) and rotation (degrees) since the last frame,
//!   against a speed limit per frame ([`PlausibilityConfig::max_step_m`],
//!   [`PlausibilityConfig::max_step_deg`]);
//! - the deviation from the motion model's prediction, same units;
//! - the PnP inlier ratio (inliers over the points given to PnP) and RMS reprojection error;
//! - the depth agreement: of the inliers whose pixel has a depth in this frame, the share whose
//!   depth is within [`DEPTH_AGREEMENT_TOLERANCE`] of the depth their world point has under the
//!   new pose.
//!
//! Which rules are enforced by default, and at what value, was decided by measuring each
//! against ground truth over the seed sweep (`slam sweep`); `docs/decisions.md` has the
//! figures.

use crate::geometry::camera::PinholeCamera;
use crate::geometry::pnp::PnpResult;
use crate::geometry::se3::Pose;
use crate::image::DepthView;
use crate::tracking::correspondence::CorrespondenceSet;

/// A point's depth agrees with the pose when it is within this fraction of the predicted depth
/// (plus 1 cm): 5%, about four times the depth noise of a Kinect at 3 m.
pub const DEPTH_AGREEMENT_TOLERANCE: f32 = 0.05;

/// The rules of the check, each off when set to its "no limit" value.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct PlausibilityConfig {
    /// Refuse the poses that fail a rule (true), or only measure them (false). Default true.
    pub enforce: bool,
    /// Largest camera translation between two frames, metres (the speed limit times the frame
    /// interval). Default 0.25 (7.5 m/s at 30 Hz). `f32::INFINITY` turns it off.
    pub max_step_m: f32,
    /// Largest camera rotation between two frames, degrees. Default 30 (900 deg/s at 30 Hz).
    pub max_step_deg: f32,
    /// Largest distance between the pose and the motion model's prediction, metres. Default
    /// 0.10: over the 320x240 seed sweep it caught 47 of 143 bad steps and refused 11 of
    /// 17,645 good frames (`docs/decisions.md`).
    pub max_deviation_m: f32,
    /// Fewest PnP inliers per point given to PnP. Default 0 (off).
    pub min_inlier_ratio: f32,
    /// Fewest inliers, as a share of those with depth in this frame, whose depth agrees with
    /// the pose ([`DEPTH_AGREEMENT_TOLERANCE`]). Checked only when at least
    /// [`PlausibilityConfig::min_depth_points`] inliers have depth. Default 0 (off).
    pub min_depth_agreement: f32,
    /// Fewest inliers with depth for the depth rule to apply. Default 10.
    pub min_depth_points: usize,
    /// Fewest PnP inliers of a relocalised pose (which has no prediction to be checked
    /// against). Default 30: in the sweep, 6 of the 8 relocalisations with fewer were wrong
    /// by 4 to 59 cm (ORB-SLAM asks for 50).
    pub min_relocalisation_inliers: usize,
    /// Frames after a refused pose that are still tracked by flow from the last reported pose
    /// (their points are image measurements, good whatever the pose was), each checked with
    /// the step and deviation limits times the frames since that pose, before the tracker
    /// gives up and relocalises. Default 3.
    pub max_unposed_frames: u32,
}

impl Default for PlausibilityConfig {
    fn default() -> Self {
        Self {
            enforce: true,
            max_step_m: 0.25,
            max_step_deg: 30.0,
            max_deviation_m: 0.10,
            min_inlier_ratio: 0.0,
            min_depth_agreement: 0.0,
            min_depth_points: 10,
            min_relocalisation_inliers: 30,
            max_unposed_frames: 3,
        }
    }
}

/// The rule a pose failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Implausible {
    /// The camera moved farther than [`PlausibilityConfig::max_step_m`].
    StepTranslation,
    /// The camera turned more than [`PlausibilityConfig::max_step_deg`].
    StepRotation,
    /// The pose is farther than [`PlausibilityConfig::max_deviation_m`] from the prediction.
    Deviation,
    /// Too few of the points are PnP inliers.
    InlierRatio,
    /// The depth of this frame disagrees with the pose.
    Depth,
}

impl Implausible {
    /// The rule's name, as printed in reports.
    pub const fn name(self) -> &'static str {
        match self {
            Implausible::StepTranslation => "step-translation",
            Implausible::StepRotation => "step-rotation",
            Implausible::Deviation => "deviation",
            Implausible::InlierRatio => "inlier-ratio",
            Implausible::Depth => "depth",
        }
    }
}

/// What the check measured on one pose, and the first rule it failed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PoseCheck {
    /// Camera translation since the last frame, metres.
    pub step_m: f32,
    /// Camera rotation since the last frame, degrees.
    pub step_deg: f32,
    /// Distance of the pose from the prediction, metres.
    pub deviation_m: f32,
    /// Rotation between the pose and the prediction, degrees.
    pub deviation_deg: f32,
    /// PnP inliers over the points given to PnP (0 with no points).
    pub inlier_ratio: f32,
    /// RMS reprojection error of the inliers, pixels.
    pub rms_px: f32,
    /// Inliers with a depth in this frame.
    pub depth_points: usize,
    /// Of those, the share whose depth agrees with the pose (1 with none).
    pub depth_agreement: f32,
    /// The first rule failed, `None` when the pose passed (or nothing was checked).
    pub failed: Option<Implausible>,
}

/// What the check looks at besides the configuration.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CheckInput<'a, 'd, const N: usize> {
    /// The last reported `camera_from_world`.
    pub previous: &'a Pose,
    /// Frames since that pose (1 for the frame after it); the step and deviation limits are
    /// multiplied by it.
    pub frames_since: u32,
    /// The prediction the flow and PnP started from.
    pub predicted: &'a Pose,
    /// The PnP result (its `camera_from_world` is the pose checked).
    pub result: &'a PnpResult,
    /// The set PnP ran on, its status marking the inliers.
    pub set: &'a CorrespondenceSet<N>,
    /// This frame's depth, when it has one.
    pub depth: Option<&'a DepthView<'d>>,
    /// The camera.
    pub camera: &'a PinholeCamera,
}

/// Translation (metres) and rotation (degrees) of the motion from `a` to `b` (both
/// `camera_from_world`): the distance between the two camera centres and the angle between
/// the two orientations.
fn motion_between(a: &Pose, b: &Pose) -> (f32, f32) {
    let m = b.compose(&a.inverse());
    (m.translation.norm(), m.angle().to_degrees())
}

/// Measures the pose of `input.result` and names the first rule of `cfg` it fails.
pub fn check_pose<const N: usize>(
    cfg: &PlausibilityConfig,
    input: &CheckInput<'_, '_, N>,
) -> PoseCheck {
    let pose = &input.result.camera_from_world;
    let (step_m, step_deg) = motion_between(input.previous, pose);
    let (deviation_m, deviation_deg) = motion_between(input.predicted, pose);
    let given = input.set.len();
    let inlier_ratio = if given == 0 {
        0.0
    } else {
        input.result.inliers as f32 / given as f32
    };
    let (depth_points, agreeing) = input
        .depth
        .map_or((0, 0), |d| depth_agreement(pose, input.set, d));
    let depth_agreement = if depth_points == 0 {
        1.0
    } else {
        agreeing as f32 / depth_points as f32
    };
    // A NaN measure fails its rule: `within` is false for it.
    let frames = input.frames_since.max(1) as f32;
    let within = |v: f32, limit: f32| v <= limit * frames;
    let failed = if !within(step_m, cfg.max_step_m) {
        Some(Implausible::StepTranslation)
    } else if !within(step_deg, cfg.max_step_deg) {
        Some(Implausible::StepRotation)
    } else if !within(deviation_m, cfg.max_deviation_m) {
        Some(Implausible::Deviation)
    } else if inlier_ratio < cfg.min_inlier_ratio {
        Some(Implausible::InlierRatio)
    } else if depth_points >= cfg.min_depth_points && depth_agreement < cfg.min_depth_agreement {
        Some(Implausible::Depth)
    } else {
        None
    };
    PoseCheck {
        step_m,
        step_deg,
        deviation_m,
        deviation_deg,
        inlier_ratio,
        rms_px: input.result.rms_px,
        depth_points,
        depth_agreement,
        failed,
    }
}

/// Of the set's inliers whose current pixel has a depth in `depth`, how many there are and
/// how many agree with the depth of their world point under `camera_from_world`.
fn depth_agreement<const N: usize>(
    camera_from_world: &Pose,
    set: &CorrespondenceSet<N>,
    depth: &DepthView<'_>,
) -> (usize, usize) {
    let mut with_depth = 0;
    let mut agreeing = 0;
    let rows = set
        .status()
        .iter()
        .zip(set.world_points())
        .zip(set.current_pixels());
    for ((&inlier, world), px) in rows {
        if !inlier {
            continue;
        }
        let [x, y] = px.to_f32();
        let Some(measured) = depth.metres_at(x, y) else {
            continue;
        };
        let predicted = camera_from_world.transform_array(*world)[2];
        with_depth += 1;
        let tolerance = DEPTH_AGREEMENT_TOLERANCE * predicted.abs() + 0.01;
        if (measured - predicted).abs() <= tolerance {
            agreeing += 1;
        }
    }
    (with_depth, agreeing)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point2;
    use nalgebra::{Rotation3, Vector3};

    const CAM: PinholeCamera = PinholeCamera {
        fx: 500.0,
        fy: 500.0,
        cx: 32.0,
        cy: 32.0,
    };

    fn result(pose: Pose, inliers: usize) -> PnpResult {
        PnpResult {
            camera_from_world: pose,
            inliers,
            rms_px: 0.5,
            samples: 0,
            from_prior: true,
        }
    }

    /// A set of `n` points 2 m in front of the identity camera, all inliers, seen where the
    /// identity pose projects them.
    fn set(n: usize) -> CorrespondenceSet<64> {
        let mut s = CorrespondenceSet::new();
        for i in 0..n {
            let (u, v) = ((i % 8) as f32 * 8.0 + 2.0, (i / 8) as f32 * 8.0 + 2.0);
            let world = CAM.unproject([u, v], 2.0);
            let px = Point2::from_f32(u, v);
            assert!(s.push(i as u16, px, px, world));
        }
        s
    }

    fn pose(t: [f32; 3], deg_about_y: f32) -> Pose {
        Pose::new(
            Rotation3::from_axis_angle(&Vector3::y_axis(), deg_about_y.to_radians()),
            Vector3::from(t),
        )
    }

    fn check(
        cfg: &PlausibilityConfig,
        previous: Pose,
        now: Pose,
        depth_m: Option<f32>,
    ) -> PoseCheck {
        let s = set(40);
        let raw = [(depth_m.unwrap_or(0.0) * 1000.0) as u16; 64 * 64];
        let view = DepthView::new(&raw, 64, 64, 64, 1000, None).unwrap();
        let input = CheckInput {
            previous: &previous,
            frames_since: 1,
            predicted: &previous,
            result: &result(now, 30),
            set: &s,
            depth: depth_m.map(|_| &view),
            camera: &CAM,
        };
        check_pose(cfg, &input)
    }

    #[test]
    fn steps_are_measured_and_limited() {
        let cfg = PlausibilityConfig::default();
        let cfg = PlausibilityConfig {
            max_deviation_m: f32::INFINITY,
            ..cfg
        };
        let c = check(&cfg, Pose::IDENTITY, pose([0.0, 0.0, 0.2], 0.0), None);
        assert!((c.step_m - 0.2).abs() < 1e-5 && c.step_deg.abs() < 1e-3);
        assert_eq!(c.failed, None);
        let c = check(&cfg, Pose::IDENTITY, pose([0.0, 0.0, 0.3], 0.0), None);
        assert_eq!(c.failed, Some(Implausible::StepTranslation));
        let c = check(&cfg, Pose::IDENTITY, pose([0.0, 0.0, 0.0], 29.0), None);
        assert!((c.step_deg - 29.0).abs() < 1e-3, "{c:?}");
        assert_eq!(c.failed, None);
        let c = check(&cfg, Pose::IDENTITY, pose([0.0, 0.0, 0.0], 31.0), None);
        assert_eq!(c.failed, Some(Implausible::StepRotation));
        // A rotation about the camera centre moves the centre nowhere.
        let turned = pose([0.0, 0.0, 0.0], 10.0);
        let c = check(&cfg, turned, turned, None);
        assert!(c.step_m < 1e-6 && c.step_deg < 1e-3, "{c:?}");
        // A NaN pose fails.
        let c = check(&cfg, Pose::IDENTITY, pose([f32::NAN, 0.0, 0.0], 0.0), None);
        assert_eq!(c.failed, Some(Implausible::StepTranslation));
    }

    #[test]
    fn deviation_from_the_prediction_is_limited() {
        let cfg = PlausibilityConfig::default();
        let s = set(40);
        let predicted = pose([0.0, 0.0, 0.05], 0.0);
        let run = |now: Pose| {
            let input = CheckInput {
                previous: &Pose::IDENTITY,
                frames_since: 1,
                predicted: &predicted,
                result: &result(now, 30),
                set: &s,
                depth: None,
                camera: &CAM,
            };
            check_pose(&cfg, &input)
        };
        let c = run(pose([0.0, 0.0, 0.12], 0.0));
        assert!((c.deviation_m - 0.07).abs() < 1e-5, "{c:?}");
        assert_eq!(c.failed, None);
        let c = run(pose([0.0, 0.0, 0.2], 0.0));
        assert!((c.step_m - 0.2).abs() < 1e-5 && (c.deviation_m - 0.15).abs() < 1e-5);
        assert_eq!(c.failed, Some(Implausible::Deviation));
    }

    #[test]
    fn inlier_ratio_rule() {
        let cfg = PlausibilityConfig {
            min_inlier_ratio: 0.8,
            ..PlausibilityConfig::default()
        };
        // 30 inliers of 40 points: 0.75.
        let c = check(&cfg, Pose::IDENTITY, Pose::IDENTITY, None);
        assert!((c.inlier_ratio - 0.75).abs() < 1e-6);
        assert_eq!(c.failed, Some(Implausible::InlierRatio));
    }

    #[test]
    fn depth_agreement_rule() {
        let cfg = PlausibilityConfig {
            min_depth_agreement: 0.9,
            max_deviation_m: f32::INFINITY,
            ..PlausibilityConfig::default()
        };
        // The points are 2 m away under the identity pose.
        let c = check(&cfg, Pose::IDENTITY, Pose::IDENTITY, Some(2.05));
        assert_eq!((c.depth_points, c.depth_agreement), (40, 1.0));
        assert_eq!(c.failed, None);
        // Moved 20 cm back, the points should be 2.2 m away; the depth says 2.05.
        let back = pose([0.0, 0.0, 0.2], 0.0);
        let c = check(&cfg, Pose::IDENTITY, back, Some(2.05));
        assert_eq!((c.depth_points, c.depth_agreement), (40, 0.0));
        assert_eq!(c.failed, Some(Implausible::Depth));
        // With no depth the rule does not apply.
        let c = check(&cfg, Pose::IDENTITY, back, None);
        assert_eq!((c.depth_points, c.failed), (0, None));
    }

    #[test]
    fn measured_only_when_not_enforced() {
        let cfg = PlausibilityConfig {
            enforce: false,
            ..PlausibilityConfig::default()
        };
        // check_pose still names the failure; the tracker decides from `enforce`.
        let c = check(&cfg, Pose::IDENTITY, pose([1.0, 0.0, 0.0], 0.0), None);
        assert_eq!(c.failed, Some(Implausible::StepTranslation));
    }
}
