//! `slam run`: the RGB-D tracker of `slam-core` over a dataset, with its outputs.
//!
//! Frames are decoded one at a time (the dataset's lazy frame list), converted for the core
//! (gray `u8`; depth in metres back to 16-bit millimetres, `units_per_metre = 1000`), and fed
//! to [`slam_core::Tracker`] with a clock on `std::time::Instant`. The run
//! writes, in the output folder:
//!
//! - `trajectory.txt`: TUM format, world from camera, one row per frame that has a pose (lost
//!   and initialising frames have none and are not written);
//! - `keyframes.txt`: the keyframes, same format;
//! - `stats.csv`: per frame, the state, the counts after each stage and the time of each stage;
//! - `loops.txt`: the loops the back end closed, `t_query t_match` a line (the format
//!   `slam eval --loops` reads; only the comment line when none was closed).
//!
//! With the back end (`slam run --backend`), the trajectory and keyframes are the refined ones
//! ([`crate::backend`]). The four files are written together or not at all ([`write_outputs`]), and the folder is
//! checked before the first frame ([`prepare_outputs`]).
//!
//! The tracker's world is its first camera. When the dataset has ground truth, the estimate is
//! evaluated against it (ATE after SE(3) alignment, RPE over 1 frame) as `slam eval` does.
//! Lens distortion is not modelled by the tracker yet: datasets with distortion are run as if
//! they had none, and a warning says so.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use slam_core::backend::BackendMode;
use slam_core::image::{Copied, DepthView, Frame, ImageView};
use slam_core::tracking::embedded::{
    embedded_config, EMBEDDED_CANDIDATES, EMBEDDED_KEYFRAMES, EMBEDDED_MAX_POINTS,
};
use slam_core::tracking::{tracker_pixel_bytes, GeometricGate, MaskPrior};
use slam_core::{
    Clock, FrameOutput, PinholeCamera, Tracker, TrackerConfig, TrackerResources, TrackingState,
};

pub use crate::backend::{BackendChoice, MapFiles};
use crate::backend::{BackendRun, BackendTally, HostBackendStorage};
use crate::dataset::{Dataset, Layout};
use crate::error::{shown, Error, Result};
use crate::eval::{evaluate, EvalOptions, EvalReport};
use crate::output::Staged;
use crate::pose::isometry_from_pose;
use crate::profile::{
    embedded_factor, halve_depth_mm, halve_gray, halve_mask, scaled_camera, Profile,
};
use crate::rejection::{MaskList, RejectionTally};
use crate::trajectory::{StampedPose, Trajectory};

/// Points per keyframe of the host tracker.
pub const HOST_MAX_POINTS: usize = 1000;
/// Keyframes kept for relocalisation on the host.
pub const HOST_KEYFRAMES: usize = 8;
/// Extractor candidate capacity on the host.
pub const HOST_CANDIDATES: usize = 4096;

/// The host tracker type (frames copied in).
pub type HostTracker<'r> = Tracker<'r, HOST_MAX_POINTS, HOST_KEYFRAMES, HOST_CANDIDATES>;

/// The host tracker's buffers, with its pixel storage on the heap.
pub type HostResources =
    TrackerResources<HOST_MAX_POINTS, HOST_KEYFRAMES, HOST_CANDIDATES, Vec<u8>>;

struct HostClock(Instant);

impl Clock for HostClock {
    fn now_ns(&mut self) -> u64 {
        u64::try_from(self.0.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }
}

/// One frame's record.
#[derive(Debug, Clone)]
pub struct FrameRecord {
    /// Frame index in the dataset.
    pub index: usize,
    /// Timestamp, seconds.
    pub stamp: f64,
    /// What the tracker said.
    pub output: FrameOutput,
    /// Wall time of the whole `process` call, seconds.
    pub seconds: f64,
    /// The dynamic-point rejection against the frame's mask of moving objects, when it has one.
    pub rejection: Option<RejectionTally>,
    /// Every point of the rejection's record, with whether it lies on the frame's mask (when
    /// [`RunOptions::keep_points`] asked for them).
    pub points: Vec<(slam_core::tracking::PointFate, Option<bool>)>,
}

/// The result of a run.
#[derive(Debug)]
pub struct RunSummary {
    /// Every frame.
    pub frames: Vec<FrameRecord>,
    /// The estimated trajectory (frames with a pose).
    pub trajectory: Trajectory,
    /// The keyframes.
    pub keyframes: Trajectory,
    /// Evaluation against the dataset's ground truth, when it has one.
    pub report: Option<EvalReport>,
    /// Why there is no `report` although the dataset has ground truth (too few poses, no
    /// pairs in time, ...); `None` when there is a report or no ground truth.
    pub not_evaluated: Option<String>,
    /// Warnings for people (distortion ignored, ...).
    pub warnings: Vec<String>,
    /// What the back end did (`None` when it was off).
    pub backend: Option<BackendTally>,
    /// The loops closed: the stamps of the querying keyframe and of the old keyframe it
    /// matched.
    pub loops: Vec<(f64, f64)>,
    /// Whether the run tracked monocularly (scale arbitrary, evaluated in Sim(3)).
    pub monocular: bool,
}

impl RunSummary {
    /// Frames that ended lost.
    pub fn lost(&self) -> usize {
        self.frames
            .iter()
            .filter(|f| f.output.state == TrackingState::Lost)
            .count()
    }

    /// The dynamic-point rejection against the masks, summed over the frames that have one.
    pub fn rejection(&self) -> Option<RejectionTally> {
        total_rejection(&self.frames)
    }

    /// Median and 99th percentile of the per-frame time, milliseconds.
    pub fn time_percentiles_ms(&self) -> (f64, f64) {
        let mut t: Vec<f64> = self.frames.iter().map(|f| f.seconds * 1e3).collect();
        if t.is_empty() {
            return (0.0, 0.0);
        }
        t.sort_by(f64::total_cmp);
        let at = |q: f64| t[((t.len() - 1) as f64 * q).round() as usize];
        (at(0.5), at(0.99))
    }
}

/// The rejection tallies of `frames` summed (`None` when no frame had a mask).
pub fn total_rejection(frames: &[FrameRecord]) -> Option<RejectionTally> {
    let mut total: Option<RejectionTally> = None;
    for t in frames.iter().filter_map(|f| f.rejection.as_ref()) {
        total.get_or_insert_with(RejectionTally::default).add(t);
    }
    total.map(|mut t| {
        t.frames = frames.iter().filter(|f| f.rejection.is_some()).count();
        t
    })
}

/// How `slam run` tracks.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Process at most this many frames.
    pub max_frames: Option<usize>,
    /// Run the dynamic-point rejection (default true, as the tracker's).
    pub dynamic_rejection: bool,
    /// The geometric gate (default: the tracker's, the 8 px homography gate).
    pub gate: Option<GeometricGate>,
    /// Give the tracker the dataset's masks of moving objects (`mask.txt`) as its dynamic
    /// prior (default false: the masks only measure the rejection).
    pub mask_prior: bool,
    /// Keep every point of the rejection's record per frame ([`FrameRecord::points`]; default
    /// false).
    pub keep_points: bool,
    /// Frames a cell with a moving point stays free of keyframe points (default: the
    /// tracker's, `DynamicRejectionConfig::cell_memory_frames`).
    pub cell_memory_frames: Option<u8>,
    /// Neighbouring cells a marked cell also keeps free (default: none when the back end runs
    /// its local bundle adjustment, else the tracker's, `DynamicRejectionConfig::cell_dilation`;
    /// see `docs/decisions.md`).
    pub cell_dilation: Option<u8>,
    /// The share of the pose's outliers a frame needs before they mark cells (default 5% when
    /// the back end runs its local bundle adjustment, else the tracker's,
    /// `DynamicRejectionConfig::min_pose_outlier_share`, 0; see `docs/decisions.md`).
    pub pose_outlier_share: Option<f64>,
    /// Keypoints a keyframe keeps at most (default: the profile's, 500 for the full tracker at
    /// 640x480, [`EMBEDDED_MAX_POINTS`] for the embedded one); at most the tracker's capacity
    /// ([`HOST_MAX_POINTS`] or [`EMBEDDED_MAX_POINTS`]), or the run is refused.
    pub max_features: Option<usize>,
    /// The tracker: the host's full one (default), or the firmware's embedded one on frames
    /// scaled to 320x240 ([`crate::profile`]).
    pub profile: Profile,
    /// The back end (`None`: off, the tracker alone). Default: local bundle adjustment and
    /// loop closing. The embedded profile has none (its firmware runs the tracker alone):
    /// with it this must be `None`, or the run is refused.
    pub backend: Option<BackendChoice>,
    /// The map to start from and where to save the map (both need the back end).
    pub maps: MapFiles,
    /// The dataset frame the run starts at (default 0); `max_frames` counts from it.
    pub first_frame: usize,
    /// Track monocularly (points triangulated, depth ignored) and evaluate with Sim(3)
    /// alignment. Default false; a folder without any depth image (KITTI) is always tracked
    /// monocularly.
    pub monocular: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            max_frames: None,
            dynamic_rejection: true,
            gate: None,
            mask_prior: false,
            keep_points: false,
            cell_memory_frames: None,
            cell_dilation: None,
            pose_outlier_share: None,
            max_features: None,
            profile: Profile::Full,
            backend: Some(BackendChoice {
                mode: BackendMode::LocalBundleAdjustment,
                loop_closing: true,
                worker_thread: true,
            }),
            maps: MapFiles::default(),
            first_frame: 0,
            monocular: false,
        }
    }
}

impl RunOptions {
    /// The tracker configuration for `width x height` frames.
    /// For the embedded profile the base is `embedded_config()` (320x240) whatever the size.
    pub fn tracker_config(&self, width: usize, height: usize) -> TrackerConfig {
        let mut cfg = match self.profile {
            Profile::Full => TrackerConfig::new(width, height),
            Profile::Embedded => embedded_config(),
        };
        if self
            .backend
            .as_ref()
            .is_some_and(|b| b.mode == BackendMode::LocalBundleAdjustment)
        {
            cfg.dynamic = cfg.dynamic.for_local_bundle_adjustment();
        }
        cfg.dynamic.enabled = self.dynamic_rejection;
        if let Some(m) = self.cell_memory_frames {
            cfg.dynamic.cell_memory_frames = m;
        }
        if let Some(d) = self.cell_dilation {
            cfg.dynamic.cell_dilation = d;
        }
        if let Some(s) = self.pose_outlier_share {
            cfg.dynamic.min_pose_outlier_share = fixed::types::U0F16::saturating_from_num(s);
        }
        if let Some(g) = self.gate {
            cfg.gate = g;
        }
        if let Some(n) = self.max_features {
            cfg.extractor.max_features = n;
        }
        if self.monocular {
            cfg.monocular.enabled = true;
            // The triangle voting needs depth.
            cfg.dynamic.enabled = false;
        }
        cfg
    }
}

/// An error saying why no frame of `dataset` has a depth image, followed by `consequence`;
/// `Ok` when one has.
pub(crate) fn require_depth(dataset: &Dataset, consequence: &str) -> Result<()> {
    if dataset.frames.iter().any(|f| f.depth.is_some()) {
        return Ok(());
    }
    let root = &dataset.root;
    let why = match dataset.layout {
        Layout::Tum => {
            let list = root.join("depth.txt");
            if list.is_file() {
                format!(
                    "{}: no depth image listed within 0.02 s of an image of rgb.txt \
                     (expected lines `timestamp depth/FILE.png`)",
                    list.display()
                )
            } else {
                format!(
                    "{}: not found (expected the depth image list)",
                    list.display()
                )
            }
        }
        Layout::Kitti => format!(
            "{}: a KITTI odometry folder has no depth images",
            root.display()
        ),
        Layout::SevenScenes => format!(
            "{}: no frame-XXXXXX.depth.png next to the colour images",
            root.display()
        ),
    };
    Err(Error::data(format!("{why}; {consequence}")))
}

/// Runs the tracker over `dataset` as `options` say, calling `progress` after each frame. A
/// TUM folder with a `mask.txt` (masks of moving objects, as `slam synth` writes) has its
/// masks read too, to measure the dynamic-point rejection ([`RejectionTally`]) and, with
/// [`RunOptions::mask_prior`], as the tracker's dynamic prior.
pub fn run_dataset(
    dataset: &Dataset,
    options: &RunOptions,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RunSummary> {
    let max_frames = options.max_frames;
    let cam = &dataset.camera;
    let mut warnings = Vec::new();
    if cam.distortion.iter().any(|&d| d != 0.0) {
        warnings.push(format!(
            "{}: the camera has lens distortion {:?}, which the tracker does not model yet; \
             poses will be less accurate",
            dataset.root.display(),
            cam.distortion
        ));
    }
    // A KITTI folder has no depth: it is tracked monocularly. Elsewhere missing depth is an
    // error unless monocular tracking was asked for (it is more likely a broken folder).
    let monocular = options.monocular || dataset.layout == Layout::Kitti;
    if !monocular {
        require_depth(
            dataset,
            "the RGB-D tracker needs a depth image per frame, so this folder cannot be tracked \
             with depth (--mono tracks it with the camera alone)",
        )?;
    }
    let options = &RunOptions {
        monocular,
        ..options.clone()
    };
    if monocular && options.profile == Profile::Embedded {
        return Err(Error::data(format!(
            "{}: the embedded profile is RGB-D only; monocular tracking (--mono, or a folder \
             without depth images) runs with --profile full",
            dataset.root.display()
        )));
    }
    if let Some(n) = options.max_features {
        let (capacity, profile) = match options.profile {
            Profile::Full => (HOST_MAX_POINTS, "full"),
            Profile::Embedded => (EMBEDDED_MAX_POINTS, "embedded"),
        };
        if n == 0 || n > capacity {
            return Err(Error::data(format!(
                "--features {n}: a keyframe keeps 1 to {capacity} keypoints with the {profile} \
                 profile (its tracker's capacity)"
            )));
        }
    }
    dataset.check_camera()?;
    // The embedded profile halves 640x480 frames on the way in.
    let factor = match options.profile {
        Profile::Full => 1,
        Profile::Embedded => {
            embedded_factor(cam.width, cam.height, &shown(&dataset.root).to_string())?
        }
    };
    let cam = &scaled_camera(cam, factor);
    let camera = PinholeCamera::new(cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32);
    let (w, h) = (cam.width as usize, cam.height as usize);
    let (full_w, full_h) = (w * factor, h * factor);
    let first = options.first_frame;
    if first >= dataset.len() {
        return Err(Error::data(format!(
            "{}: --first-frame {first} is past the last frame (the dataset has {} frames, \
             numbered from 0)",
            dataset.root.display(),
            dataset.len()
        )));
    }
    if options.backend.is_none() {
        for (flag, file) in [
            ("--load-map", &options.maps.load),
            ("--save-map", &options.maps.save),
        ] {
            if let Some(f) = file {
                return Err(Error::data(format!(
                    "{}: {flag} needs the back end's keyframe map; it is off (--backend off or \
                     --profile embedded)",
                    f.display()
                )));
            }
        }
    }
    let n = max_frames.unwrap_or(usize::MAX).min(dataset.len() - first);
    let mut depth_mm: Vec<u16> = Vec::new();
    let masks = MaskList::open(&dataset.root)?;
    if options.mask_prior && masks.is_none() {
        return Err(Error::data(format!(
            "{}: --dynamic-prior mask needs a mask.txt listing masks of moving objects (as \
             `slam synth` writes); there is none",
            dataset.root.display()
        )));
    }
    let mut load = |i: usize| -> Result<HostFrame> {
        // Sizes are checked there: image as the camera, depth as the image.
        let f = dataset.load_frame(first + i, true)?;
        let depth = match &f.depth {
            Some(d) => {
                crate::mapping::depth_mm(d, &mut depth_mm);
                Some(std::mem::take(&mut depth_mm))
            }
            None => None,
        };
        let mask = match masks
            .as_ref()
            .and_then(|m| m.at(f.stamp, MASK_MAX_DIFFERENCE))
        {
            Some(p) => {
                let m = crate::image::load_gray(p)?;
                if (m.width, m.height) != (f.gray.width, f.gray.height) {
                    return Err(Error::data(format!(
                        "{}: the mask is {}x{}, expected the image's {}x{}",
                        p.display(),
                        m.width,
                        m.height,
                        f.gray.width,
                        f.gray.height
                    )));
                }
                Some(m.data)
            }
            None => None,
        };
        if factor == 1 {
            return Ok(HostFrame {
                stamp: f.stamp,
                gray: f.gray.data,
                depth,
                depth_units_per_metre: 1000,
                mask,
            });
        }
        Ok(HostFrame {
            stamp: f.stamp,
            gray: halve_gray(&f.gray.data, full_w, full_h),
            depth: depth.map(|d| halve_depth_mm(&d, full_w, full_h)),
            depth_units_per_metre: 1000,
            mask: mask.map(|m| halve_mask(&m, full_w, full_h)),
        })
    };
    let place = |i: usize, stamp: f64| {
        format!(
            "{} frame {} (t = {stamp:.6})",
            shown(&dataset.root),
            first + i
        )
    };
    let name = shown(&dataset.root).to_string();
    let source = FrameSource {
        name: &name,
        load: &mut load,
        place: &place,
        mask_prior: options.mask_prior,
        keep_points: options.keep_points,
        first_index: first,
    };
    let cfg = options.tracker_config(w, h);
    let tracked = match options.profile {
        Profile::Full => track_frames(
            camera,
            cfg,
            n,
            source,
            options.backend,
            &options.maps,
            progress,
        )?,
        Profile::Embedded => {
            track_frames_embedded(camera, cfg, n, source, options.backend, progress)?
        }
    };
    let Tracked {
        frames,
        trajectory,
        keyframes,
        backend,
        loops,
    } = tracked;
    let gt = dataset.ground_truth.len();
    let (report, not_evaluated) = if gt == 0 {
        (None, None)
    } else if trajectory.len() < 2 {
        (
            None,
            Some(format!(
                "not evaluated: the run gave {} pose{} of {} frame{}, 2 are needed (the ground truth has {gt} poses)",
                trajectory.len(),
                if trajectory.len() == 1 { "" } else { "s" },
                frames.len(),
                if frames.len() == 1 { "" } else { "s" },
            )),
        )
    } else {
        let mut eval = EvalOptions::default();
        eval.ate.with_scale = monocular;
        match evaluate(&dataset.ground_truth, &trajectory, &eval) {
            Ok(r) => (Some(r), None),
            Err(e) => (None, Some(format!("not evaluated: {e}"))),
        }
    };
    if let Some(why) = &not_evaluated {
        warnings.push(format!("{}: ATE and RPE {why}", dataset.root.display()));
    }
    Ok(RunSummary {
        frames,
        trajectory,
        keyframes,
        report,
        not_evaluated,
        warnings,
        backend,
        loops,
        monocular,
    })
}

/// Writes the rejection's record of every frame of `summary` to `path` as CSV: `frame,
/// landmark, x, y, score, fate, on_mask` (score 0 to 1; fate kept, prior, voting or epipolar;
/// on_mask 1, 0, or empty without a mask).
pub fn write_points(summary: &RunSummary, path: &Path) -> Result<PathBuf> {
    let mut csv = String::from("frame,landmark,x,y,score,fate,on_mask\n");
    for f in &summary.frames {
        for (p, on) in &f.points {
            let [x, y] = p.pixel.to_f32();
            let fate = match p.fate {
                slam_core::tracking::Fate::Kept => "kept",
                slam_core::tracking::Fate::Prior => "prior",
                slam_core::tracking::Fate::Voting => "voting",
                slam_core::tracking::Fate::Epipolar => "epipolar",
            };
            let on = on.map_or(String::new(), |b| u8::from(b).to_string());
            let _ = writeln!(
                csv,
                "{},{},{x:.2},{y:.2},{:.3},{fate},{on}",
                f.index,
                p.landmark,
                p.score.to_num::<f32>()
            );
        }
    }
    let mut staged = Staged::new();
    staged.write(path, csv.as_bytes())?;
    let mut files = staged.commit()?;
    Ok(files.pop().unwrap_or_else(|| path.to_path_buf()))
}

/// The files a run writes into its output folder.
pub const RUN_FILES: [&str; 4] = ["trajectory.txt", "keyframes.txt", "stats.csv", "loops.txt"];

/// Checks the output folder of a run before the run ([`crate::output::prepare_dir`]): creates
/// it, checks that it takes files and that none of [`RUN_FILES`] is a folder.
pub fn prepare_outputs(out: &Path) -> Result<crate::output::Created> {
    crate::output::prepare_dir(out, "--out", &RUN_FILES)
}

/// Writes `trajectory.txt`, `keyframes.txt` and `stats.csv` into `out`, all three or none:
/// they are written to temporary names and renamed together ([`crate::output::Staged`]).
pub fn write_outputs(summary: &RunSummary, out: &Path) -> Result<Vec<PathBuf>> {
    let created = prepare_outputs(out)?;
    let [traj, kf, stats, loops_file] = RUN_FILES.map(|name| out.join(name));
    let mut staged = Staged::new();
    staged.write(&traj, summary.trajectory.to_tum_string().as_bytes())?;
    staged.write(&kf, summary.keyframes.to_tum_string().as_bytes())?;
    let mut csv = String::from(
        "frame,stamp,state,keyframe,detected,to_track,tracked,after_orientation,after_prior,after_voting,after_epipolar,after_homography,pnp_inliers,fundamental_iterations,on_mask,removed,removed_on_mask,pyramid_ms,flow_ms,cull_ms,voting_ms,ransac_ms,pnp_ms,keyframe_ms,total_ms,candidates,triangulated,initialisation\n",
    );
    for f in &summary.frames {
        let (c, t) = (&f.output.counts, &f.output.times);
        let ms = |ns: u64| ns as f64 * 1e-6;
        // Empty without a mask.
        let (on_mask, removed, removed_on_mask) = match &f.rejection {
            Some(r) => (
                r.on_mask.to_string(),
                r.removed.to_string(),
                r.removed_on_mask.to_string(),
            ),
            None => Default::default(),
        };
        let _ = writeln!(
            csv,
            "{},{:.6},{:?},{},{},{},{},{},{},{},{},{},{},{},{on_mask},{removed},{removed_on_mask},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{},{},{}",
            f.index,
            f.stamp,
            f.output.state,
            u8::from(f.output.keyframe),
            c.detected,
            c.to_track,
            c.tracked,
            c.after_orientation,
            c.after_prior,
            c.after_voting,
            c.after_epipolar,
            c.after_homography,
            c.pnp_inliers,
            c.fundamental_iterations,
            ms(t.pyramid_ns),
            ms(t.flow_ns),
            ms(t.cull_ns),
            ms(t.voting_ns),
            ms(t.ransac_ns),
            ms(t.pnp_ns),
            ms(t.keyframe_ns),
            f.seconds * 1e3,
            c.candidates,
            c.triangulated,
            f.output.initialisation.map_or("", |w| w.name()),
        );
    }
    staged.write(&stats, csv.as_bytes())?;
    let mut text = String::from(
        "# loops closed: t_query t_match (stamps of the querying and the matched keyframe, s)\n",
    );
    for (q, m) in &summary.loops {
        let _ = writeln!(text, "{q:.6} {m:.6}");
    }
    staged.write(&loops_file, text.as_bytes())?;
    let files = staged.commit()?;
    created.keep();
    Ok(files)
}

/// Largest time difference between a frame and its mask, seconds.
pub const MASK_MAX_DIFFERENCE: f64 = 0.005;

/// One frame for [`track_frames`]: gray pixels and depth, row-major, of the tracker's size.
#[derive(Debug, Clone)]
pub struct HostFrame {
    /// Timestamp, seconds.
    pub stamp: f64,
    /// Gray pixels, `width * height`.
    pub gray: Vec<u8>,
    /// Depth, `width * height` values (0: no depth), when the frame has it.
    pub depth: Option<Vec<u16>>,
    /// Depth values per metre (1000 for millimetres, 5000 for TUM's PNGs).
    pub depth_units_per_metre: u16,
    /// The mask of moving objects (`width * height`, non-zero where one is seen), when known.
    pub mask: Option<Vec<u8>>,
}

/// What [`track_frames`] gives back.
#[derive(Debug)]
pub struct Tracked {
    /// Every frame.
    pub frames: Vec<FrameRecord>,
    /// The frames with a pose.
    pub trajectory: Trajectory,
    /// The keyframes.
    pub keyframes: Trajectory,
    /// What the back end did (`None` when it was off).
    pub backend: Option<BackendTally>,
    /// The loops closed (querying and matched keyframe stamps).
    pub loops: Vec<(f64, f64)>,
}

/// Where [`track_frames`] gets its frames.
pub struct FrameSource<'a> {
    /// The source's name for errors (a folder, a preset and seed).
    pub name: &'a str,
    /// Loads frame `i`.
    pub load: &'a mut dyn FnMut(usize) -> Result<HostFrame>,
    /// Names frame `i`, at `stamp`, for its errors.
    pub place: &'a dyn Fn(usize, f64) -> String,
    /// Give the tracker each frame's mask as its dynamic prior (frames without one get none).
    pub mask_prior: bool,
    /// Keep the rejection's record of every frame ([`FrameRecord::points`]).
    pub keep_points: bool,
    /// The index of load(0) in its dataset ([`FrameRecord::index`] is `first_index + i`).
    pub first_index: usize,
}

/// Runs the host tracker (configured by `cfg`, whose size the frames must have) over `n`
/// frames of `source`, with the back end in `backend` mode (`None`: off) starting from and
/// saving the map files `maps` (which need the back end), calling `progress(i + 1, n)` after
/// each.
pub fn track_frames(
    camera: PinholeCamera,
    cfg: TrackerConfig,
    n: usize,
    source: FrameSource<'_>,
    backend: Option<BackendChoice>,
    maps: &MapFiles,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Tracked> {
    track_with::<HOST_MAX_POINTS, HOST_KEYFRAMES, HOST_CANDIDATES>(
        camera, cfg, n, source, backend, maps, progress,
    )
}

/// The embedded tracker's buffers (the firmware's capacities), pixel storage on the heap.
pub type EmbeddedHostResources =
    TrackerResources<EMBEDDED_MAX_POINTS, EMBEDDED_KEYFRAMES, EMBEDDED_CANDIDATES, Vec<u8>>;

/// [`track_frames`] with the firmware's tracker (`slam_core::tracking::embedded`: its
/// capacities, `cfg` normally `embedded_config()`), frames copied in: the same arithmetic
/// as the firmware's in-place tracker on the same frames.
pub fn track_frames_embedded(
    camera: PinholeCamera,
    cfg: TrackerConfig,
    n: usize,
    source: FrameSource<'_>,
    backend: Option<BackendChoice>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Tracked> {
    if backend.is_some() {
        return Err(Error::data(format!(
            "{}: the embedded profile has no back end (the firmware runs the tracker alone); \
             use --backend off with --profile embedded",
            source.name
        )));
    }
    track_with::<EMBEDDED_MAX_POINTS, EMBEDDED_KEYFRAMES, EMBEDDED_CANDIDATES>(
        camera,
        cfg,
        n,
        source,
        None,
        &MapFiles::default(),
        progress,
    )
}

/// `make()` in a `Box`, made on a thread of its own whose stack holds it: without
/// optimisation `Box::new(make())` builds the value on the caller's stack first, and the host
/// tracker's resources (`N = 1000, K = 8`), the back end's scratch (597 KB) and its loop closer
/// (535 KB) overflowed a test thread's 2 MiB in a debug build.
pub(crate) fn boxed<T: Send + 'static>(
    make: impl FnOnce() -> T + Send + 'static,
) -> Result<Box<T>> {
    let stack = 4 * std::mem::size_of::<T>() + (1 << 20);
    std::thread::Builder::new()
        .stack_size(stack)
        .spawn(move || Box::new(make()))
        .map_err(|e| {
            Error::data(format!(
                "cannot start a thread of {stack} bytes of stack: {e}"
            ))
        })?
        .join()
        .map_err(|_| Error::data("the thread building the resources failed".to_string()))
}

/// [`track_frames`] with a tracker of capacities `N, K, C` that copies its frames in: its
/// resources (pixel storage on the heap), then the frame loop.
fn track_with<const N: usize, const K: usize, const C: usize>(
    camera: PinholeCamera,
    cfg: TrackerConfig,
    n: usize,
    source: FrameSource<'_>,
    backend_choice: Option<BackendChoice>,
    maps: &MapFiles,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Tracked> {
    let pixels = vec![0u8; tracker_pixel_bytes::<Copied>(cfg.width, cfg.height, &cfg.pyramid)];
    let mut resources: Box<TrackerResources<N, K, C, Vec<u8>>> =
        boxed(move || TrackerResources::with_pixels(pixels))?;
    let mut tracker: Tracker<'_, N, K, C, Copied> = Tracker::new(&mut resources, cfg, camera)
        .map_err(|e| Error::data(format!("{}: {e}", source.name)))?;
    let FrameSource {
        name: _,
        load,
        place,
        mask_prior,
        keep_points,
        first_index,
    } = source;
    let (w, h) = (tracker.config().width, tracker.config().height);
    let mut storage = backend_choice
        .map(|_| HostBackendStorage::<N>::new())
        .transpose()?;
    // The back end's worker thread (when asked for) lives in this scope, which outlasts the
    // run's back end.
    std::thread::scope(|scope| {
        let mut backend = match (storage.as_mut(), backend_choice) {
            (Some(s), Some(choice)) => Some(
                BackendRun::new(s, choice)
                    .map_err(|e| Error::data(format!("{}: back end: {e}", source.name)))?,
            ),
            _ => None,
        };
        if let (Some(b), Some(true)) = (backend.as_mut(), backend_choice.map(|c| c.worker_thread)) {
            b.start_worker(scope)?;
        }
        match (backend.as_mut(), &maps.load, &maps.save) {
            (Some(b), Some(path), _) => b.load_map(path, &mut tracker)?,
            (None, Some(path), _) | (None, None, Some(path)) => {
                return Err(Error::data(format!(
                    "{}: the map files need the back end, which is off",
                    path.display()
                )))
            }
            _ => {}
        }
        let mut clock = HostClock(Instant::now());
        let mut frames = Vec::with_capacity(n);
        let mut poses = Vec::new();
        let mut kfs = Vec::new();
        for i in 0..n {
            let f = load(i)?;
            let where_ = || place(i, f.stamp);
            let img = ImageView::packed(&f.gray, w, h)
                .map_err(|e| Error::data(format!("{}: {e}", where_())))?;
            let depth = match &f.depth {
                Some(d) => Some(
                    DepthView::new(d, w, h, w, f.depth_units_per_metre, None)
                        .map_err(|e| Error::data(format!("{}: {e}", where_())))?,
                ),
                None => None,
            };
            let mask = match &f.mask {
                Some(m) => Some(MaskPrior::new(m, w, h).ok_or_else(|| {
                    Error::data(format!(
                        "{}: the mask has {} pixels, expected {w}x{h}",
                        where_(),
                        m.len()
                    ))
                })?),
                None => None,
            };
            let frame = Frame::new(img, depth);
            let t0 = Instant::now();
            if let Some(b) = backend.as_mut() {
                // The previous keyframe's work ran while this frame was read.
                b.before_frame(&mut tracker)
                    .map_err(|e| Error::data(format!("{}: back end: {e}", where_())))?;
            }
            let mut out = match mask.as_ref().filter(|_| mask_prior) {
                Some(prior) => tracker.process_with_prior(&frame, prior, &mut clock),
                None => tracker.process(&frame, &mut clock),
            }
            .map_err(|e| Error::data(format!("{}: {e}", where_())))?;
            let mut seconds = t0.elapsed().as_secs_f64();
            if let Some(b) = backend.as_mut() {
                let t1 = Instant::now();
                b.frame(&mut tracker, &mut out, f.stamp)
                    .map_err(|e| Error::data(format!("{}: back end: {e}", where_())))?;
                seconds += t1.elapsed().as_secs_f64();
            }
            let rejection = f
                .mask
                .as_ref()
                .map(|m| RejectionTally::from_record(tracker.dynamic_record(), m, w));
            let points = if keep_points {
                tracker
                    .dynamic_record()
                    .iter()
                    .map(|p| {
                        (
                            *p,
                            f.mask.as_ref().map(|m| crate::rejection::on_mask(p, m, w)),
                        )
                    })
                    .collect()
            } else {
                Vec::new()
            };
            if let Some(p) = &out.world_from_camera {
                let pose = StampedPose {
                    stamp: f.stamp,
                    pose: isometry_from_pose(p),
                };
                if out.keyframe {
                    kfs.push(pose);
                }
                poses.push(pose);
            }
            frames.push(FrameRecord {
                index: first_index + i,
                stamp: f.stamp,
                output: out,
                seconds,
                rejection,
                points,
            });
            progress(i + 1, n);
        }
        let (mut tally, mut loops) = (None, Vec::new());
        if let Some(mut b) = backend {
            if let Some(path) = &maps.save {
                b.save_map(path)?;
            }
            let outcome = b.finish()?;
            poses = outcome.frames;
            kfs = outcome.keyframes;
            tally = Some(outcome.tally);
            loops = outcome.loops;
        }
        Ok(Tracked {
            frames,
            trajectory: Trajectory::from_poses(poses),
            keyframes: Trajectory::from_poses(kfs),
            backend: tally,
            loops,
        })
    })
}
