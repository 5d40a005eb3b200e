//! Stage 1 of an ordinary frame, the prediction: the constant-velocity motion model
//! (ORB-SLAM's `TrackWithMotionModel`) says where the camera is, and each point's 3-D position
//! projects to where the flow should start looking for it.

use crate::geometry::camera::PinholeCamera;
use crate::geometry::se3::Pose;
use crate::geometry::Point2;
use crate::tracking::correspondence::CorrespondenceSet;

/// The constant-velocity motion model: the camera moves between this frame and the next as it
/// moved between the last two.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MotionModel {
    /// The last frame-to-frame motion, `camera_from_world(t) * camera_from_world(t-1)^-1`.
    velocity: Pose,
    /// Whether `velocity` was measured (false after initialisation and relocalisation, when
    /// the prediction is "no motion" for want of a better one).
    known: bool,
}

impl Default for MotionModel {
    fn default() -> Self {
        Self::UNKNOWN
    }
}

impl MotionModel {
    /// No motion measured yet (after initialisation and relocalisation): the prediction is
    /// the last pose, and [`MotionModel::is_known`] says it is a guess.
    pub const UNKNOWN: MotionModel = MotionModel {
        velocity: Pose::IDENTITY,
        known: false,
    };

    /// Whether the velocity was measured between two tracked frames.
    pub fn is_known(&self) -> bool {
        self.known
    }

    /// The predicted `camera_from_world` of the next frame, from that of the last one.
    pub fn predict(&self, camera_from_world: &Pose) -> Pose {
        self.velocity.compose(camera_from_world)
    }

    /// The predicted `camera_from_world` `frames` frames after the last one (at least one).
    pub fn predict_after(&self, camera_from_world: &Pose, frames: u32) -> Pose {
        let mut p = self.predict(camera_from_world);
        for _ in 1..frames {
            p = self.velocity.compose(&p);
        }
        p
    }

    /// Takes the motion from `previous` to `current` (both `camera_from_world`).
    pub fn update(&mut self, previous: &Pose, current: &Pose) {
        self.velocity = current.compose(&previous.inverse());
        self.known = true;
    }
}

/// Writes each point's predicted pixel: its world point seen from `predicted`
/// (`camera_from_world`), or where it was in the previous frame when it does not project.
pub fn predict<const N: usize>(
    set: &mut CorrespondenceSet<N>,
    camera: &PinholeCamera,
    predicted: &Pose,
) {
    let (world, previous, out) = set.prediction_io();
    for ((w, p), o) in world.iter().zip(previous).zip(out.iter_mut()) {
        *o = camera
            .project(predicted.transform_array(*w))
            .map_or(*p, |g| Point2::from_f32(g[0], g[1]));
    }
}
