//! The RGB-D tracker's state machine: frames in, poses out.
//!
//! ```text
//!   Initialising --(keyframe with enough depth)--> Tracking <--> Relocalised
//!        ^                                          |     ^            ^
//!        |                  (too few inliers, or    |     | (plausible |
//!        |                   refused too often)     v     |  again)    |
//!        +----------------------------------------- Lost -+--(descriptor match + PnP)
//! ```
//!
//! Every frame the pyramid is rebuilt (two pyramids used in turn, so that the previous frame
//! stays available). Then, by state:
//!
//! - **Initialising**: the first frame with depth becomes a keyframe at the world origin.
//! - **Tracking / Relocalised**: `track_with_motion_model` (ORB-SLAM's name) runs the stages of an
//!   ordinary frame over the correspondence set; the first frame after a keyframe of
//!   initialisation or relocalisation, which has no measured velocity, starts from the
//!   [`reference_prior`] instead of "no motion". Too few PnP inliers make the state Lost and
//!   the frame gets no pose. A pose is then checked ([`check_pose`]); one that fails a rule is
//!   not reported either (Lost), but the points are kept and the next frames are tracked on
//!   from the last reported pose, up to `PlausibilityConfig::max_unposed_frames`. With a
//!   pose, a new keyframe is made when the keyframe rule says so ([`need_new_keyframe`]).
//! - **Lost**: [`relocalise`] against the recent keyframes (with at least
//!   `PlausibilityConfig::min_relocalisation_inliers` inliers); a relocalised frame becomes a
//!   keyframe when it has depth.

use crate::features::{Extractor, KeypointBuffer};
use crate::geometry::camera::PinholeCamera;
use crate::geometry::se3::Pose;
use crate::image::{Copied, DepthView, Frame, FrameAccess, InPlace, Pyramid};
use crate::sensor::Clock;
use crate::tracking::config::TrackerConfig;
use crate::tracking::correspondence::CorrespondenceSet;
use crate::tracking::cull::{cull_by_orientation, max_angle_change};
use crate::tracking::dynamic::{
    remove_by_prior, remove_by_voting, remove_off_epipolar, DynamicPrior, NoPrior, PointFate,
};
use crate::tracking::flow::track_flow;
use crate::tracking::gate::gate;
use crate::tracking::keyframe::{
    create_keyframe, need_new_keyframe, track_keyframe_points, Keyframe, KeyframeSource,
};
use crate::tracking::monocular::{describe_at, InitialisationWait};
use crate::tracking::output::{FrameOutput, StageCounts, StageTimes, TrackingState};
use crate::tracking::plausibility::{check_pose, CheckInput, PoseCheck};
use crate::tracking::pose::{pose_accepted, solve_pose};
use crate::tracking::predict::{predict, MotionModel};
use crate::tracking::reference::reference_prior;
use crate::tracking::relocalise::{describe_frame, relocalise, RelocaliseParams};
use crate::tracking::resources::{tracker_pixel_bytes, TrackerBuffers, TrackerResources};
use crate::Error;

/// The RGB-D tracker. `N`: points per keyframe; `K`: keyframes kept for relocalisation; `C`:
/// extractor candidates; `F`: how frames are held, [`Copied`] (the default) into its own
/// storage or borrowed [`InPlace`]. It borrows every buffer from a [`TrackerResources`] for
/// `'r`.
pub struct Tracker<'r, const N: usize, const K: usize, const C: usize, F: FrameAccess = Copied> {
    cfg: TrackerConfig,
    camera: PinholeCamera,
    prev: Pyramid<'r, F>,
    cur: Pyramid<'r, F>,
    scratch: &'r mut [u8],
    buf: &'r mut TrackerBuffers<N, K, C>,
    state: TrackingState,
    camera_from_world: Pose,
    motion: MotionModel,
    frame: u32,
    /// Frames since the last reported pose while the tracker coasts on after a refused one
    /// (0 otherwise).
    unposed: u32,
}

impl<const N: usize, const K: usize, const C: usize, F: FrameAccess> core::fmt::Debug
    for Tracker<'_, N, K, C, F>
{
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Tracker")
            .field("state", &self.state)
            .field("frame", &self.frame)
            .field("keyframes", &self.buf.keyframes.len())
            .field("tracked", &self.buf.correspondences.len())
            .finish()
    }
}

impl<'r, const N: usize, const K: usize, const C: usize> Tracker<'r, N, K, C, Copied> {
    /// Processes one frame, copying it into the tracker's pyramid (the frame may change as
    /// soon as this returns). Fails only on a frame of the wrong size; bad content ends in a
    /// defined state.
    pub fn process(
        &mut self,
        frame: &Frame<'_>,
        clock: &mut impl Clock,
    ) -> Result<FrameOutput, Error> {
        self.process_with_prior(frame, &NoPrior, clock)
    }

    /// [`Tracker::process`] with a dynamic prior: the points and keypoints that `prior` marks
    /// as moving are neither tracked nor made keyframe points.
    pub fn process_with_prior(
        &mut self,
        frame: &Frame<'_>,
        prior: &impl DynamicPrior,
        clock: &mut impl Clock,
    ) -> Result<FrameOutput, Error> {
        self.process_with(frame.size(), frame.depth.as_ref(), prior, clock, |p| {
            p.rebuild(&frame.gray)
        })
    }
}

impl<'r, const N: usize, const K: usize, const C: usize> Tracker<'r, N, K, C, InPlace> {
    /// Processes one frame read in place: its gray image becomes level 0 of the current
    /// pyramid without a copy, so it must stay unchanged while the tracker holds it as the
    /// previous frame (until the frame after this one is processed); borrowing it for `'r`
    /// makes the compiler check that. Fails only on a frame of the wrong size.
    pub fn process(
        &mut self,
        frame: Frame<'r>,
        clock: &mut impl Clock,
    ) -> Result<FrameOutput, Error> {
        self.process_with_prior(frame, &NoPrior, clock)
    }

    /// [`Tracker::process`] with a dynamic prior: the points and keypoints that `prior` marks
    /// as moving are neither tracked nor made keyframe points.
    pub fn process_with_prior(
        &mut self,
        frame: Frame<'r>,
        prior: &impl DynamicPrior,
        clock: &mut impl Clock,
    ) -> Result<FrameOutput, Error> {
        self.process_with(frame.size(), frame.depth.as_ref(), prior, clock, |p| {
            p.rebuild(frame.gray)
        })
    }
}

impl<'r, const N: usize, const K: usize, const C: usize, F: FrameAccess> Tracker<'r, N, K, C, F> {
    /// A tracker for `config`'s frames seen by `camera`, with every buffer borrowed from
    /// `resources` (whose pixel storage must hold [`tracker_pixel_bytes`] for `F`).
    pub fn new<S: AsMut<[u8]>>(
        resources: &'r mut TrackerResources<N, K, C, S>,
        config: TrackerConfig,
        camera: PinholeCamera,
    ) -> Result<Self, Error> {
        if !camera.is_valid() {
            return Err(Error::BadParameter("camera intrinsics"));
        }
        if K == 0 || N > usize::from(u16::MAX) || config.extractor.max_features > N {
            return Err(Error::BadParameter(
                "tracker capacities: K >= 1, N <= 65535, max_features <= N",
            ));
        }
        config.pnp.validate()?;
        let (width, height) = (config.width, config.height);
        let pyramid_bytes = Pyramid::<'r, F>::storage_bytes(width, height, &config.pyramid);
        if pyramid_bytes == 0 {
            return Err(Error::BadDimensions { width, height });
        }
        let needed = tracker_pixel_bytes::<F>(width, height, &config.pyramid);
        let storage = resources.pixels.as_mut();
        if storage.len() < needed {
            return Err(Error::BufferTooSmall {
                needed,
                given: storage.len(),
            });
        }
        let (a, rest) = storage.split_at_mut(pyramid_bytes);
        let (b, scratch) = rest.split_at_mut(pyramid_bytes);
        let buf = &mut resources.buffers;
        buf.keyframes.clear();
        buf.correspondences.clear();
        buf.keypoints.clear();
        buf.dynamic.clear();
        Ok(Self {
            cfg: config,
            camera,
            prev: Pyramid::new(width, height, &config.pyramid, a)?,
            cur: Pyramid::new(width, height, &config.pyramid, b)?,
            scratch,
            buf,
            state: TrackingState::Initialising,
            camera_from_world: Pose::IDENTITY,
            motion: MotionModel::UNKNOWN,
            frame: 0,
            unposed: 0,
        })
    }

    /// The current state.
    pub fn state(&self) -> TrackingState {
        self.state
    }

    /// The configuration.
    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    /// The keyframes kept (oldest first).
    pub fn keyframes(&self) -> impl Iterator<Item = &Keyframe<N>> {
        self.buf.keyframes.iter()
    }

    /// The newest keyframe, the one the points are tracked from.
    pub fn newest_keyframe(&self) -> Option<&Keyframe<N>> {
        self.buf.keyframes.newest()
    }

    /// The camera.
    pub fn camera(&self) -> &PinholeCamera {
        &self.camera
    }

    /// Sequence number of the last frame processed (1 for the first).
    pub fn frame(&self) -> u32 {
        self.frame
    }

    /// Moves the keyframe made from frame `frame` to `world_from_camera` and each of its
    /// points `i` to `world_of(i)` when that gives a position (the back end's refinement).
    /// When it is the newest keyframe, the tracked points take the new positions and the
    /// camera keeps its pose relative to the keyframe. Returns false when no kept keyframe
    /// was made from `frame` or the pose is not finite.
    pub fn adjust_keyframe(
        &mut self,
        frame: u32,
        world_from_camera: Pose,
        mut world_of: impl FnMut(usize) -> Option<[f32; 3]>,
    ) -> bool {
        if !world_from_camera.is_finite() {
            return false;
        }
        let newest = self.buf.keyframes.newest().map(|k| k.frame) == Some(frame);
        let Some(kf) = self.buf.keyframes.find_mut(frame) else {
            return false;
        };
        let old = kf.world_from_camera;
        kf.world_from_camera = world_from_camera;
        for (i, mp) in kf.points.iter_mut().enumerate() {
            if let Some(w) = world_of(i).filter(|w| w.iter().all(|v| v.is_finite())) {
                mp.world = w;
            }
        }
        if newest {
            self.buf.correspondences.refresh_world(&kf.points);
            // camera_from_keyframe stays: cfw' = (cfw * wfk_old) * wfk_new^-1.
            let camera_from_keyframe = self.camera_from_world.compose(&old);
            self.camera_from_world = camera_from_keyframe
                .compose(&world_from_camera.inverse())
                .renormalised();
        }
        true
    }

    /// Forgets everything tracked: the keyframes, the points, the pose and the motion. The
    /// next frame with depth starts again as in [`TrackingState::Initialising`]; the frame
    /// numbers go on.
    pub fn reset(&mut self) {
        self.buf.keyframes.clear();
        self.buf.correspondences.clear();
        self.buf.keypoints.clear();
        self.buf.pending.clear();
        self.state = TrackingState::Initialising;
        self.camera_from_world = Pose::IDENTITY;
        self.motion = MotionModel::UNKNOWN;
        self.unposed = 0;
    }

    /// Re-expresses everything the tracker holds in another world frame, `new_from_old`
    /// being the old world's pose in the new one: the keyframes' poses, their points, the
    /// tracked points and the camera (the motion model is relative and stays). Used when a
    /// run relocalises into a loaded map. Returns false, changing nothing, when the pose is
    /// not finite.
    pub fn transform_world(&mut self, new_from_old: &Pose) -> bool {
        if !new_from_old.is_finite() {
            return false;
        }
        for kf in self.buf.keyframes.iter_mut() {
            kf.world_from_camera = new_from_old.compose(&kf.world_from_camera).renormalised();
            for mp in kf.points.iter_mut() {
                mp.world = new_from_old.transform_array(mp.world);
            }
        }
        if let Some(kf) = self.buf.keyframes.newest() {
            self.buf.correspondences.refresh_world(&kf.points);
        }
        self.camera_from_world = self
            .camera_from_world
            .compose(&new_from_old.inverse())
            .renormalised();
        true
    }

    /// Numbers the frames after `frame`: the next frame processed is `frame + 1`, so that
    /// the keyframes of this run follow those of a loaded map. Only before the first frame
    /// (returns false, changing nothing, after it).
    pub fn continue_numbering_after(&mut self, frame: u32) -> bool {
        if self.frame != 0 || !self.buf.keyframes.is_empty() {
            return false;
        }
        self.frame = frame;
        true
    }

    /// The points being tracked, as the last frame left them.
    pub fn correspondences(&self) -> &CorrespondenceSet<N> {
        &self.buf.correspondences
    }

    /// The pyramid of the last frame.
    pub fn pyramid(&self) -> &Pyramid<'r, F> {
        &self.cur
    }

    /// The keypoints of the last detection (keyframe or relocalisation).
    pub fn keypoints(&self) -> &KeypointBuffer<N> {
        &self.buf.keypoints
    }

    /// What the dynamic-point rejection did with each point of the last frame (empty when it
    /// did not run).
    pub fn dynamic_record(&self) -> &[PointFate] {
        self.buf.dynamic.record()
    }

    /// The body of `process`, with the pyramid rebuilt by `rebuild`.
    fn process_with(
        &mut self,
        size: (usize, usize),
        depth: Option<&DepthView<'_>>,
        prior: &impl DynamicPrior,
        clock: &mut impl Clock,
        rebuild: impl FnOnce(&mut Pyramid<'r, F>) -> Result<(), Error>,
    ) -> Result<FrameOutput, Error> {
        let mut times = StageTimes::default();
        let mut counts = StageCounts::default();
        let mut check = PoseCheck::default();
        let t0 = clock.now_ns();
        if let Some(d) = depth {
            if (d.width(), d.height()) != size {
                return Err(Error::SizeMismatch);
            }
        }
        // A monocular tracker ignores depth.
        let depth = depth.filter(|_| !self.cfg.monocular.enabled);
        core::mem::swap(&mut self.prev, &mut self.cur);
        rebuild(&mut self.cur)?;
        let t1 = clock.now_ns();
        times.pyramid_ns = t1.saturating_sub(t0);
        self.frame = self.frame.wrapping_add(1);
        self.buf
            .dynamic
            .begin_frame(self.cfg.width, self.cfg.height, &self.cfg.dynamic);
        let mut keyframe = false;
        let mut initialisation = None;
        let pose = match self.state {
            TrackingState::Initialising if self.cfg.monocular.enabled => {
                let started = self.initialise_monocular(&mut counts);
                times.keyframe_ns = clock.now_ns().saturating_sub(t1);
                match started {
                    Ok(cfw) => {
                        keyframe = true;
                        self.camera_from_world = cfw;
                        self.motion = MotionModel::UNKNOWN;
                        self.state = TrackingState::Tracking;
                        Some(cfw)
                    }
                    Err(wait) => {
                        initialisation = Some(wait);
                        None
                    }
                }
            }
            TrackingState::Initialising => {
                let made = match depth {
                    Some(d) => self.create_keyframe(d, Pose::IDENTITY, prior, &mut counts),
                    None => false,
                };
                times.keyframe_ns = clock.now_ns().saturating_sub(t1);
                if made {
                    keyframe = true;
                    self.camera_from_world = Pose::IDENTITY;
                    self.motion = MotionModel::UNKNOWN;
                    self.state = TrackingState::Tracking;
                    Some(Pose::IDENTITY)
                } else {
                    None
                }
            }
            // Lost and not coasting after a refused pose: relocalise.
            TrackingState::Lost if self.unposed == 0 => {
                let t = clock.now_ns();
                let pose = self.relocalise(&mut counts);
                times.keyframe_ns = clock.now_ns().saturating_sub(t);
                match pose {
                    Some(cfw) => {
                        self.camera_from_world = cfw;
                        self.motion = MotionModel::UNKNOWN;
                        self.state = TrackingState::Relocalised;
                        if self.cfg.monocular.enabled {
                            keyframe = self.create_monocular_keyframe(cfw.inverse(), &mut counts);
                        } else if let Some(d) = depth {
                            keyframe = self.create_keyframe(d, cfw.inverse(), prior, &mut counts);
                        }
                        Some(cfw)
                    }
                    None => None,
                }
            }
            // Lost here is coasting after a refused pose: still tracked by flow.
            TrackingState::Tracking | TrackingState::Relocalised | TrackingState::Lost => self
                .track_frame(
                    depth,
                    prior,
                    &mut counts,
                    &mut times,
                    &mut check,
                    &mut keyframe,
                    clock,
                ),
        };
        Ok(FrameOutput {
            state: self.state,
            world_from_camera: pose.map(|p| p.inverse()),
            counts,
            times,
            keyframe,
            check,
            initialisation,
        })
    }

    /// A frame tracked by flow from the last reported pose (state Tracking or Relocalised,
    /// or Lost while coasting after a refused pose): on success the pose is reported and a
    /// keyframe made when the keyframe rule says so. A pose the plausibility check refuses
    /// makes the frame Lost but keeps the points, so that the next
    /// [`PlausibilityConfig::max_unposed_frames`](crate::tracking::PlausibilityConfig) frames
    /// are tracked on from the last reported pose; any other failure, or one refusal too
    /// many, drops them and leaves relocalisation to the next frame.
    // The frame's depth and prior in, its four outputs (counts, times, check, keyframe) out.
    #[allow(clippy::too_many_arguments)]
    fn track_frame(
        &mut self,
        depth: Option<&DepthView<'_>>,
        prior: &impl DynamicPrior,
        counts: &mut StageCounts,
        times: &mut StageTimes,
        check: &mut PoseCheck,
        keyframe: &mut bool,
        clock: &mut impl Clock,
    ) -> Option<Pose> {
        let tracked = self.track_with_motion_model(depth, prior, counts, times, check, clock);
        self.mark_moving_points();
        let Some(cfw) = tracked else {
            let refused = self.cfg.plausibility.enforce && check.failed.is_some();
            self.state = TrackingState::Lost;
            if refused && self.unposed < self.cfg.plausibility.max_unposed_frames {
                self.unposed += 1;
            } else {
                self.unposed = 0;
                self.buf.correspondences.clear();
            }
            return None;
        };
        // After a gap the velocity of the last two reported poses still holds.
        if self.unposed == 0 {
            self.motion.update(&self.camera_from_world, &cfw);
        }
        self.unposed = 0;
        self.camera_from_world = cfw;
        self.state = TrackingState::Tracking;
        let t = clock.now_ns();
        if self.cfg.monocular.enabled {
            counts.triangulated = self.triangulate_candidates();
            if need_new_keyframe(
                &self.cfg.keyframe,
                self.buf.keyframes.newest(),
                &self.camera_from_world,
                counts.pnp_inliers,
            ) {
                *keyframe = self.create_monocular_keyframe(cfw.inverse(), counts);
            }
            counts.candidates = self.buf.pending.len();
        } else if let Some(d) = depth {
            if need_new_keyframe(
                &self.cfg.keyframe,
                self.buf.keyframes.newest(),
                &self.camera_from_world,
                counts.pnp_inliers,
            ) {
                *keyframe = self.create_keyframe(d, cfw.inverse(), prior, counts);
            }
        }
        times.keyframe_ns = times
            .keyframe_ns
            .saturating_add(clock.now_ns().saturating_sub(t));
        Some(cfw)
    }

    /// An ordinary frame (ORB-SLAM's `TrackWithMotionModel`): predict, flow, cull by
    /// orientation, gate, solve the pose, each a stage over the correspondence set, which then
    /// holds the pose's inliers for the next frame, then check the pose's plausibility
    /// ([`check_pose`]). Without a measured velocity (the frame after a keyframe of
    /// initialisation or relocalisation), the prediction comes from [`reference_prior`]
    /// instead when it finds one. `None` when there is no keyframe, the flow fails, or the
    /// pose is not accepted or not plausible.
    fn track_with_motion_model(
        &mut self,
        depth: Option<&DepthView<'_>>,
        dynamic_prior: &impl DynamicPrior,
        counts: &mut StageCounts,
        times: &mut StageTimes,
        check: &mut PoseCheck,
        clock: &mut impl Clock,
    ) -> Option<Pose> {
        let t = clock.now_ns();
        let prior = self.reference_prior(counts);
        times.keyframe_ns = clock.now_ns().saturating_sub(t);
        let cfg = &self.cfg;
        let buf = &mut *self.buf;
        let keyframe = buf.keyframes.newest()?;
        let set = &mut buf.correspondences;
        let frames_since = self.unposed + 1;
        let predicted = prior.unwrap_or_else(|| {
            self.motion
                .predict_after(&self.camera_from_world, frames_since)
        });
        predict(set, &self.camera, &predicted);
        counts.to_track = set.len();
        let t0 = clock.now_ns();
        counts.tracked = track_flow(&self.prev, &self.cur, &cfg.lk, set).ok()?;
        if cfg.monocular.enabled {
            let pending = &mut buf.pending;
            pending.predict_in_place();
            counts.candidates = track_flow(&self.prev, &self.cur, &cfg.lk, pending.set_mut())
                .unwrap_or_else(|_| {
                    pending.clear();
                    0
                });
        }
        let t1 = clock.now_ns();
        times.flow_ns = t1.saturating_sub(t0);
        counts.after_orientation = cull_by_orientation(
            &self.cur,
            keyframe,
            cfg.extractor.orientation_radius_px,
            max_angle_change(cfg.max_angle_change_deg),
            set,
        );
        let t_voting = clock.now_ns();
        let dynamic = &mut buf.dynamic;
        if cfg.dynamic.enabled {
            counts.after_prior = remove_by_prior(dynamic_prior, &cfg.dynamic, dynamic, set);
            let t = keyframe.world_from_camera.translation;
            remove_by_voting(
                &cfg.dynamic,
                depth,
                &self.camera,
                [t.x, t.y, t.z],
                cfg.depth_range_m,
                dynamic,
                set,
            );
            counts.after_voting = set.len();
            let t_ransac = clock.now_ns();
            times.voting_ns = t_ransac.saturating_sub(t_voting);
            let size = (cfg.width, cfg.height);
            let f = remove_off_epipolar(&cfg.dynamic, size, dynamic, set);
            counts.after_epipolar = set.len();
            counts.fundamental_iterations = f.iterations;
            dynamic.keep_rest(set);
            times.ransac_ns = clock.now_ns().saturating_sub(t_ransac);
        } else {
            counts.after_prior = counts.after_orientation;
            counts.after_voting = counts.after_orientation;
            counts.after_epipolar = counts.after_orientation;
        }
        let t_gate = clock.now_ns();
        counts.after_homography = gate(&cfg.gate, set);
        let t2 = clock.now_ns();
        times.cull_ns = t_voting
            .saturating_sub(t1)
            .saturating_add(t2.saturating_sub(t_gate));
        let result = solve_pose(set, &self.camera, Some(predicted), &cfg.pnp);
        times.pnp_ns = clock.now_ns().saturating_sub(t2);
        let r = result?;
        counts.pnp_inliers = r.inliers;
        if !pose_accepted(&r, cfg.min_inliers) {
            return None;
        }
        if cfg.dynamic.enabled {
            buf.dynamic.mark_pose_outliers(set, &cfg.dynamic);
        }
        let input = CheckInput {
            previous: &self.camera_from_world,
            frames_since,
            predicted: &predicted,
            result: &r,
            set,
            depth,
            camera: &self.camera,
        };
        *check = check_pose(&cfg.plausibility, &input);
        if cfg.plausibility.enforce && check.failed.is_some() {
            return None;
        }
        // The inliers carry on to the next frame.
        set.retain_passed();
        Some(r.camera_from_world)
    }

    /// The prior of a frame without a measured velocity whose previous frame is the newest
    /// keyframe: descriptor matches to that keyframe and PnP ([`reference_prior`]). `None`
    /// (with no work done) when the velocity is known or the previous frame is not the
    /// keyframe, and when the matches give no pose.
    fn reference_prior(&mut self, counts: &mut StageCounts) -> Option<Pose> {
        let previous = self.frame.wrapping_sub(1);
        let newest = self.buf.keyframes.newest().map(|k| k.frame);
        if self.motion.is_known() || newest != Some(previous) {
            return None;
        }
        counts.detected = self.detect();
        let buf = &mut *self.buf;
        let keyframe = buf.keyframes.newest()?;
        reference_prior(
            &buf.keypoints,
            &self.cur,
            keyframe,
            &self.camera,
            &self.cfg,
            &mut buf.descriptors,
            &mut buf.correspondences,
        )
    }

    /// Detects keypoints on the current pyramid; returns how many (0 on a detector error).
    fn detect(&mut self) -> usize {
        detect(
            &mut self.buf.extractor,
            &self.cur,
            &self.cfg,
            self.scratch,
            &mut self.buf.keypoints,
        )
    }

    /// Detects keypoints and makes a keyframe of the current frame at `world_from_camera`.
    /// Returns false (and keeps the previous keyframe and tracked points) when too few
    /// keypoints have depth.
    #[inline(never)]
    fn create_keyframe(
        &mut self,
        depth: &DepthView<'_>,
        world_from_camera: Pose,
        prior: &impl DynamicPrior,
        counts: &mut StageCounts,
    ) -> bool {
        counts.detected = self.detect();
        let buf = &mut *self.buf;
        // The prior's moving keypoints join the cells where this frame saw moving points.
        for k in buf.keypoints.iter() {
            let p = crate::geometry::Point2::new(k.x, k.y);
            if prior.probability_at(&p) >= self.cfg.dynamic.prior_threshold {
                buf.dynamic.mark(&p);
            }
        }
        let src = KeyframeSource {
            frame: self.frame,
            keypoints: &buf.keypoints,
            pyramid: &self.cur,
            depth,
            camera: &self.camera,
            world_from_camera,
            depth_range_m: self.cfg.depth_range_m,
            min_points: self.cfg.min_inliers,
            excluded: buf.dynamic.cells(),
        };
        create_keyframe(
            &src,
            &mut buf.usable,
            &mut buf.keyframes,
            &mut buf.correspondences,
        )
    }

    /// Monocular initialisation on this frame: the first view is (re)started here when there
    /// is none, too few of its candidates are left, or it has waited too long; otherwise its
    /// candidates are tracked into this frame and the two-view initialisation is tried. On
    /// success the first view (the world's origin) and this frame become the first two
    /// keyframes, with the points that triangulated, and this frame's pose is returned.
    // Out of line: the RGB-D firmware never runs it, and must not pay for its stack.
    #[inline(never)]
    fn initialise_monocular(
        &mut self,
        counts: &mut StageCounts,
    ) -> Result<Pose, InitialisationWait> {
        let cfg = self.cfg.monocular;
        let waited = self.frame.wrapping_sub(self.buf.pending.first_frame());
        let alive = self.buf.pending.len();
        if alive < cfg.init_min_points || waited > cfg.init_max_frames {
            counts.detected = self.detect();
            let buf = &mut *self.buf;
            buf.pending.clear();
            buf.pending.add(
                &buf.keypoints,
                &self.cur,
                self.frame,
                Pose::IDENTITY,
                &[],
                0.0,
                N,
            );
            counts.candidates = buf.pending.len();
            return Err(if alive == 0 {
                InitialisationWait::FirstView
            } else {
                InitialisationWait::Restarted
            });
        }
        let buf = &mut *self.buf;
        buf.pending.predict_in_place();
        counts.to_track = alive;
        counts.tracked =
            track_flow(&self.prev, &self.cur, &self.cfg.lk, buf.pending.set_mut()).unwrap_or(0);
        counts.candidates = counts.tracked;
        if counts.tracked < cfg.init_min_points {
            buf.pending.clear();
            return Err(InitialisationWait::Restarted);
        }
        let start = buf.pending.initialise(&self.camera, &cfg)?;
        let world_from_camera = start.camera_from_world.inverse();
        let radius = self.cfg.extractor.orientation_radius_px;
        buf.keyframes.clear();
        // The first view becomes a keyframe too, at the origin, with the points as it saw
        // them: the back end then refines the first map from both views.
        let first_view = buf.pending.first_frame();
        if let Some(kf) = buf.keyframes.push_slot(first_view, Pose::IDENTITY) {
            for (mp, _) in buf.pending.initial_points() {
                if kf.points.push(mp).is_err() {
                    break;
                }
            }
        }
        let Some(kf) = buf.keyframes.push_slot(self.frame, world_from_camera) else {
            return Err(InitialisationWait::TooFewPoints);
        };
        for (mp, px) in buf.pending.initial_points() {
            if let Some(p) = describe_at(&self.cur, px, mp.level, radius, mp.world) {
                if kf.points.push(p).is_err() {
                    break;
                }
            }
        }
        if kf.points.len() < self.cfg.min_inliers {
            buf.keyframes.clear();
            buf.pending.clear();
            return Err(InitialisationWait::TooFewPoints);
        }
        track_keyframe_points(kf, &mut buf.correspondences);
        counts.triangulated = kf.points.len();
        // The points with too little parallax yet stay candidates of the first view.
        buf.pending.drop_initial_points();
        self.add_candidates(counts);
        Ok(start.camera_from_world)
    }

    /// Monocular: detects this frame's keypoints and adds those away from the newest
    /// keyframe's points and from the candidates as candidates; this frame is the newest
    /// keyframe.
    // Out of line: the RGB-D firmware never runs it, and must not pay for its stack.
    #[inline(never)]
    fn add_candidates(&mut self, counts: &mut StageCounts) {
        counts.detected = self.detect();
        let buf = &mut *self.buf;
        let Some(kf) = buf.keyframes.newest() else {
            buf.pending.clear();
            return;
        };
        buf.pending.add(
            &buf.keypoints,
            &self.cur,
            kf.frame,
            kf.world_from_camera.inverse(),
            &kf.points,
            self.cfg.monocular.candidate_spacing_px,
            N.saturating_sub(kf.points.len()),
        );
        counts.candidates = buf.pending.len();
    }

    /// Monocular: triangulates the newest keyframe's candidates against this frame's pose;
    /// those that pass join the keyframe and the tracked points. Returns how many joined.
    // Out of line: the RGB-D firmware never runs it, and must not pay for its stack.
    #[inline(never)]
    fn triangulate_candidates(&mut self) -> usize {
        let buf = &mut *self.buf;
        buf.pending.triangulate_into(
            &self.camera,
            &self.camera_from_world,
            &self.cfg.monocular.triangulation,
            &mut buf.keyframes,
            &mut buf.correspondences,
        )
    }

    /// Monocular: makes a keyframe of the current frame at `world_from_camera` from the points
    /// tracked into it (each keeps its position and is described again where this frame sees
    /// it, on its level in the newest keyframe), then takes new candidates. Returns false (and
    /// keeps the previous keyframe) when fewer than `min_inliers` points can be described.
    // Out of line: the RGB-D firmware never runs it, and must not pay for its stack.
    #[inline(never)]
    fn create_monocular_keyframe(
        &mut self,
        world_from_camera: Pose,
        counts: &mut StageCounts,
    ) -> bool {
        let radius = self.cfg.extractor.orientation_radius_px;
        let buf = &mut *self.buf;
        let level_of = |i: u16| {
            buf.keyframes
                .newest()
                .and_then(|k| k.points.get(usize::from(i)))
                .map_or(0, |p| p.level)
        };
        // First pass: which points can be described here, so that the keyframe is only
        // written when there are enough.
        let set = &buf.correspondences;
        buf.usable.clear();
        let mut levels: heapless::Vec<u8, N> = heapless::Vec::new();
        for ((&i, &px), &w) in set
            .landmarks()
            .iter()
            .zip(set.current_pixels())
            .zip(set.world_points())
        {
            let level = level_of(i);
            let ok = describe_at(&self.cur, px, level, radius, w).is_some();
            let _ = buf.usable.push(ok);
            let _ = levels.push(level);
        }
        if buf.usable.iter().filter(|&&u| u).count() < self.cfg.min_inliers {
            return false;
        }
        let Some(kf) = buf.keyframes.push_slot(self.frame, world_from_camera) else {
            return false;
        };
        for ((((&px, &w), &ok), &level), _) in set
            .current_pixels()
            .iter()
            .zip(set.world_points())
            .zip(buf.usable.iter())
            .zip(levels.iter())
            .zip(set.landmarks())
        {
            if !ok {
                continue;
            }
            if let Some(p) = describe_at(&self.cur, px, level, radius, w) {
                if kf.points.push(p).is_err() {
                    break;
                }
            }
        }
        track_keyframe_points(kf, &mut buf.correspondences);
        self.add_candidates(counts);
        true
    }

    /// Marks the newest keyframe's points that the dynamic-point rejection found moving on
    /// this frame, so that they are neither tracked from it again nor matched.
    fn mark_moving_points(&mut self) {
        let buf = &mut *self.buf;
        let Some(kf) = buf.keyframes.newest_mut() else {
            return;
        };
        for f in buf.dynamic.record().iter().filter(|f| f.fate.moving()) {
            if let Some(mp) = kf.points.get_mut(usize::from(f.landmark)) {
                mp.moving = true;
            }
        }
    }

    /// Detects and describes this frame's keypoints and relocalises against the keyframes.
    fn relocalise(&mut self, counts: &mut StageCounts) -> Option<Pose> {
        counts.detected = self.detect();
        let buf = &mut *self.buf;
        describe_frame(&buf.keypoints, &self.cur, &mut buf.descriptors);
        // A relocalised pose has no prediction to be checked against: it needs more inliers.
        let plausibility = &self.cfg.plausibility;
        let min_inliers = if plausibility.enforce {
            self.cfg
                .min_inliers
                .max(plausibility.min_relocalisation_inliers)
        } else {
            self.cfg.min_inliers
        };
        let params = RelocaliseParams {
            camera: &self.camera,
            matching: &self.cfg.matching,
            pnp: &self.cfg.pnp,
            min_inliers,
        };
        let r = relocalise(
            &buf.descriptors,
            &buf.keyframes,
            &params,
            &mut buf.correspondences,
        );
        counts.pnp_inliers = r.inliers;
        r.camera_from_world
    }
}

/// Runs `extractor` on `pyramid` into `keypoints`; returns how many were kept, 0 (with no
/// keypoints) when the extractor refuses the configuration.
fn detect<F: FrameAccess, const N: usize, const C: usize>(
    extractor: &mut Extractor<C>,
    pyramid: &Pyramid<'_, F>,
    cfg: &TrackerConfig,
    scratch: &mut [u8],
    keypoints: &mut KeypointBuffer<N>,
) -> usize {
    match extractor.extract(pyramid, &cfg.extractor, scratch, keypoints) {
        Ok(s) => s.kept,
        Err(_) => {
            keypoints.clear();
            0
        }
    }
}
