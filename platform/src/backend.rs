//! The core's back end on the host (`slam run --backend`): the keyframe map's storage on the
//! heap, and the refined trajectory.
//!
//! The trajectory of a run with the back end is written as ORB-SLAM2's `SaveTrajectoryTUM`
//! writes it: each frame is stored relative to the keyframe it was tracked from, and placed
//! at the end by that keyframe's final, refined pose. The keyframes' own poses are their
//! final ones. A keyframe the map has retired keeps the last pose it had there.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use slam_core::backend::{
    Backend, BackendConfig, BackendMode, BackendReport, BackendScratch, LoopCloser, LoopReport,
    MapRelocaliseReport,
};
use slam_core::map::keyframe_map::{KeyframeMap, KeyframeRecord, Landmark, MapObservation};
use slam_core::tracking::Keyframe;
use slam_core::{FrameOutput, NoClock, PinholeCamera, Pose, Tracker, TrackingState};

use crate::pose::isometry_from_pose;
use crate::run::boxed;
use crate::run::HOST_MAX_POINTS;
use crate::trajectory::StampedPose;

/// Keyframes the host's map holds.
pub const HOST_MAP_KEYFRAMES: usize = 256;
/// Landmarks the host's map holds.
pub const HOST_MAP_LANDMARKS: usize = 65_536;
/// Observations the host's map holds (about 1,000 per keyframe).
pub const HOST_MAP_OBSERVATIONS: usize = 262_144;
/// Poses of the host's local bundle adjustment (window and fixed keyframes).
pub const HOST_BA_POSES: usize = 16;
/// Landmarks of the host's local bundle adjustment.
pub const HOST_BA_LANDMARKS: usize = 2_000;
/// Observations of the host's local bundle adjustment.
pub const HOST_BA_OBSERVATIONS: usize = 10_000;

/// Keyframes of the host's loop-closing pose graph.
pub const HOST_LOOP_KEYFRAMES: usize = 256;
/// Edges of the host's loop-closing pose graph.
pub const HOST_LOOP_EDGES: usize = 1024;
/// Descriptor matches of the host's loop verification.
pub const HOST_LOOP_MATCHES: usize = 2048;

/// The host's loop closer.
pub type HostLoopCloser = LoopCloser<HOST_LOOP_KEYFRAMES, HOST_LOOP_EDGES, HOST_LOOP_MATCHES>;

/// The host back end's scratch for keyframes of `N` points.
pub type HostBackendScratch<const N: usize = HOST_MAX_POINTS> =
    BackendScratch<N, HOST_BA_POSES, HOST_BA_LANDMARKS, HOST_BA_OBSERVATIONS>;

/// The host back end for keyframes of `N` points.
pub type HostBackend<'s, const N: usize = HOST_MAX_POINTS> =
    Backend<'s, N, HOST_BA_POSES, HOST_BA_LANDMARKS, HOST_BA_OBSERVATIONS>;

/// The storage of the host's keyframe map and back end (keyframes of `N` points), on the
/// heap.
pub struct HostBackendStorage<const N: usize = HOST_MAX_POINTS> {
    keyframes: Vec<KeyframeRecord>,
    landmarks: Vec<Landmark>,
    observations: Vec<MapObservation>,
    scratch: Box<HostBackendScratch<N>>,
}

impl<const N: usize> std::fmt::Debug for HostBackendStorage<N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HostBackendStorage")
            .field("keyframes", &self.keyframes.len())
            .field("landmarks", &self.landmarks.len())
            .field("observations", &self.observations.len())
            .finish()
    }
}

impl<const N: usize> HostBackendStorage<N> {
    /// Storage for the host's capacities, the scratch built on a thread with the stack it
    /// needs; fails only when no such thread can be started.
    pub fn new() -> crate::Result<Self> {
        Ok(Self {
            keyframes: vec![KeyframeRecord::EMPTY; HOST_MAP_KEYFRAMES],
            landmarks: vec![Landmark::EMPTY; HOST_MAP_LANDMARKS],
            observations: vec![MapObservation::EMPTY; HOST_MAP_OBSERVATIONS],
            scratch: boxed(HostBackendScratch::<N>::new)?,
        })
    }

    /// Bytes of the storage.
    pub fn bytes(&self) -> usize {
        use std::mem::size_of;
        self.keyframes.len() * size_of::<KeyframeRecord>()
            + self.landmarks.len() * size_of::<Landmark>()
            + self.observations.len() * size_of::<MapObservation>()
            + size_of::<HostBackendScratch<N>>()
    }

    /// A back end over this storage.
    pub fn backend(&mut self, cfg: BackendConfig) -> Result<HostBackend<'_, N>, slam_core::Error> {
        let map = KeyframeMap::new(
            &mut self.keyframes,
            &mut self.landmarks,
            &mut self.observations,
        )?;
        Backend::new(cfg, map, &mut self.scratch)
    }
}

/// The back end's settings for `slam run --backend`.
pub fn backend_config(mode: BackendMode) -> BackendConfig {
    let mut cfg = BackendConfig::default();
    cfg.mode = mode;
    cfg
}

/// The frames of a run, each relative to its reference keyframe, and the keyframes' latest
/// poses: the refined trajectory.
#[derive(Debug, Default)]
pub struct RefinedTrajectory {
    /// Per posed frame: stamp, the reference keyframe's frame number, keyframe_from_camera.
    frames: Vec<(f64, u32, Isometry3<f64>)>,
    /// Latest world_from_camera of each keyframe, by its frame number.
    keyframes: HashMap<u32, Isometry3<f64>>,
    /// The keyframes' stamps, by frame number.
    keyframe_stamps: HashMap<u32, f64>,
}

impl RefinedTrajectory {
    /// Records a posed frame at `stamp`, at `world_from_camera`, tracked from the keyframe
    /// made from tracker frame `keyframe` at `world_from_keyframe` (as it was then).
    pub fn frame(
        &mut self,
        stamp: f64,
        world_from_camera: &Pose,
        keyframe: u32,
        world_from_keyframe: &Pose,
    ) {
        let wk = isometry_from_pose(world_from_keyframe);
        let wc = isometry_from_pose(world_from_camera);
        self.keyframes.entry(keyframe).or_insert(wk);
        self.frames.push((stamp, keyframe, wk.inverse() * wc));
    }

    /// Records that tracker frame `frame`, at `stamp`, became a keyframe.
    pub fn keyframe_made(&mut self, frame: u32, stamp: f64) {
        self.keyframe_stamps.insert(frame, stamp);
    }

    /// The stamp of the keyframe made from tracker frame `frame`.
    pub fn keyframe_stamp(&self, frame: u32) -> Option<f64> {
        self.keyframe_stamps.get(&frame).copied()
    }

    /// Takes the poses of the keyframes in `map`.
    pub fn update(&mut self, map: &KeyframeMap<'_>) {
        for k in map.keyframes() {
            self.keyframes
                .insert(k.frame, isometry_from_pose(&k.world_from_camera));
        }
    }

    /// The refined frame poses and keyframe poses.
    pub fn poses(&self) -> (Vec<StampedPose>, Vec<StampedPose>) {
        let frames = self
            .frames
            .iter()
            .filter_map(|(stamp, kf, rel)| {
                Some(StampedPose {
                    stamp: *stamp,
                    pose: self.keyframes.get(kf)? * rel,
                })
            })
            .collect();
        let keyframes = self
            .keyframe_stamps
            .iter()
            .filter_map(|(f, stamp)| {
                Some(StampedPose {
                    stamp: *stamp,
                    pose: *self.keyframes.get(f)?,
                })
            })
            .collect();
        (frames, keyframes)
    }
}

/// What the back end did over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BackendTally {
    /// Keyframes taken.
    pub keyframes: usize,
    /// Keyframe points.
    pub points: usize,
    /// Points associated with an existing landmark.
    pub associated: usize,
    /// Local bundle adjustments run.
    pub local_ba: usize,
    /// Observations the local bundle adjustments detached.
    pub detached: usize,
    /// Observations the credibility rule excluded (Eq. 7), summed over the solves.
    pub excluded_by_credibility: usize,
    /// Observations beyond the Huber threshold, summed over the solves.
    pub beyond_huber: usize,
    /// Landmarks rejected by the commit rule (Eq. 8).
    pub rejected: usize,
    /// Keyframes retired from the map.
    pub retired: usize,
    /// Seconds spent in the back end.
    pub seconds: f64,
    /// Loop searches run.
    pub loop_searches: usize,
    /// Loops closed.
    pub loops_closed: usize,
    /// Seconds of the slowest loop correction (search, verification, pose graph, fusion).
    pub slowest_loop_seconds: f64,
    /// The relocalisation into a loaded map (`None` without `--load-map`).
    pub map_relocalisation: Option<MapRelocalisation>,
}

/// How a run with a loaded map found its place in it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MapRelocalisation {
    /// Keyframes, landmarks and observations loaded.
    pub loaded: (usize, usize, usize),
    /// Attempts made (one per frame that made a first keyframe).
    pub attempts: usize,
    /// The stamp of the frame that relocalised (`None`: never, and nothing was posed).
    pub stamp: Option<f64>,
    /// The last attempt's report (the successful one when there was one).
    pub last: MapRelocaliseReport,
    /// Seconds of all attempts.
    pub seconds: f64,
}

impl BackendTally {
    /// Adds one keyframe's report, which took `seconds`.
    pub fn add(&mut self, r: &BackendReport, seconds: f64) {
        self.keyframes += 1;
        self.points += r.points;
        self.associated += usize::from(r.insert.associated);
        self.retired += usize::from(r.insert.retired);
        self.seconds += seconds;
        if let Some(ba) = &r.local_ba {
            self.local_ba += usize::from(ba.bundle.is_some());
            self.detached += ba.detached;
            self.rejected += ba.rejected;
            if let Some(b) = &ba.bundle {
                self.excluded_by_credibility += b.observations_excluded_by_credibility;
                self.beyond_huber += b.observations_beyond_huber;
            }
        }
    }

    /// Adds one loop search, which took `seconds`.
    pub fn add_loop(&mut self, r: &LoopReport, seconds: f64) {
        self.loop_searches += usize::from(!r.cooldown && r.query.is_some());
        if r.corrected {
            self.loops_closed += 1;
            self.slowest_loop_seconds = self.slowest_loop_seconds.max(seconds);
        }
    }

    /// Share of keyframe points associated with an existing landmark.
    pub fn association_rate(&self) -> f64 {
        if self.points == 0 {
            0.0
        } else {
            self.associated as f64 / self.points as f64
        }
    }
}

/// The back end of a run: its mode, and whether loops are closed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BackendChoice {
    /// What is done per keyframe.
    pub mode: BackendMode,
    /// Close loops too (after the local bundle adjustment).
    pub loop_closing: bool,
    /// Run each keyframe's back-end work (association, local bundle adjustment, loop
    /// closing) on a thread of its own, as ORB-SLAM's local mapping does, while the next
    /// frame is read; the results reach the tracker before it takes that frame, so the
    /// trajectory is the same as without the thread. Off: on the frame path.
    pub worker_thread: bool,
}

/// The map files of a run (`slam run --load-map`, `--save-map`).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MapFiles {
    /// Start from this saved map: the run relocalises in it, and poses no frame until it has,
    /// then writes its poses in the map's world frame.
    pub load: Option<PathBuf>,
    /// Save the map here at the end of the run.
    pub save: Option<PathBuf>,
}

/// The back end over one run's frames: it takes each frame after the tracker, and gives the
/// refined trajectory, its tally and the loops closed at the end.
pub struct BackendRun<'s, const N: usize> {
    /// The back end and the loop closer; on the worker while a keyframe's job runs.
    parts: Option<BackendParts<'s, N>>,
    /// The worker thread (`None`: the back end runs on the frame path).
    worker: Option<BackendWorker<'s, N>>,
    /// Copies of the keyframes a job takes (reused).
    spare: Vec<Keyframe<N>>,
    refined: RefinedTrajectory,
    /// The stamp of every tracker frame processed, by frame number.
    stamps: HashMap<u32, f64>,
    tally: BackendTally,
    loops: Vec<(f64, f64)>,
    /// Whether loops are closed (a loaded map needs the closer's scratch without it).
    loop_closing: bool,
    /// Waiting to relocalise in a loaded map: no frame is posed until then.
    anchoring: bool,
}

impl<const N: usize> std::fmt::Debug for BackendRun<'_, N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BackendRun")
            .field("tally", &self.tally)
            .field("loops", &self.loops)
            .finish()
    }
}

/// What a run's back end gives at the end.
#[derive(Debug)]
pub struct BackendOutcome {
    /// The refined poses of the posed frames.
    pub frames: Vec<StampedPose>,
    /// The refined poses of the keyframes.
    pub keyframes: Vec<StampedPose>,
    /// What the back end did.
    pub tally: BackendTally,
    /// The loops closed: the stamps of the querying and of the matched keyframe.
    pub loops: Vec<(f64, f64)>,
}

/// The back end and its loop closer, which move to the worker thread for a keyframe's job
/// and back.
struct BackendParts<'s, const N: usize> {
    backend: HostBackend<'s, N>,
    closer: Option<Box<HostLoopCloser>>,
}

/// One keyframe's back-end work, sent to the worker.
struct Job<'s, const N: usize> {
    parts: BackendParts<'s, N>,
    /// The keyframes to take, oldest first (copies of the tracker's).
    keyframes: Vec<Keyframe<N>>,
    camera: PinholeCamera,
    size: (usize, usize),
    measured: bool,
    close_loops: bool,
}

/// A job done, sent back by the worker.
struct Done<'s, const N: usize> {
    parts: BackendParts<'s, N>,
    keyframes: Vec<Keyframe<N>>,
    report: Result<BackendReport, slam_core::Error>,
    seconds: f64,
    /// The loop search and its seconds (when loops are closed).
    loop_search: Option<(LoopReport, f64)>,
}

impl<'s, const N: usize> Job<'s, N> {
    /// Association, insertion and the local bundle adjustment, then the loop search.
    fn run(mut self) -> Done<'s, N> {
        let t = std::time::Instant::now();
        let backend = &mut self.parts.backend;
        let report = backend.take_keyframes(
            self.keyframes.iter(),
            &self.camera,
            self.size,
            self.measured,
            &mut NoClock,
        );
        let seconds = t.elapsed().as_secs_f64();
        let loop_search = match (self.close_loops, self.parts.closer.as_deref_mut()) {
            (true, Some(closer)) if report.is_ok() => {
                let t = std::time::Instant::now();
                let lr = backend.close_loop_in_map(&self.camera, closer);
                Some((lr, t.elapsed().as_secs_f64()))
            }
            _ => None,
        };
        Done {
            parts: self.parts,
            keyframes: self.keyframes,
            report,
            seconds,
            loop_search,
        }
    }
}

/// The thread that runs the back end's keyframe jobs off the frame path (ORB-SLAM's local
/// mapping thread): one job at a time, each taken back before the tracker takes the next
/// frame.
struct BackendWorker<'s, const N: usize> {
    jobs: std::sync::mpsc::Sender<Job<'s, N>>,
    done: std::sync::mpsc::Receiver<Done<'s, N>>,
    /// A job is out.
    busy: bool,
}

/// Stack of the worker thread: the bundle adjustment's and the loop search's locals.
const WORKER_STACK_BYTES: usize = 16 << 20;

impl<'s, const N: usize> BackendWorker<'s, N> {
    /// Starts the worker in `scope`; it ends when the worker is dropped.
    fn spawn<'scope, 'env>(scope: &'scope std::thread::Scope<'scope, 'env>) -> crate::Result<Self>
    where
        's: 'scope,
    {
        let (jobs, job_rx) = std::sync::mpsc::channel::<Job<'s, N>>();
        let (done_tx, done) = std::sync::mpsc::channel();
        std::thread::Builder::new()
            .name("backend".to_string())
            .stack_size(WORKER_STACK_BYTES)
            .spawn_scoped(scope, move || {
                while let Ok(job) = job_rx.recv() {
                    if done_tx.send(job.run()).is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| {
                crate::Error::data(format!(
                    "cannot start the back end's thread ({WORKER_STACK_BYTES} bytes of stack): {e}"
                ))
            })?;
        Ok(Self {
            jobs,
            done,
            busy: false,
        })
    }
}

/// The error of a worker that stopped (it panicked).
fn worker_stopped() -> crate::Error {
    crate::Error::data("the back end's thread stopped".to_string())
}

/// What a job's results still are to give to the tracker.
#[derive(Debug, Clone, Copy)]
struct TrackerUpdate {
    /// The local bundle adjustment moved its window's keyframes.
    window: bool,
    /// A loop correction moved every keyframe.
    correction: bool,
}

impl TrackerUpdate {
    /// Moves `tracker`'s keyframes as `backend`'s map has them now.
    fn apply<const N: usize, const K: usize, const C: usize>(
        self,
        backend: &HostBackend<'_, N>,
        tracker: &mut Tracker<'_, N, K, C>,
    ) {
        if self.window {
            backend.write_to_tracker(tracker);
        }
        if self.correction {
            backend.write_correction_to_tracker(tracker);
        }
    }
}

/// A core error of the back end, for a person.
fn core_error(e: slam_core::Error) -> crate::Error {
    crate::Error::data(e.to_string())
}

impl<'s, const N: usize> BackendRun<'s, N> {
    /// The back end `choice` asks for, over `storage`, on the frame path (see
    /// [`BackendRun::start_worker`]).
    pub fn new(
        storage: &'s mut HostBackendStorage<N>,
        choice: BackendChoice,
    ) -> crate::Result<Self> {
        let closer = match choice.loop_closing {
            true => Some(boxed(HostLoopCloser::new)?),
            false => None,
        };
        let backend = storage
            .backend(backend_config(choice.mode))
            .map_err(|e| crate::Error::data(e.to_string()))?;
        Ok(Self {
            parts: Some(BackendParts { backend, closer }),
            worker: None,
            spare: Vec::new(),
            refined: RefinedTrajectory::default(),
            stamps: HashMap::new(),
            tally: BackendTally::default(),
            loops: Vec::new(),
            loop_closing: choice.loop_closing,
            anchoring: false,
        })
    }

    /// Moves each keyframe's work to a thread of `scope` ([`BackendChoice::worker_thread`]).
    /// The thread ends when this run is finished or dropped, which must happen inside
    /// `scope`.
    pub fn start_worker<'scope, 'env>(
        &mut self,
        scope: &'scope std::thread::Scope<'scope, 'env>,
    ) -> crate::Result<()>
    where
        's: 'scope,
    {
        if self.worker.is_none() {
            self.worker = Some(BackendWorker::spawn(scope)?);
        }
        Ok(())
    }

    /// The back end and closer, after [`BackendRun::take_back`] of the job that is out, if
    /// one is; `tracker` gets its results.
    fn parts<const K: usize, const C: usize>(
        &mut self,
        tracker: &mut Tracker<'_, N, K, C>,
    ) -> crate::Result<&mut BackendParts<'s, N>> {
        let update = self.wait_for_job()?;
        let parts = self.parts.as_mut().ok_or_else(worker_stopped)?;
        if let Some(u) = update {
            u.apply(&parts.backend, tracker);
        }
        Ok(parts)
    }

    /// Waits for the worker's job when one is out and takes it back ([`BackendRun::take_back`]);
    /// `None` when none was out.
    fn wait_for_job(&mut self) -> crate::Result<Option<TrackerUpdate>> {
        let Some(w) = self.worker.as_mut().filter(|w| w.busy) else {
            return Ok(None);
        };
        w.busy = false;
        let done = w.done.recv().map_err(|_| worker_stopped())?;
        self.take_back(done).map(Some)
    }

    /// Takes a job's parts and reports back into the run (tally, loops, refined poses); returns
    /// what the tracker is still to be given.
    fn take_back(&mut self, done: Done<'s, N>) -> crate::Result<TrackerUpdate> {
        self.spare = done.keyframes;
        self.parts = Some(done.parts);
        let r = done.report.map_err(core_error)?;
        self.tally.add(&r, done.seconds);
        let update = TrackerUpdate {
            window: r.local_ba.is_some(),
            correction: done.loop_search.as_ref().is_some_and(|l| l.0.corrected),
        };
        match done.loop_search {
            Some((lr, seconds)) => self.loop_searched(&lr, seconds),
            None => {
                if let Some(p) = self.parts.as_ref() {
                    self.refined.update(p.backend.map());
                }
            }
        }
        Ok(update)
    }

    /// Tallies a loop search and records the loop it closed.
    fn loop_searched(&mut self, lr: &LoopReport, seconds: f64) {
        self.tally.add_loop(lr, seconds);
        let Some(parts) = self.parts.as_ref() else {
            return;
        };
        let map = parts.backend.map();
        let stamp_of = |id: Option<u32>| self.refined.keyframe_stamp(map.keyframe(id?)?.frame);
        if let (true, Some(q), Some(m)) = (
            lr.corrected,
            stamp_of(lr.query),
            stamp_of(lr.matched_keyframe),
        ) {
            self.loops.push((q, m));
        }
        self.refined.update(map);
    }

    /// The back end and closer with no tracker to give a job's results to (saving, the end).
    fn settled_parts(&mut self) -> crate::Result<&mut BackendParts<'s, N>> {
        self.wait_for_job()?;
        self.parts.as_mut().ok_or_else(worker_stopped)
    }

    /// Takes back the job of the previous frame's keyframe, when one is out, and gives its
    /// results to `tracker`. Call it before `tracker` takes the next frame, so that the job
    /// runs while that frame is read: the results are then those of the back end on the
    /// frame path. ([`BackendRun::frame`] takes the job back too, a frame late.)
    pub fn before_frame<const K: usize, const C: usize>(
        &mut self,
        tracker: &mut Tracker<'_, N, K, C>,
    ) -> crate::Result<()> {
        self.parts(tracker).map(|_| ())
    }

    /// Loads the map saved in `path` and numbers `tracker`'s frames after its keyframes'; the
    /// run then poses no frame until it has relocalised in the map. Call it before the first
    /// frame. Errors name the file and what was wrong with it.
    pub fn load_map<const K: usize, const C: usize>(
        &mut self,
        path: &Path,
        tracker: &mut Tracker<'_, N, K, C>,
    ) -> crate::Result<()> {
        let bytes = std::fs::read(path).map_err(|e| crate::Error::io(path, e))?;
        let parts = self.parts(&mut *tracker)?;
        let report = parts.backend.load_map(&bytes).map_err(|e| {
            crate::Error::data(format!(
                "{}: not a map this build can load ({} bytes): {e}",
                path.display(),
                bytes.len()
            ))
        })?;
        let latest = parts.backend.latest_frame().ok_or_else(|| {
            crate::Error::data(format!(
                "{}: the map holds no keyframe, so there is nothing to relocalise in",
                path.display()
            ))
        })?;
        if !tracker.continue_numbering_after(latest) {
            return Err(crate::Error::data(format!(
                "{}: the map must be loaded before the first frame",
                path.display()
            )));
        }
        if parts.closer.is_none() {
            parts.closer = Some(boxed(HostLoopCloser::new)?);
        }
        self.anchoring = true;
        self.tally.map_relocalisation = Some(MapRelocalisation {
            loaded: (report.keyframes, report.landmarks, report.observations),
            ..MapRelocalisation::default()
        });
        Ok(())
    }

    /// Saves the map to `path` (after the job that is out, if one is). Errors name the file.
    pub fn save_map(&mut self, path: &Path) -> crate::Result<()> {
        let error = |e: &dyn std::fmt::Display| {
            crate::Error::data(format!(
                "{}: the map could not be saved: {e}",
                path.display()
            ))
        };
        let backend = &self.settled_parts()?.backend;
        let mut buf = vec![0u8; backend.saved_map_bytes()];
        let n = backend.save_map(&mut buf).map_err(|e| error(&e))?;
        buf.truncate(n);
        std::fs::write(path, &buf).map_err(|e| crate::Error::io(path, e))
    }

    /// While anchoring in a loaded map: tries to relocalise the keyframe `tracker` has just
    /// made (true on success, everything of the tracker then in the map's world), or resets
    /// the tracker so that the next frame tries again.
    fn anchor<const K: usize, const C: usize>(
        &mut self,
        tracker: &mut Tracker<'_, N, K, C>,
        out: &mut FrameOutput,
        stamp: f64,
    ) -> crate::Result<bool> {
        let t = std::time::Instant::now();
        let parts = self.parts(&mut *tracker)?;
        let report = match (out.keyframe, parts.closer.as_deref_mut()) {
            (true, Some(closer)) => Some(parts.backend.relocalise_in_map(tracker, closer)),
            _ => None,
        };
        let seconds = t.elapsed().as_secs_f64();
        if let (Some(r), Some(m)) = (&report, self.tally.map_relocalisation.as_mut()) {
            m.attempts += 1;
            m.last = *r;
            m.seconds += seconds;
        }
        let found = report.and_then(|r| r.world_from_camera);
        Ok(match (found, tracker.newest_keyframe()) {
            (Some(_), Some(kf)) => {
                // The frame made the keyframe: its pose is the keyframe's, now in the map.
                out.world_from_camera = Some(kf.world_from_camera);
                out.state = TrackingState::Relocalised;
                if let Some(m) = self.tally.map_relocalisation.as_mut() {
                    m.stamp = Some(stamp);
                }
                self.anchoring = false;
                true
            }
            _ => {
                tracker.reset();
                out.world_from_camera = None;
                out.state = TrackingState::Initialising;
                out.keyframe = false;
                false
            }
        })
    }

    /// Takes the frame at `stamp` that `tracker` has just processed into `out`: takes back
    /// the previous keyframe's job when one is out (its refined poses and any loop correction
    /// go to the tracker), records the frame's pose against its keyframe, and when it made a
    /// keyframe runs the back end on it and the loop closer (on the worker, or here). With a
    /// loaded map, until the run has relocalised in it, each frame is an attempt and `out` is
    /// changed to say whether it gave a pose (in the map's frame) or none.
    pub fn frame<const K: usize, const C: usize>(
        &mut self,
        tracker: &mut Tracker<'_, N, K, C>,
        out: &mut FrameOutput,
        stamp: f64,
    ) -> crate::Result<()> {
        if self.anchoring && !self.anchor(tracker, out, stamp)? {
            return Ok(());
        }
        self.stamps.insert(tracker.frame(), stamp);
        if let (Some(p), Some(kf)) = (&out.world_from_camera, tracker.newest_keyframe()) {
            if out.keyframe {
                // A keyframe made from an earlier frame (a monocular initialisation's first
                // view) is posed there, at the keyframe itself.
                for k in tracker.keyframes().filter(|k| k.frame != kf.frame) {
                    let at = self.stamps.get(&k.frame).copied();
                    if let Some(t) = at.filter(|_| self.refined.keyframe_stamp(k.frame).is_none()) {
                        let w = &k.world_from_camera;
                        self.refined.frame(t, w, k.frame, w);
                        self.refined.keyframe_made(k.frame, t);
                    }
                }
            }
            self.refined
                .frame(stamp, p, kf.frame, &kf.world_from_camera);
            if out.keyframe {
                self.refined.keyframe_made(kf.frame, stamp);
            }
        }
        self.parts(&mut *tracker)?.backend.frame_done(tracker);
        if out.keyframe {
            self.keyframe_job(tracker)?;
        }
        Ok(())
    }

    /// The job of the keyframe `tracker` has just made (and of any made before it that the map
    /// has not taken): sent to the worker, or without one run here and its results given to
    /// `tracker` at once. Both ways run the same steps in the same order.
    fn keyframe_job<const K: usize, const C: usize>(
        &mut self,
        tracker: &mut Tracker<'_, N, K, C>,
    ) -> crate::Result<()> {
        let Some(parts) = self.parts.take() else {
            return Err(worker_stopped());
        };
        let mut keyframes = std::mem::take(&mut self.spare);
        keyframes.clear();
        keyframes.extend(parts.backend.new_keyframes(tracker).cloned());
        let job = Job {
            parts,
            keyframes,
            camera: *tracker.camera(),
            size: (tracker.config().width, tracker.config().height),
            measured: !tracker.config().monocular.enabled,
            close_loops: self.loop_closing,
        };
        match self.worker.as_mut() {
            Some(worker) => {
                worker.jobs.send(job).map_err(|_| worker_stopped())?;
                worker.busy = true;
            }
            None => {
                let update = self.take_back(job.run())?;
                if let Some(parts) = self.parts.as_ref() {
                    update.apply(&parts.backend, tracker);
                }
            }
        }
        Ok(())
    }

    /// The refined trajectory, the tally and the loops (after the job that is out, if one
    /// is).
    pub fn finish(mut self) -> crate::Result<BackendOutcome> {
        self.settled_parts()?;
        let (frames, keyframes) = self.refined.poses();
        Ok(BackendOutcome {
            frames,
            keyframes,
            tally: self.tally,
            loops: self.loops,
        })
    }
}
