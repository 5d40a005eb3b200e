//! Keyframes: what one holds, where they are kept, when a new one is needed and how it is made
//! (ORB-SLAM's `NeedNewKeyFrame` and `CreateNewKeyFrame`).
//!
//! A keyframe holds the FAST corners of every pyramid level that have depth, back-projected to
//! world points, with their rotated BRIEF descriptors. The tracker keeps the `K` most recent in
//! a ring ([`Keyframes`]) for relocalisation and tracks from the newest.
//!
//! The rule for a new keyframe is the first seed study's: the motion since the last keyframe,
//! `d = a * |t| + b * |theta|`, passes a threshold, or fewer than 75% of the keyframe's points
//! are still tracked. `t` is the relative translation in metres and `theta` the vector of Euler
//! angles (radians) of the relative rotation, with `a + b = 1`. The weights and threshold are
//! in [`KeyframePolicy`] with their defaults.

use fixed::types::I4F12;
use heapless::Vec;

use crate::features::brief::{describe_keypoint, keypoint_describable, Descriptor};
use crate::features::Keypoint;
use crate::geometry::camera::PinholeCamera;
use crate::geometry::se3::Pose;
use crate::geometry::Point2;
use crate::image::{DepthView, FrameAccess, Pyramid};
use crate::tracking::correspondence::CorrespondenceSet;
use crate::tracking::dynamic::DynamicCells;

/// A keyframe point: where it is in the world and how it looked.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MapPoint {
    /// Position in the world frame, metres.
    pub world: [f32; 3],
    /// Where the keyframe saw it, level-0 pixels.
    pub pixel: Point2,
    /// Its intensity-centroid angle in the keyframe.
    pub angle: I4F12,
    /// Pyramid level it was detected on.
    pub level: u8,
    /// Rotated BRIEF descriptor.
    pub descriptor: Descriptor,
    /// Whether it was found on a moving object since (by the dynamic prior or the triangle
    /// voting): it is no longer tracked, nor matched for relocalisation.
    pub moving: bool,
}

/// A keyframe: its pose and points.
#[derive(Debug, Clone)]
pub struct Keyframe<const N: usize> {
    /// Sequence number of the frame it was made from.
    pub frame: u32,
    /// Pose of the keyframe camera in the world (camera to world).
    pub world_from_camera: Pose,
    /// Its points.
    pub points: Vec<MapPoint, N>,
}

/// The `K` most recent keyframes of `N` points each, kept in place: a new keyframe is written
/// into the oldest slot, so no keyframe (`N * 56` bytes of points) is ever built on the stack
/// or moved.
#[derive(Debug)]
pub struct Keyframes<const N: usize, const K: usize> {
    slots: Vec<Keyframe<N>, K>,
    /// Slot of the oldest keyframe.
    head: usize,
    /// Keyframes held.
    len: usize,
}

impl<const N: usize, const K: usize> Default for Keyframes<N, K> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const K: usize> Keyframes<N, K> {
    /// No keyframes.
    pub const fn new() -> Self {
        Self {
            slots: Vec::new(),
            head: 0,
            len: 0,
        }
    }

    /// Number of keyframes held (at most `K`).
    pub fn len(&self) -> usize {
        self.len
    }

    /// True before the first keyframe.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Drops every keyframe.
    pub fn clear(&mut self) {
        self.slots.clear();
        self.head = 0;
        self.len = 0;
    }

    fn slot(&self, i: usize) -> Option<&Keyframe<N>> {
        self.slots.get(self.head.checked_add(i)?.checked_rem(K)?)
    }

    /// The keyframes, oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &Keyframe<N>> {
        (0..self.len).filter_map(move |i| self.slot(i))
    }

    /// The newest keyframe.
    pub fn newest(&self) -> Option<&Keyframe<N>> {
        self.slot(self.len.checked_sub(1)?)
    }

    /// The kept keyframes, oldest first, to change.
    pub fn iter_mut(&mut self) -> impl Iterator<Item = &mut Keyframe<N>> {
        self.slots.iter_mut()
    }

    /// The newest keyframe, to change.
    pub fn newest_mut(&mut self) -> Option<&mut Keyframe<N>> {
        let i = self
            .head
            .checked_add(self.len.checked_sub(1)?)?
            .checked_rem(K)?;
        self.slots.get_mut(i)
    }

    /// The kept keyframe made from frame `frame`, to change.
    pub fn find_mut(&mut self, frame: u32) -> Option<&mut Keyframe<N>> {
        let (head, len) = (self.head, self.len);
        let i = (0..len).find_map(|i| {
            let s = head.checked_add(i)?.checked_rem(K)?;
            (self.slots.get(s)?.frame == frame).then_some(s)
        })?;
        self.slots.get_mut(i)
    }

    /// A cleared slot for a new keyframe: a free one, or the oldest's when all `K` are held
    /// (the oldest keyframe is then retired). `None` only when `K` is 0.
    pub(crate) fn push_slot(
        &mut self,
        frame: u32,
        world_from_camera: Pose,
    ) -> Option<&mut Keyframe<N>> {
        let idx = if self.len < K {
            // A slot is added the first time it is needed (the storage is uninitialised
            // until then, so setting the ring up writes nothing).
            if self.slots.len() <= self.len {
                self.slots
                    .push(Keyframe {
                        frame,
                        world_from_camera,
                        points: Vec::new(),
                    })
                    .ok()?;
            }
            self.len += 1;
            (self.head + self.len - 1).checked_rem(K)?
        } else {
            let i = self.head;
            self.head = (self.head + 1).checked_rem(K)?;
            i
        };
        let kf = self.slots.get_mut(idx)?;
        kf.frame = frame;
        kf.world_from_camera = world_from_camera;
        kf.points.clear();
        Some(kf)
    }
}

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
        let norm = |v: [f32; 3]| crate::arch::sqrt_f32(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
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

/// Whether the camera at `camera_from_world`, with `tracked` points still tracked, needs a new
/// keyframe after `newest` (always, when there is none). The tracked fraction is of the
/// keyframe's points not found moving.
pub fn need_new_keyframe<const N: usize>(
    policy: &KeyframePolicy,
    newest: Option<&Keyframe<N>>,
    camera_from_world: &Pose,
    tracked: usize,
) -> bool {
    let Some(kf) = newest else {
        return true;
    };
    // Motion of the current camera relative to the keyframe camera.
    let rel = camera_from_world.compose(&kf.world_from_camera);
    let t = rel.translation;
    // Points found moving since are not expected to be tracked.
    let reference = kf.points.iter().filter(|p| !p.moving).count();
    let reason = policy.decide([t.x, t.y, t.z], rel.euler_zyx(), tracked, reference);
    reason != KeyframeReason::NotNeeded
}

/// What a keyframe is made from: the frame's keypoints, pyramid and depth, and where the
/// camera was.
#[derive(Debug, Clone, Copy)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct KeyframeSource<'a, 'p, F: FrameAccess> {
    /// Sequence number of the frame.
    pub frame: u32,
    /// The frame's keypoints (all levels, level-0 coordinates).
    pub keypoints: &'a [Keypoint],
    /// The frame's pyramid (for the descriptors).
    pub pyramid: &'a Pyramid<'p, F>,
    /// The frame's depth.
    pub depth: &'a DepthView<'a>,
    /// The camera.
    pub camera: &'a PinholeCamera,
    /// Where the camera was (camera to world).
    pub world_from_camera: Pose,
    /// Depth accepted for a point, metres (near, far).
    pub depth_range_m: (f32, f32),
    /// Fewest usable keypoints for a keyframe.
    pub min_points: usize,
    /// The image cells where a moving object was seen: no keypoint there becomes a point.
    pub excluded: &'a DynamicCells,
}

/// Makes a keyframe from `src` into `keyframes` (retiring the oldest when all are held) and
/// starts `set` on its points. A keypoint becomes a point when its depth is in range, its
/// descriptor pattern fits in its level and `src.excluded` does not exclude it. Returns false, changing nothing, when fewer than
/// `src.min_points` keypoints are usable. `usable` is scratch for one flag per keypoint (the
/// keypoints beyond its capacity are not used).
pub fn create_keyframe<F: FrameAccess, const N: usize, const K: usize>(
    src: &KeyframeSource<'_, '_, F>,
    usable: &mut Vec<bool, N>,
    keyframes: &mut Keyframes<N, K>,
    set: &mut CorrespondenceSet<N>,
) -> bool {
    // First pass: which keypoints become map points, so that the keyframe is only written
    // when there are enough.
    let (near, far) = src.depth_range_m;
    usable.clear();
    for k in src.keypoints.iter().take(N) {
        let (px, py) = (k.x.to_num::<f32>(), k.y.to_num::<f32>());
        let ok = src
            .depth
            .metres_at(px, py)
            .is_some_and(|z| z >= near && z <= far)
            && keypoint_describable(src.pyramid, k)
            && !src.excluded.contains(&Point2::new(k.x, k.y));
        // At most N keypoints (take(N)), so the push fits.
        let _ = usable.push(ok);
    }
    if usable.iter().filter(|&&m| m).count() < src.min_points {
        return false;
    }
    // Second pass, into the keyframe's slot (the oldest keyframe's when all are held).
    let Some(kf) = keyframes.push_slot(src.frame, src.world_from_camera) else {
        return false;
    };
    for (k, _) in src.keypoints.iter().zip(usable.iter()).filter(|(_, &m)| m) {
        let (px, py) = (k.x.to_num::<f32>(), k.y.to_num::<f32>());
        let (Some(z), Some(descriptor)) = (
            src.depth.metres_at(px, py),
            describe_keypoint(src.pyramid, k),
        ) else {
            continue;
        };
        let p_cam = src.camera.unproject([px, py], z);
        let world = src.world_from_camera.transform_array(p_cam);
        let point = MapPoint {
            world,
            pixel: Point2::new(k.x, k.y),
            angle: k.angle,
            level: k.level,
            descriptor,
            moving: false,
        };
        // The keyframe holds N points, one per usable keypoint.
        if kf.points.push(point).is_err() {
            break;
        }
    }
    track_keyframe_points(kf, set);
    true
}

/// Starts `set` (cleared first) on every point of `keyframe` not found moving, each at its
/// keyframe pixel: the points to track into the frame after the keyframe's.
pub fn track_keyframe_points<const N: usize>(
    keyframe: &Keyframe<N>,
    set: &mut CorrespondenceSet<N>,
) {
    set.clear();
    for (i, mp) in keyframe
        .points
        .iter()
        .enumerate()
        .filter(|(_, mp)| !mp.moving)
    {
        // Indices below N <= u16::MAX (checked when the tracker is made); the set holds N.
        let Ok(index) = u16::try_from(i) else {
            break;
        };
        if !set.push(index, mp.pixel, mp.pixel, mp.world) {
            break;
        }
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
