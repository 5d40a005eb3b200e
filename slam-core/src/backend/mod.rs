//! The back end: a keyframe map that the tracker's keyframes join, refined by local bundle
//! adjustment, once per keyframe and off the per-frame path.
//!
//! ```text
//!   tracker keyframe --> associate (landmarks of the newest keyframes projected into it)
//!                    --> insert into the KeyframeMap (shared landmarks, observations)
//!                    --> local bundle adjustment of its window (Schur complement, Huber or
//!                        the AGH study's credibility weights)
//!                    --> the tracker's keyframe takes the refined pose and landmark positions
//! ```
//!
//! A firmware or host loop calls [`Backend::frame_done`] after every frame (it folds the
//! dynamic-point rejection's scores into the newest keyframe's observations) and
//! [`Backend::keyframe_made`] after a frame that made a keyframe. A host with a second core
//! splits that call, as ORB-SLAM's local mapping thread does: [`Backend::take_keyframes`]
//! (association, insertion, local BA) and [`Backend::close_loop_in_map`] need only the map and
//! copies of [`Backend::new_keyframes`], so they run on another core while the host reads
//! the next frame; then [`Backend::write_to_tracker`] and
//! [`Backend::write_correction_to_tracker`] give the results to the tracker before it takes
//! that frame, and the results are those of [`Backend::keyframe_made`].
//!
//! - [`associate`](mod@associate): the new keyframe's points find their landmarks.
//! - [`local_ba`]: the window, the problem, the write-back.
//! - [`relocalise`](mod@relocalise): where a new run's first keyframe is in a loaded map
//!   ([`Backend::load_map`], [`Backend::relocalise_in_map`]).
//! - [`embedded`]: the firmware-sized back end (capacities, resources, configuration).
//! - [`loop_closing`]: loop detection by pose, verification by descriptors and PnP, correction
//!   by a pose graph, fusion of the re-found landmarks ([`close_loop`]).

pub mod associate;
pub mod embedded;
pub mod local_ba;
pub mod loop_closing;
pub mod relocalise;

use crate::geometry::camera::PinholeCamera;
use crate::tracking::Keyframe;
use fixed::types::U0F8;

use crate::geometry::se3::Pose;
use crate::image::FrameAccess;
use crate::map::file::MapFileError;
use crate::map::keyframe_map::persist::{self, LoadReport};
use crate::map::keyframe_map::{InsertReport, KeyframeMap, NewObservation, NO_LANDMARK};
use crate::optim::bundle::{BundleConfig, LocalBundle};
use crate::optim::pose_graph::PoseGraph;
use crate::sensor::clock::{Clock, NoClock};
use crate::tracking::Tracker;
use crate::Error;

pub use associate::{associate, AssociationConfig, AssociationScratch};
pub use local_ba::{local_bundle_adjustment, LocalBaReport, WindowConfig, WindowScratch};
pub use loop_closing::{close_loop, LoopConfig, LoopReport, LoopScratch, LoopState};
pub use relocalise::{relocalise_in_map, MapRelocaliseReport, RelocaliseConfig};

/// What the back end does with each keyframe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum BackendMode {
    /// The keyframe joins the map (association, shared landmarks); nothing is optimised.
    MapOnly,
    /// The map, and a local bundle adjustment of the newest keyframe's window.
    LocalBundleAdjustment,
}

/// The back end's parameters (loop closing has its own, in [`LoopCloser`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct BackendConfig {
    /// What is done per keyframe. Default [`BackendMode::LocalBundleAdjustment`].
    pub mode: BackendMode,
    /// Association of a new keyframe's points with the map's landmarks.
    pub association: AssociationConfig,
    /// The local bundle adjustment's window.
    pub window: WindowConfig,
    /// The local bundle adjustment's solver.
    pub bundle: BundleConfig,
    /// The relocalisation in a loaded map ([`Backend::relocalise_in_map`]).
    pub relocalise: RelocaliseConfig,
}

impl Default for BackendConfig {
    /// The defaults of each part, except the depth noise of the bundle adjustment: its
    /// constant term is 5 mm here, not the solver's 1 mm. A Kinect's depth at a corner is
    /// often its neighbour's (and on 7-Scenes depth and colour are not registered), and the
    /// tighter term made the solve trust those depths: on 7-Scenes frames 0-299 ATE 2.70 cm
    /// at 1 mm against 2.08 cm at 5 mm, and 0.67 / 0.57 / 0.84 against 0.55 / 0.46 / 0.44 cm
    /// on room-static seeds 1-3 (`docs/decisions.md`).
    fn default() -> Self {
        let bundle = BundleConfig {
            depth_sigma_constant: 0.005,
            ..BundleConfig::default()
        };
        Self {
            mode: BackendMode::LocalBundleAdjustment,
            association: AssociationConfig::default(),
            window: WindowConfig::default(),
            bundle,
            relocalise: RelocaliseConfig::default(),
        }
    }
}

/// Most covisible neighbours of the run's place in a loaded map whose landmarks the
/// association searches besides the newest keyframes' ([`Backend::relocalise_in_map`]).
pub const MAX_PLACE_NEIGHBOURS: usize = 4;

/// The loop closer's resources, beside the back end: its configuration and state, a pose
/// graph of `V` keyframes and `E` edges, and the scratch of `M` matches. A firmware without
/// loop closing does without it.
pub struct LoopCloser<const V: usize, const E: usize, const M: usize> {
    /// The configuration.
    pub config: LoopConfig,
    /// Closures so far and the cooldown.
    pub state: LoopState,
    graph: PoseGraph<V, E>,
    scratch: LoopScratch<M>,
}

impl<const V: usize, const E: usize, const M: usize> core::fmt::Debug for LoopCloser<V, E, M> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("LoopCloser")
            .field("state", &self.state)
            .field("keyframes", &V)
            .field("edges", &E)
            .field("matches", &M)
            .finish()
    }
}

impl<const V: usize, const E: usize, const M: usize> Default for LoopCloser<V, E, M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const V: usize, const E: usize, const M: usize> LoopCloser<V, E, M> {
    /// A loop closer with the default configuration.
    pub fn new() -> Self {
        Self {
            config: LoopConfig::default(),
            state: LoopState::new(),
            graph: PoseGraph::new(),
            scratch: LoopScratch::new(),
        }
    }
}

/// What the back end did with one keyframe.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BackendReport {
    /// Points of the keyframe.
    pub points: usize,
    /// What the insertion into the map did (associations, new landmarks, retirements).
    pub insert: InsertReport,
    /// The local bundle adjustment (`None` in [`BackendMode::MapOnly`]).
    pub local_ba: Option<LocalBaReport>,
    /// Keyframes of the tracker moved to the refined poses.
    pub keyframes_adjusted: usize,
    /// Time of each step, by the clock given to [`Backend::keyframe_made_timed`] (0 with
    /// [`Backend::keyframe_made`]).
    pub times: BackendTimes,
}

/// Time of each step of [`Backend::keyframe_made_timed`], nanoseconds of its clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BackendTimes {
    /// Association of the keyframe's points with the map's landmarks.
    pub association_ns: u64,
    /// Insertion into the map (and the retirements it needed).
    pub insert_ns: u64,
    /// The local bundle adjustment: building the window's problem, the solve, the write-back
    /// into the map.
    pub local_ba_ns: u64,
    /// Moving the tracker's keyframes to the refined poses and positions.
    pub write_back_ns: u64,
}

/// The back end's fixed-size scratch for keyframes of `N` points and a bundle of `P`
/// poses, `L` points and `O` observations.
pub struct BackendScratch<const N: usize, const P: usize, const L: usize, const O: usize> {
    association: AssociationScratch<N>,
    window: WindowScratch<O>,
    bundle: LocalBundle<P, L, O>,
}

impl<const N: usize, const P: usize, const L: usize, const O: usize> core::fmt::Debug
    for BackendScratch<N, P, L, O>
{
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("BackendScratch")
            .field("poses", &P)
            .field("points", &L)
            .field("observations", &O)
            .finish()
    }
}

impl<const N: usize, const P: usize, const L: usize, const O: usize> Default
    for BackendScratch<N, P, L, O>
{
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const P: usize, const L: usize, const O: usize> BackendScratch<N, P, L, O> {
    /// Empty scratch (all zero bytes: a `static` of it is `.bss`).
    pub const fn new() -> Self {
        Self {
            association: AssociationScratch::new(),
            window: WindowScratch::new(),
            bundle: LocalBundle::new(),
        }
    }
}

/// The back end over a [`KeyframeMap`] and scratch the caller owns.
#[derive(Debug)]
pub struct Backend<'s, const N: usize, const P: usize, const L: usize, const O: usize> {
    cfg: BackendConfig,
    map: KeyframeMap<'s>,
    scratch: &'s mut BackendScratch<N, P, L, O>,
    /// The tracker frame of the newest keyframe in the map.
    newest_frame: Option<u32>,
    /// The newest keyframe of a loaded map ([`Backend::load_map`]).
    loaded_newest: Option<u32>,
    /// Where the run is in the loaded map: the loaded keyframe it relocalised against, then
    /// the loaded keyframe most covisible with its newest. Its landmarks and its neighbours'
    /// are searched by the association too.
    place: Option<u32>,
}

impl<'s, const N: usize, const P: usize, const L: usize, const O: usize> Backend<'s, N, P, L, O> {
    /// A back end that fills `map` (cleared first).
    pub fn new(
        cfg: BackendConfig,
        mut map: KeyframeMap<'s>,
        scratch: &'s mut BackendScratch<N, P, L, O>,
    ) -> Result<Self, Error> {
        cfg.bundle.validate()?;
        map.clear();
        Ok(Self {
            cfg,
            map,
            scratch,
            newest_frame: None,
            loaded_newest: None,
            place: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &BackendConfig {
        &self.cfg
    }

    /// The map.
    pub fn map(&self) -> &KeyframeMap<'s> {
        &self.map
    }

    /// The map, to change (loading a saved map, loop closure).
    pub fn map_mut(&mut self) -> &mut KeyframeMap<'s> {
        &mut self.map
    }

    /// Replaces the map with the one saved in `bytes` (by [`Backend::save_map`]): validated
    /// whole before anything changes, so that an error leaves the map as it was. A tracker
    /// that goes on in this map numbers its frames after [`Backend::latest_frame`] and finds
    /// its place in it with [`Backend::relocalise_in_map`].
    pub fn load_map(&mut self, bytes: &[u8]) -> Result<LoadReport, MapFileError> {
        let report = persist::load(&mut self.map, bytes)?;
        self.newest_frame = None;
        self.loaded_newest = self.map.newest_id();
        self.place = None;
        Ok(report)
    }

    /// Bytes [`Backend::save_map`] writes for the map as it is.
    pub fn saved_map_bytes(&self) -> usize {
        persist::saved_bytes(&self.map)
    }

    /// Writes the map into `buf` (a file's bytes on a host, flash on a board); returns the
    /// bytes written.
    pub fn save_map(&self, buf: &mut [u8]) -> Result<usize, MapFileError> {
        persist::save(&self.map, buf)
    }

    /// The tracker frame of the newest keyframe the map holds (`None` when empty).
    pub fn latest_frame(&self) -> Option<u32> {
        self.map.keyframes().map(|k| k.frame).max()
    }

    /// Finds the newest keyframe of `tracker` in the map (a loaded one: see the
    /// [`relocalise`](mod@relocalise) module), with [`BackendConfig::relocalise`] and the
    /// scratch of `closer`, and on success moves everything the tracker holds into the map's world
    /// ([`Tracker::transform_world`]). Call it after the frame that made the keyframe and
    /// before [`Backend::keyframe_made`], which then joins the keyframe to the map.
    pub fn relocalise_in_map<
        const K: usize,
        const C: usize,
        F: FrameAccess,
        const V: usize,
        const E: usize,
        const M: usize,
    >(
        &mut self,
        tracker: &mut Tracker<'_, N, K, C, F>,
        closer: &mut LoopCloser<V, E, M>,
    ) -> MapRelocaliseReport {
        let Some(kf) = tracker.newest_keyframe() else {
            return MapRelocaliseReport::default();
        };
        let camera = *tracker.camera();
        let old = kf.world_from_camera;
        let report = relocalise_in_map(
            &mut self.map,
            &kf.points,
            &camera,
            &self.cfg.relocalise,
            &mut closer.scratch,
        );
        if let Some(pose) = report.world_from_camera {
            tracker.transform_world(&pose.compose(&old.inverse()));
            self.place = report.matched_keyframe;
        }
        report
    }

    /// Folds the dynamic-point rejection's scores of the frame `tracker` just processed into
    /// the observations of the newest keyframe (the points it tracks from), so that the
    /// credibility weights see them. Cheap: one pass over the tracked points.
    pub fn frame_done<const K: usize, const C: usize, F: FrameAccess>(
        &mut self,
        tracker: &Tracker<'_, N, K, C, F>,
    ) {
        let (Some(frame), Some(id)) = (self.newest_frame, self.map.newest_id()) else {
            return;
        };
        if tracker.newest_keyframe().map(|k| k.frame) != Some(frame) {
            return;
        }
        for f in tracker.dynamic_record() {
            if f.score > U0F8::ZERO {
                self.map
                    .raise_dynamic_probability(id, usize::from(f.landmark), f.score);
            }
        }
    }

    /// Takes the keyframe `tracker` made on the frame it just processed: associates its
    /// points with the map's landmarks, inserts it, runs the local bundle adjustment of its
    /// window (in [`BackendMode::LocalBundleAdjustment`]) and moves the tracker's keyframes
    /// of the window to the refined poses and positions. Fails only when the keyframe has
    /// more points than the map's observation ring.
    pub fn keyframe_made<const K: usize, const C: usize, F: FrameAccess>(
        &mut self,
        tracker: &mut Tracker<'_, N, K, C, F>,
    ) -> Result<BackendReport, Error> {
        self.keyframe_made_timed(tracker, &mut NoClock)
    }

    /// [`Backend::keyframe_made`], with the time of each step read from `clock` into
    /// [`BackendReport::times`] (the firmware counts instructions with it). Keyframes the
    /// tracker made before the newest since the last call (a monocular initialisation makes
    /// its first view a keyframe too) are associated and inserted first, oldest first.
    pub fn keyframe_made_timed<const K: usize, const C: usize, F: FrameAccess>(
        &mut self,
        tracker: &mut Tracker<'_, N, K, C, F>,
        clock: &mut impl Clock,
    ) -> Result<BackendReport, Error> {
        let camera = *tracker.camera();
        let size = (tracker.config().width, tracker.config().height);
        // A monocular keyframe's depths come from its own triangulation, not a sensor: its
        // observations have no depth term.
        let measured = !tracker.config().monocular.enabled;
        let mut report =
            self.take_keyframes(self.new_keyframes(tracker), &camera, size, measured, clock)?;
        if report.local_ba.is_some() {
            let t = clock.now_ns();
            report.keyframes_adjusted = self.write_to_tracker(tracker);
            report.times.write_back_ns = clock.now_ns().saturating_sub(t);
        }
        Ok(report)
    }

    /// The keyframes of `tracker` the map has not taken yet, oldest first: the newest, and
    /// before it any made since the last [`Backend::take_keyframes`] (a monocular
    /// initialisation's first view). Empty when the tracker holds no keyframe.
    pub fn new_keyframes<'t, const K: usize, const C: usize, F: FrameAccess>(
        &self,
        tracker: &'t Tracker<'_, N, K, C, F>,
    ) -> impl Iterator<Item = &'t Keyframe<N>> + 't {
        let newest = tracker.newest_keyframe().map(|k| k.frame);
        let after = self.newest_frame;
        let earlier = tracker
            .keyframes()
            .filter(move |k| Some(k.frame) != newest && after.is_none_or(|f| k.frame > f));
        earlier.chain(tracker.newest_keyframe())
    }

    /// The map side of [`Backend::keyframe_made`], without the tracker: associates and
    /// inserts `keyframes` in order (the last is the newest, whose counts and times the
    /// report gives), then runs the local bundle adjustment of the newest's window (in
    /// [`BackendMode::LocalBundleAdjustment`]). The observations get depth terms when
    /// `measured`; `size` is the image's width and height. A host runs this on a thread of
    /// its own while it reads the next frame, then gives the result to the tracker with
    /// [`Backend::write_to_tracker`] before the tracker takes that frame. Fails only when a
    /// keyframe has more points than the map's observation ring.
    pub fn take_keyframes<'k>(
        &mut self,
        keyframes: impl IntoIterator<Item = &'k Keyframe<N>>,
        camera: &PinholeCamera,
        size: (usize, usize),
        measured: bool,
        clock: &mut impl Clock,
    ) -> Result<BackendReport, Error> {
        let mut report = BackendReport::default();
        let mut keyframes = keyframes.into_iter().peekable();
        let mut any = false;
        while let Some(kf) = keyframes.next() {
            any = true;
            if keyframes.peek().is_some() {
                let mut r = BackendReport::default();
                self.insert_keyframe(kf, camera, size, measured, &mut NoClock, &mut r)?;
            } else {
                self.insert_keyframe(kf, camera, size, measured, clock, &mut report)?;
            }
        }
        if !any {
            return Ok(report);
        }
        let t2 = clock.now_ns();
        if self.cfg.mode == BackendMode::LocalBundleAdjustment {
            let ba = local_bundle_adjustment(
                &mut self.map,
                camera,
                &self.cfg.window,
                &self.cfg.bundle,
                &mut self.scratch.bundle,
                &mut self.scratch.window,
            );
            report.local_ba = Some(ba);
            report.times.local_ba_ns = clock.now_ns().saturating_sub(t2);
        }
        Ok(report)
    }

    /// Associates `kf`'s points with the map's landmarks (searching the run's place in a loaded
    /// map too) and inserts it, with depth terms when `measured`; the times and counts go
    /// into `report`.
    fn insert_keyframe(
        &mut self,
        kf: &Keyframe<N>,
        camera: &PinholeCamera,
        size: (usize, usize),
        measured: bool,
        clock: &mut impl Clock,
        report: &mut BackendReport,
    ) -> Result<(), Error> {
        let t0 = clock.now_ns();
        let scratch = &mut *self.scratch;
        // Where the run is in a loaded map: that keyframe and its most covisible.
        let mut place: heapless::Vec<u32, { MAX_PLACE_NEIGHBOURS + 1 }> = heapless::Vec::new();
        // Only a place the newest keyframes' search does not reach already.
        let reached = |p: u32| {
            self.map
                .newest_id()
                .is_some_and(|n| n.saturating_sub(p) < self.cfg.association.search_keyframes)
        };
        if let Some(p) = self.place.filter(|&p| !reached(p)) {
            let mut neighbours: heapless::Vec<(u32, u16), MAX_PLACE_NEIGHBOURS> =
                heapless::Vec::new();
            self.map.covisible(p, &mut neighbours);
            let _ = place.push(p);
            for n in neighbours.iter() {
                let _ = place.push(n.0);
            }
        }
        associate(
            &mut self.map,
            kf,
            camera,
            size,
            &self.cfg.association,
            &place,
            &mut scratch.association,
        );
        let t1 = clock.now_ns();
        report.times.association_ns = t1.saturating_sub(t0);
        report.points = kf.points.len();
        let depths = scratch.association.depths();
        let points = kf
            .points
            .iter()
            .zip(scratch.association.claims())
            .zip(depths.iter())
            .map(|((mp, claim), &z)| NewObservation {
                landmark: (claim != NO_LANDMARK).then_some(claim),
                world: mp.world,
                pixel: mp.pixel.to_f32(),
                depth_m: if measured { z } else { 0.0 },
                level: mp.level,
                descriptor: mp.descriptor,
                dynamic_probability: U0F8::ZERO,
            });
        report.insert = self
            .map
            .insert_keyframe(kf.frame, kf.world_from_camera, points)?;
        self.newest_frame = Some(kf.frame);
        self.place = follow_place(
            &mut self.map,
            self.place,
            self.loaded_newest,
            report.insert.id,
        );
        report.times.insert_ns = clock.now_ns().saturating_sub(t1);
        Ok(())
    }

    /// Looks for a loop closed by the newest keyframe (after [`Backend::keyframe_made`]) and,
    /// when one is verified, corrects the map by pose-graph optimisation, fuses the landmarks
    /// found twice and moves every kept keyframe of the tracker to its corrected pose.
    pub fn close_loop<
        const K: usize,
        const C: usize,
        F: FrameAccess,
        const V: usize,
        const E: usize,
        const M: usize,
    >(
        &mut self,
        tracker: &mut Tracker<'_, N, K, C, F>,
        closer: &mut LoopCloser<V, E, M>,
    ) -> LoopReport {
        let camera = *tracker.camera();
        let report = self.close_loop_in_map(&camera, closer);
        if report.corrected {
            self.write_correction_to_tracker(tracker);
        }
        report
    }

    /// The map side of [`Backend::close_loop`], without the tracker (a host runs it on the
    /// thread of [`Backend::take_keyframes`]); after a correction, give it to the tracker with
    /// [`Backend::write_correction_to_tracker`].
    pub fn close_loop_in_map<const V: usize, const E: usize, const M: usize>(
        &mut self,
        camera: &PinholeCamera,
        closer: &mut LoopCloser<V, E, M>,
    ) -> LoopReport {
        close_loop(
            &mut self.map,
            camera,
            &closer.config,
            &mut closer.state,
            &mut closer.graph,
            &mut closer.scratch,
        )
    }

    /// Moves every keyframe of `tracker` the map holds to its map pose, and its points to
    /// their landmarks' positions (after a loop correction).
    pub fn write_correction_to_tracker<const K: usize, const C: usize, F: FrameAccess>(
        &self,
        tracker: &mut Tracker<'_, N, K, C, F>,
    ) {
        let map = &self.map;
        for k in map.keyframes() {
            tracker.adjust_keyframe(k.frame, k.world_from_camera, |i| {
                point_position(map, k.id, i)
            });
        }
    }

    /// Moves the tracker's keyframes that the last window optimised to their map poses, and
    /// their points to their landmarks' positions; returns how many. [`Backend::keyframe_made`]
    /// calls it; after [`Backend::take_keyframes`], the caller does, before the tracker takes
    /// its next frame.
    pub fn write_to_tracker<const K: usize, const C: usize, F: FrameAccess>(
        &self,
        tracker: &mut Tracker<'_, N, K, C, F>,
    ) -> usize {
        let mut adjusted = 0;
        for &(id, optimised) in self.scratch.window.keyframes() {
            if !optimised {
                continue;
            }
            let Some(k) = self.map.keyframe(id) else {
                continue;
            };
            let (frame, pose): (u32, Pose) = (k.frame, k.world_from_camera);
            let moved = tracker.adjust_keyframe(frame, pose, |i| point_position(&self.map, id, i));
            adjusted += usize::from(moved);
        }
        adjusted
    }
}

/// The run's next place in a loaded map whose newest keyframe is `loaded`: the loaded
/// keyframe most covisible with the new keyframe `id`, or `place` when none is (`None`
/// without a place).
fn follow_place(
    map: &mut KeyframeMap<'_>,
    place: Option<u32>,
    loaded: Option<u32>,
    id: u32,
) -> Option<u32> {
    let (Some(place), Some(loaded)) = (place, loaded) else {
        return place;
    };
    // The new keyframe's own run dominates its covisibility: look further down the ranking.
    let mut neighbours: heapless::Vec<(u32, u16), 16> = heapless::Vec::new();
    map.covisible(id, &mut neighbours);
    let next = neighbours.iter().find(|n| n.0 <= loaded).map(|n| n.0);
    Some(next.unwrap_or(place))
}

/// The position of keyframe `id`'s point `i`: its landmark's, when it has one.
fn point_position(map: &KeyframeMap<'_>, id: u32, i: usize) -> Option<[f32; 3]> {
    let o = map.observation(id, i)?;
    map.landmark(o.landmark).map(|l| l.world)
}
