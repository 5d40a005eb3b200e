//! `slam sweep`: the tracker over many synthetic sequences, as a benchmark of how results hold
//! across seeds, frame sizes, feature caps and scenes.
//!
//! Each case is a preset of the renderer at one size, feature cap and seed, rendered in memory
//! (no files) and tracked with the host tracker exactly as `slam run` tracks a folder: the same
//! tracker configuration ([`crate::run::RunOptions::tracker_config`]), the same frame loop
//! ([`track_frames`]) and the back end the sweep is given. Per case it gives the ATE after
//! SE(3) alignment (Sim(3) when the tracker is monocular, as `slam run --mono` evaluates), the
//! largest position error of any frame with a pose, the frames lost, the frames whose pose is
//! more than [`WRONG_POSE_M`] from the truth, and the consecutive-pose jumps of `slam eval`. A
//! kidnapped case plays frames `0..=a` and then `b..`, and measures how many frames after the
//! cut the tracker needs to give a pose again.
//!
//! Per preset, size and feature cap, the summary gives the median, worst and spread of ATE over
//! the seeds, and checks the two goals of the reliability issue: no seed above three times the
//! median, and no frame with a pose farther than [`WRONG_POSE_M`] from the truth. The cells
//! ([`cells`]) are the synthetic-evaluation study's table: per preset, size and feature cap,
//! the mean, spread and range of the ATE over the seeds and the frames posed; [`cells_svg`]
//! draws their ATE against the feature cap, one line per preset and size.

use std::fmt::Write as _;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use slam_core::{PinholeCamera, TrackerConfig, TrackingState};

use crate::error::{Error, Result};
use crate::eval::{ate, increments, AteOptions, IncrementOptions, Stats};
use crate::image::to_gray;
use crate::run::{
    track_frames, BackendChoice, FrameRecord, FrameSource, HostFrame, MapFiles, HOST_MAX_POINTS,
};
use crate::synth::scene::Scene;
use crate::synth::{intrinsics, Scratch, Synthesizer};
use crate::trajectory::{StampedPose, Trajectory};

/// A pose farther than this from the truth (after the trajectory's alignment) is wrong, metres.
pub const WRONG_POSE_M: f64 = 0.10;

/// A frame-to-frame motion whose translation is off by more than this from the truth's is a
/// bad step, metres (the plausibility check judges steps).
pub const BAD_STEP_M: f64 = 0.05;

/// A frame-to-frame motion whose rotation is off by more than this is a bad step, degrees.
pub const BAD_STEP_DEG: f64 = 5.0;

/// A preset name ending in this is the preset's static twin: the same room and camera path
/// without its people and fans (as `slam synth --without-moving` renders it).
pub const STILL_SUFFIX: &str = ":still";

/// The camera a case is rendered with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraChoice {
    /// The scene's own `[camera]` (the presets': a 3.6 x 2.7 mm film and f = 2.953125 mm, so
    /// fx = 525 px at 640x480; other aspect ratios get non-square pixels).
    Scene,
    /// A film and a focal length: `fx = width * focal_mm / film_mm[0]`, `fy = height *
    /// focal_mm / film_mm[1]`, as the synthetic-evaluation study derives its intrinsics.
    Film {
        /// Focal length, millimetres.
        focal_mm: f64,
        /// Film (sensor) width and height, millimetres.
        film_mm: [f64; 2],
    },
}

/// The synthetic-evaluation study's camera: a 23.76 x 13.365 mm film (16:9) and f = 11.9 mm,
/// so fx = fy = 256.4 px at 512x288 and 128.2 px at 256x144.
pub const STUDY_CAMERA: CameraChoice = CameraChoice::Film {
    focal_mm: 11.9,
    film_mm: [23.76, 13.365],
};

impl CameraChoice {
    /// Sets the scene's focal length and film (nothing for [`CameraChoice::Scene`]).
    pub fn apply(&self, scene: &mut Scene) {
        if let CameraChoice::Film { focal_mm, film_mm } = *self {
            scene.file.camera.focal_mm = focal_mm;
            scene.file.camera.film_mm = film_mm;
        }
    }

    /// `scene`, or `f 11.9 mm, film 23.76 x 13.365 mm`, for tables.
    pub fn label(&self) -> String {
        match self {
            CameraChoice::Scene => "scene".to_string(),
            CameraChoice::Film { focal_mm, film_mm } => {
                format!("f {focal_mm} mm, film {} x {} mm", film_mm[0], film_mm[1])
            }
        }
    }
}

/// The scene of a sweep preset: `NAME` is the renderer's preset, `NAME:still`
/// ([`STILL_SUFFIX`]) its static twin; `camera` applied.
pub fn sweep_scene(preset: &str, camera: &CameraChoice) -> Result<Scene> {
    let (name, still) = match preset.strip_suffix(STILL_SUFFIX) {
        Some(base) => (base, true),
        None => (preset, false),
    };
    let mut scene = Scene::preset(name)?;
    if still {
        scene.file.people.clear();
        scene.file.fans.clear();
    }
    camera.apply(&mut scene);
    Ok(scene)
}

/// The warning for `preset` at `width x height` with `camera` when its pixels are not square
/// (the film's aspect ratio is not the image's), `None` when they are.
pub fn aspect_warning(
    preset: &str,
    camera: &CameraChoice,
    width: u32,
    height: u32,
) -> Result<Option<String>> {
    let scene = sweep_scene(preset, camera)?;
    let c = &scene.file.camera;
    let (_, warning) = intrinsics(width, height, c.focal_mm, c.film_mm, 1.0);
    Ok(warning.map(|w| format!("{preset} at {width}x{height}: {w}")))
}

/// One sequence of the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepCase {
    /// Renderer preset (or its static twin, `NAME:still`).
    pub preset: String,
    /// Seed.
    pub seed: u64,
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// Frames rendered.
    pub frames: usize,
    /// Kidnapping: play frames `0..=a`, then `b..frames`.
    pub kidnap: Option<(usize, usize)>,
    /// Keypoints per keyframe (the tracker's `extractor.max_features`), 1 to
    /// [`HOST_MAX_POINTS`].
    pub max_features: usize,
    /// The camera it is rendered with.
    pub camera: CameraChoice,
}

impl SweepCase {
    /// The rendered frame indices the case plays, in order.
    pub fn indices(&self) -> Vec<usize> {
        match self.kidnap {
            Some((a, b)) => (0..=a.min(self.frames.saturating_sub(1)))
                .chain(b..self.frames)
                .collect(),
            None => (0..self.frames).collect(),
        }
    }

    /// `preset seed S WxH, N features`, for messages.
    pub fn name(&self) -> String {
        format!(
            "{} seed {} {}x{}, {} features",
            self.preset, self.seed, self.width, self.height, self.max_features
        )
    }
}

/// How every case of a sweep is tracked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepSettings {
    /// The tracker's configuration; each case sets its size and feature cap. Monocular when
    /// `tracker.monocular.enabled` (build it with [`crate::run::RunOptions::tracker_config`],
    /// as `slam run --mono` does): the frames are then given no depth and the ATE is aligned
    /// in Sim(3).
    pub tracker: TrackerConfig,
    /// The back end (`None`: the tracker alone).
    pub backend: Option<BackendChoice>,
}

impl SweepSettings {
    /// Whether the cases are tracked monocularly.
    pub fn monocular(&self) -> bool {
        self.tracker.monocular.enabled
    }
}

/// One played frame of a case.
#[derive(Debug, Clone)]
pub struct SweepFrame {
    /// The rendered frame's index.
    pub index: usize,
    /// What the tracker said.
    pub record: FrameRecord,
    /// Position error after alignment, metres, when the frame has a pose.
    pub error_m: Option<f64>,
    /// Translation error of the motion since the previous frame with a pose, metres.
    pub step_error_m: Option<f64>,
    /// Rotation error of that motion, degrees.
    pub step_error_deg: Option<f64>,
}

impl SweepFrame {
    /// The motion into this frame is a bad step ([`BAD_STEP_M`], [`BAD_STEP_DEG`]).
    pub fn bad_step(&self) -> bool {
        self.step_error_m.is_some_and(|e| e > BAD_STEP_M)
            || self.step_error_deg.is_some_and(|e| e > BAD_STEP_DEG)
    }
}

/// Kidnapping: what happened after the cut.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recovery {
    /// Frames after the cut until the first with a pose (1: the first frame after the cut),
    /// `None` when no frame after the cut had a pose.
    pub frames_to_pose: Option<usize>,
    /// Frames after the cut with a pose farther than [`WRONG_POSE_M`] from the truth.
    pub wrong_after_cut: usize,
}

/// The result of one case.
#[derive(Debug, Clone)]
pub struct CaseResult {
    /// The case.
    pub case: SweepCase,
    /// Tracked monocularly (ATE in Sim(3)).
    pub monocular: bool,
    /// The scene has moving objects (people or fans).
    pub dynamic: bool,
    /// The rendered camera's focal lengths, pixels.
    pub focal_px: (f64, f64),
    /// Every played frame.
    pub frames: Vec<SweepFrame>,
    /// ATE statistics (metres), `None` with fewer than 3 poses or when the alignment failed
    /// (`not_evaluated` says why).
    pub ate: Option<Stats>,
    /// The Sim(3) alignment's scale (ground-truth metres per estimate unit), monocular only.
    pub scale: Option<f64>,
    /// Why there is no ATE.
    pub not_evaluated: Option<String>,
    /// Frames that ended Lost.
    pub lost: usize,
    /// Frames with a pose.
    pub posed: usize,
    /// The rendered index of the first frame with a pose (for a monocular case, where the
    /// two-view initialisation succeeded), `None` when no frame had one.
    pub first_pose: Option<usize>,
    /// Frames with a pose farther than [`WRONG_POSE_M`] from the truth.
    pub wrong: usize,
    /// Bad steps among the frames with a pose.
    pub bad_steps: usize,
    /// Frames whose pose the plausibility check refused.
    pub refused: usize,
    /// Consecutive-pose jumps (`slam eval`'s: above 10 cm or 10 degrees, after the Sim(3)
    /// scale when monocular).
    pub jumps: usize,
    /// Median time per frame, milliseconds.
    pub median_ms: f64,
    /// Kidnapping only.
    pub recovery: Option<Recovery>,
}

/// The ground truth of the played frames, as a trajectory.
fn ground_truth(synth: &Synthesizer, indices: &[usize]) -> Trajectory {
    Trajectory::from_poses(
        indices
            .iter()
            .map(|&i| StampedPose {
                stamp: synth.stamp(i),
                pose: synth.pose(i),
            })
            .collect(),
    )
}

/// Renders and tracks one case as `settings` say (its size and feature cap are the case's).
pub fn run_case(case: &SweepCase, settings: &SweepSettings) -> Result<CaseResult> {
    let name = case.name();
    check_case(case)?;
    let scene = sweep_scene(&case.preset, &case.camera)?;
    let synth = Synthesizer::new(scene, Some(case.width), Some(case.height), case.seed, None)?;
    let c = &synth.camera;
    let camera = PinholeCamera::new(c.fx as f32, c.fy as f32, c.cx as f32, c.cy as f32);
    let units = u16::try_from(c.depth_factor.round() as i64).map_err(|_| {
        Error::data(format!(
            "{name}: depth factor {} out of range",
            c.depth_factor
        ))
    })?;
    let (w, h) = (case.width as usize, case.height as usize);
    let mut cfg = settings.tracker;
    cfg.width = w;
    cfg.height = h;
    cfg.extractor.max_features = case.max_features;
    let monocular = cfg.monocular.enabled;
    let indices = case.indices();
    let mut scratch = Scratch::default();
    let mut load = |k: usize| -> Result<HostFrame> {
        let i = indices[k];
        let f = synth.frame(i, &mut scratch);
        Ok(HostFrame {
            stamp: synth.stamp(i),
            gray: to_gray(&f.rgb, 3),
            // A monocular tracker ignores depth; it is not given any, as for a KITTI folder.
            depth: (!monocular).then_some(f.depth),
            depth_units_per_metre: units,
            mask: Some(f.mask),
        })
    };
    let place = |k: usize, stamp: f64| format!("{name} frame {} (t = {stamp:.6})", indices[k]);
    let source = FrameSource {
        name: &name,
        load: &mut load,
        place: &place,
        mask_prior: false,
        keep_points: false,
        first_index: 0,
    };
    let tracked = track_frames(
        camera,
        cfg,
        indices.len(),
        source,
        settings.backend,
        &MapFiles::default(),
        &mut |_, _| {},
    )?;
    let gt = ground_truth(&synth, &indices);
    let mut r = evaluate_case(
        case,
        &indices,
        tracked.frames,
        &tracked.trajectory,
        &gt,
        monocular,
    )?;
    r.dynamic = synth.world.has_dynamic();
    r.focal_px = (synth.camera.fx, synth.camera.fy);
    Ok(r)
}

/// Refuses a case the host tracker cannot run: a feature cap of 0 or above its capacity.
fn check_case(case: &SweepCase) -> Result<()> {
    if case.max_features == 0 || case.max_features > HOST_MAX_POINTS {
        return Err(Error::data(format!(
            "{}: --max-features {} is out of range: the host tracker holds 1 to {HOST_MAX_POINTS} \
             points per keyframe (HOST_MAX_POINTS)",
            case.name(),
            case.max_features
        )));
    }
    Ok(())
}

/// The figures of a tracked case against its ground truth; `monocular` aligns in Sim(3) (and
/// scales the steps by the alignment's scale before judging them).
fn evaluate_case(
    case: &SweepCase,
    indices: &[usize],
    records: Vec<FrameRecord>,
    est: &Trajectory,
    gt: &Trajectory,
    monocular: bool,
) -> Result<CaseResult> {
    let mut error_at: Vec<Option<f64>> = vec![None; records.len()];
    let mut step_at: Vec<Option<(f64, f64)>> = vec![None; records.len()];
    let (mut ate_stats, mut scale, mut jumps, mut not_evaluated) = (None, None, 0, None);
    if est.len() < 3 {
        not_evaluated = Some(format!(
            "{} pose{} of {} frames, 3 are needed",
            est.len(),
            if est.len() == 1 { "" } else { "s" },
            records.len()
        ));
    } else {
        let options = AteOptions {
            with_scale: monocular,
            ..AteOptions::default()
        };
        // A monocular estimate can be degenerate (every pose at one point): no ATE then, not
        // a failed sweep.
        match ate(gt, est, &options) {
            Err(e) => not_evaluated = Some(format!("not evaluated: {e}")),
            Ok(a) => {
                // Stamps are unique and shared by the estimate and the truth.
                for p in &a.pairs {
                    if let Some(k) = records.iter().position(|r| r.stamp == p.est_stamp) {
                        error_at[k] = Some(p.error);
                    }
                }
                let inc_options = IncrementOptions {
                    scale: a.alignment.scale,
                    ..IncrementOptions::default()
                };
                let inc = increments(Some(gt), est, &inc_options)?;
                for row in &inc.rows {
                    let (Some(t), Some(r)) = (row.trans_err, row.rot_err) else {
                        continue;
                    };
                    if let Some(k) = records.iter().position(|f| f.stamp == row.stamps.1) {
                        step_at[k] = Some((t, r.to_degrees()));
                    }
                }
                ate_stats = Some(a.stats);
                scale = monocular.then_some(a.alignment.scale);
                jumps = inc.jumps;
            }
        }
    }
    let frames: Vec<SweepFrame> = records
        .into_iter()
        .enumerate()
        .map(|(k, record)| SweepFrame {
            index: indices[k],
            record,
            error_m: error_at[k],
            step_error_m: step_at[k].map(|s| s.0),
            step_error_deg: step_at[k].map(|s| s.1),
        })
        .collect();
    let has_pose = |f: &SweepFrame| f.record.output.world_from_camera.is_some();
    let wrong_pose = |f: &SweepFrame| f.error_m.is_some_and(|e| e > WRONG_POSE_M);
    let recovery = case.kidnap.map(|(a, _)| {
        let after: Vec<&SweepFrame> = frames.iter().filter(|f| f.index > a).collect();
        Recovery {
            frames_to_pose: after.iter().position(|f| has_pose(f)).map(|p| p + 1),
            wrong_after_cut: after.iter().filter(|f| wrong_pose(f)).count(),
        }
    });
    let mut ms: Vec<f64> = frames.iter().map(|f| f.record.seconds * 1e3).collect();
    ms.sort_by(f64::total_cmp);
    Ok(CaseResult {
        case: case.clone(),
        monocular,
        dynamic: false,
        focal_px: (f64::NAN, f64::NAN),
        ate: ate_stats,
        scale,
        not_evaluated,
        lost: frames
            .iter()
            .filter(|f| f.record.output.state == TrackingState::Lost)
            .count(),
        posed: frames.iter().filter(|f| has_pose(f)).count(),
        first_pose: frames.iter().find(|f| has_pose(f)).map(|f| f.index),
        wrong: frames.iter().filter(|f| wrong_pose(f)).count(),
        bad_steps: frames.iter().filter(|f| f.bad_step()).count(),
        refused: frames
            .iter()
            .filter(|f| f.record.output.check.failed.is_some() && !has_pose(f))
            .count(),
        jumps,
        median_ms: ms.get(ms.len() / 2).copied().unwrap_or(0.0),
        recovery,
        frames,
    })
}

/// Runs every case on `jobs` threads (cases in parallel, each single-threaded), calling
/// `done(result)` as each finishes; results come back in the order of `cases`. Every case is
/// checked first (a feature cap above [`HOST_MAX_POINTS`] fails before anything runs); a case
/// that fails later (or panics) gives its error in its place, and the others still run.
pub fn run_sweep(
    cases: &[SweepCase],
    settings: &SweepSettings,
    jobs: usize,
    done: &(dyn Fn(&CaseResult) + Sync),
) -> Result<Vec<Result<CaseResult>>> {
    for case in cases {
        check_case(case)?;
    }
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<CaseResult>>>> =
        Mutex::new((0..cases.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, cases.len().max(1)) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(case) = cases.get(i) else { break };
                let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    run_case(case, settings)
                }))
                .unwrap_or_else(|_| Err(Error::data(format!("{}: panicked", case.name()))));
                if let Ok(r) = &r {
                    done(r);
                }
                if let Ok(mut all) = results.lock() {
                    all[i] = Some(r);
                }
            });
        }
    });
    let all = results
        .into_inner()
        .map_err(|_| Error::data("a sweep thread panicked"))?;
    Ok(all
        .into_iter()
        .zip(cases)
        .map(|(r, c)| r.unwrap_or_else(|| Err(Error::data(format!("{}: not run", c.name())))))
        .collect())
}

/// The summary of one preset at one size and feature cap over its seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupSummary {
    /// Preset.
    pub preset: String,
    /// Frame size.
    pub size: (u32, u32),
    /// Keypoints per keyframe.
    pub max_features: usize,
    /// Seeds run.
    pub seeds: usize,
    /// ATE RMSE per seed, metres (seeds without an ATE are left out).
    pub ate: Vec<f64>,
    /// Median of `ate`.
    pub median: f64,
    /// Worst of `ate`.
    pub worst: f64,
    /// Interquartile range of `ate` (spread).
    pub iqr: f64,
    /// Seeds with an ATE above three times the median (or without an ATE).
    pub outliers: usize,
    /// Frames lost, over all seeds.
    pub lost: usize,
    /// Frames with a pose, over all seeds.
    pub posed: usize,
    /// Frames played, over all seeds.
    pub frames: usize,
    /// Frames with a pose farther than [`WRONG_POSE_M`] from the truth, over all seeds.
    pub wrong: usize,
    /// The largest position error of any frame with a pose, metres.
    pub max_error: f64,
    /// Pose jumps, over all seeds.
    pub jumps: usize,
    /// Poses refused by the plausibility check, over all seeds.
    pub refused: usize,
    /// Median over seeds of the median time per frame, milliseconds.
    pub median_ms: f64,
    /// Kidnapped cases that gave a pose within 10 frames of the cut with no wrong pose
    /// between, and the kidnapped cases run.
    pub recovered: (usize, usize),
}

/// Linear-interpolation quantile of sorted values (numpy's default).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let x = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (x.floor() as usize, x.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (x - lo as f64)
}

/// The key of a case's group: preset, size and feature cap.
type GroupKey = (String, (u32, u32), usize);

fn group_key(r: &CaseResult) -> GroupKey {
    (
        r.case.preset.clone(),
        (r.case.width, r.case.height),
        r.case.max_features,
    )
}

/// The groups of `results` by preset, size and feature cap, in the order they first appear.
fn groups(results: &[CaseResult]) -> Vec<(GroupKey, Vec<&CaseResult>)> {
    let mut out: Vec<(GroupKey, Vec<&CaseResult>)> = Vec::new();
    for r in results {
        let k = group_key(r);
        match out.iter_mut().find(|(g, _)| *g == k) {
            Some((_, v)) => v.push(r),
            None => out.push((k, vec![r])),
        }
    }
    out
}

/// Groups `results` by preset, size and feature cap, in the order they first appear.
pub fn summarise(results: &[CaseResult]) -> Vec<GroupSummary> {
    groups(results)
        .into_iter()
        .map(|((preset, size, max_features), group)| {
            let mut ate: Vec<f64> = group.iter().filter_map(|r| r.ate.map(|a| a.rmse)).collect();
            ate.sort_by(f64::total_cmp);
            let median = quantile(&ate, 0.5);
            let mut ms: Vec<f64> = group.iter().map(|r| r.median_ms).collect();
            ms.sort_by(f64::total_cmp);
            let kidnapped: Vec<&&CaseResult> =
                group.iter().filter(|r| r.recovery.is_some()).collect();
            let recovered = kidnapped
                .iter()
                .filter(|r| {
                    r.recovery.is_some_and(|k| {
                        k.frames_to_pose.is_some_and(|n| n <= 10) && k.wrong_after_cut == 0
                    })
                })
                .count();
            GroupSummary {
                seeds: group.len(),
                median,
                worst: ate.last().copied().unwrap_or(f64::NAN),
                iqr: quantile(&ate, 0.75) - quantile(&ate, 0.25),
                outliers: group
                    .iter()
                    .filter(|r| {
                        r.ate
                            .is_none_or(|a| a.rmse > 3.0 * median || a.rmse.is_nan())
                    })
                    .count(),
                lost: group.iter().map(|r| r.lost).sum(),
                posed: group.iter().map(|r| r.posed).sum(),
                frames: group.iter().map(|r| r.frames.len()).sum(),
                wrong: group.iter().map(|r| r.wrong).sum(),
                max_error: group
                    .iter()
                    .filter_map(|r| r.ate.map(|a| a.max))
                    .fold(0.0, f64::max),
                jumps: group.iter().map(|r| r.jumps).sum(),
                refused: group.iter().map(|r| r.refused).sum(),
                median_ms: quantile(&ms, 0.5),
                recovered: (recovered, kidnapped.len()),
                ate,
                preset,
                size,
                max_features,
            }
        })
        .collect()
}

/// `1.23 cm` from metres, `-` for NaN (no seed of the group has an ATE).
fn cm(m: f64) -> String {
    if m.is_nan() {
        "-".to_string()
    } else {
        format!("{:.2} cm", m * 100.0)
    }
}

/// The summary as a Markdown table (ATE in centimetres; `-` where no seed has one; frames lost
/// of the frames played).
pub fn summary_markdown(groups: &[GroupSummary]) -> String {
    let mut s = String::from(
        "| preset | size | features | seeds | ATE median | worst | IQR | seeds > 3x median | frames lost | \
         poses > 10 cm | max error | jumps | refused | ms/frame | kidnap recovered |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for g in groups {
        let kid = if g.recovered.1 == 0 {
            "-".to_string()
        } else {
            format!("{}/{}", g.recovered.0, g.recovered.1)
        };
        let _ = writeln!(
            s,
            "| {} | {}x{} | {} | {} | {} | {} | {} | {} | {} of {} | {} | {} | {} | {} | {:.2} | {} |",
            g.preset,
            g.size.0,
            g.size.1,
            g.max_features,
            g.seeds,
            cm(g.median),
            cm(g.worst),
            cm(g.iqr),
            g.outliers,
            g.lost,
            g.frames,
            g.wrong,
            if g.ate.is_empty() { "-".to_string() } else { format!("{:.1} cm", g.max_error * 100.0) },
            g.jumps,
            g.refused,
            g.median_ms,
            kid
        );
    }
    s
}

/// One CSV row per case (empty fields: no value; `alignment` is `se3` or `sim3`, `scale` the
/// Sim(3) scale of a monocular case, `first_pose` the first frame with a pose).
pub fn cases_csv(results: &[CaseResult]) -> String {
    let mut s = String::from(
        "preset,width,height,seed,frames,posed,lost,ate_rmse_m,ate_max_m,wrong,bad_steps,refused,jumps,median_ms,frames_to_pose,wrong_after_cut,max_features,fx,fy,dynamic,alignment,scale,first_pose\n",
    );
    for r in results {
        let c = &r.case;
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{:.3},{},{},{},{:.4},{:.4},{},{},{},{}",
            c.preset,
            c.width,
            c.height,
            c.seed,
            r.frames.len(),
            r.posed,
            r.lost,
            opt(r.ate.map(|a| a.rmse)),
            opt(r.ate.map(|a| a.max)),
            r.wrong,
            r.bad_steps,
            r.refused,
            r.jumps,
            r.median_ms,
            r.recovery
                .and_then(|k| k.frames_to_pose)
                .map_or(String::new(), |n| n.to_string()),
            r.recovery
                .map_or(String::new(), |k| k.wrong_after_cut.to_string()),
            c.max_features,
            r.focal_px.0,
            r.focal_px.1,
            u8::from(r.dynamic),
            alignment(r.monocular),
            opt(r.scale),
            r.first_pose.map_or(String::new(), |i| i.to_string()),
        );
    }
    s
}

/// One CSV row per played frame of every case: the state, the errors against the truth, what
/// the plausibility check measured (to choose its rules from), the case's feature cap, and
/// for a monocular frame without a map yet, what its initialisation waits for.
pub fn frames_csv(results: &[CaseResult]) -> String {
    let mut s = String::from(
        "preset,width,height,seed,frame,state,keyframe,error_m,step_error_m,step_error_deg,to_track,tracked,after_orientation,after_gate,pnp_inliers,step_m,step_deg,deviation_m,deviation_deg,inlier_ratio,rms_px,depth_points,depth_agreement,failed,max_features,initialisation\n",
    );
    for r in results {
        let c = &r.case;
        for f in &r.frames {
            let o = &f.record.output;
            let k = &o.check;
            let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.5}"));
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.5},{:.4},{:.5},{:.4},{:.4},{:.3},{},{:.4},{},{},{}",
                c.preset,
                c.width,
                c.height,
                c.seed,
                f.index,
                o.state.name(),
                u8::from(o.keyframe),
                opt(f.error_m),
                opt(f.step_error_m),
                opt(f.step_error_deg),
                o.counts.to_track,
                o.counts.tracked,
                o.counts.after_orientation,
                o.counts.after_homography,
                o.counts.pnp_inliers,
                k.step_m,
                k.step_deg,
                k.deviation_m,
                k.deviation_deg,
                k.inlier_ratio,
                k.rms_px,
                k.depth_points,
                k.depth_agreement,
                k.failed.map_or("", |f| f.name()),
                c.max_features,
                o.initialisation.map_or("", |w| w.name()),
            );
        }
    }
    s
}

/// `sim3` for a monocular case, else `se3`.
fn alignment(monocular: bool) -> &'static str {
    if monocular {
        "sim3"
    } else {
        "se3"
    }
}

/// One cell of the synthetic-evaluation study's table: a preset at one size and feature cap,
/// over its seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// Preset.
    pub preset: String,
    /// The scene has moving objects.
    pub dynamic: bool,
    /// Frame size.
    pub size: (u32, u32),
    /// The camera's horizontal focal length, pixels.
    pub fx: f64,
    /// Keypoints per keyframe.
    pub max_features: usize,
    /// Tracked monocularly (ATE in Sim(3)).
    pub monocular: bool,
    /// Seeds run.
    pub seeds: usize,
    /// ATE RMSE of each seed that has one, metres, in the order of the cases.
    pub ate: Vec<f64>,
    /// Mean, population standard deviation, smallest and largest of `ate`; `None` when no
    /// seed has an ATE.
    pub ate_stats: Option<Stats>,
    /// Frames with a pose, over all seeds.
    pub posed: usize,
    /// Frames played, over all seeds.
    pub frames: usize,
    /// Frames lost, over all seeds.
    pub lost: usize,
    /// Seeds that gave no pose at all (a monocular case that never initialised).
    pub never_posed: usize,
    /// Median over the seeds with a pose of the first frame with one.
    pub first_pose: Option<f64>,
    /// Median over seeds of the median time per frame, milliseconds.
    pub median_ms: f64,
}

/// The cells of `results`: one per preset, size and feature cap, in the order they first
/// appear.
pub fn cells(results: &[CaseResult]) -> Vec<Cell> {
    groups(results)
        .into_iter()
        .map(|((preset, size, max_features), group)| {
            let ate: Vec<f64> = group.iter().filter_map(|r| r.ate.map(|a| a.rmse)).collect();
            let mut first: Vec<f64> = group
                .iter()
                .filter_map(|r| r.first_pose.map(|i| i as f64))
                .collect();
            first.sort_by(f64::total_cmp);
            let mut ms: Vec<f64> = group.iter().map(|r| r.median_ms).collect();
            ms.sort_by(f64::total_cmp);
            Cell {
                dynamic: group.iter().any(|r| r.dynamic),
                fx: group[0].focal_px.0,
                monocular: group.iter().any(|r| r.monocular),
                seeds: group.len(),
                ate_stats: Stats::of(&ate),
                ate,
                posed: group.iter().map(|r| r.posed).sum(),
                frames: group.iter().map(|r| r.frames.len()).sum(),
                lost: group.iter().map(|r| r.lost).sum(),
                never_posed: group.iter().filter(|r| r.posed == 0).count(),
                first_pose: (!first.is_empty()).then(|| quantile(&first, 0.5)),
                median_ms: quantile(&ms, 0.5),
                preset,
                size,
                max_features,
            }
        })
        .collect()
}

/// `static` or `dynamic`.
fn scene_kind(dynamic: bool) -> &'static str {
    if dynamic {
        "dynamic"
    } else {
        "static"
    }
}

/// The cells as CSV, one row each: ATE in metres (empty when no seed of the cell has one; the
/// standard deviation empty with fewer than 2 seeds with an ATE),
/// `seeds_with_ate` of `seeds`, `posed` of `frames` over all seeds, `first_pose` the median
/// first frame with a pose.
pub fn cells_csv(cells: &[Cell]) -> String {
    let mut s = String::from(
        "preset,scene,width,height,fx,max_features,alignment,seeds,seeds_with_ate,ate_mean_m,ate_std_m,ate_min_m,ate_max_m,posed,frames,lost,never_posed,first_pose,median_ms\n",
    );
    for c in cells {
        let stat = |f: fn(&Stats) -> f64| {
            c.ate_stats
                .as_ref()
                .map_or(String::new(), |a| format!("{:.6}", f(a)))
        };
        let _ = writeln!(
            s,
            "{},{},{},{},{:.4},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.3}",
            c.preset,
            scene_kind(c.dynamic),
            c.size.0,
            c.size.1,
            c.fx,
            c.max_features,
            alignment(c.monocular),
            c.seeds,
            c.ate.len(),
            stat(|a| a.mean),
            if c.ate.len() >= 2 {
                stat(|a| a.std)
            } else {
                String::new()
            },
            stat(|a| a.min),
            stat(|a| a.max),
            c.posed,
            c.frames,
            c.lost,
            c.never_posed,
            c.first_pose.map_or(String::new(), |f| format!("{f}")),
            c.median_ms,
        );
    }
    s
}

/// The cells as a Markdown table (ATE in centimetres; `-` where no seed of the cell has an
/// ATE, and for the std of fewer than 2), followed, when the cells hold exactly one static and one dynamic preset, by what the
/// dynamic scene costs per size ([`dynamic_cost_markdown`]).
pub fn cells_markdown(cells: &[Cell]) -> String {
    let mut s = String::from(
        "| preset | scene | size | fx | features | ATE | seeds with ATE | ATE mean | std | min | max | frames posed | never posed | first pose | ms/frame |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for c in cells {
        let stat =
            |f: fn(&Stats) -> f64| c.ate_stats.as_ref().map_or("-".to_string(), |a| cm(f(a)));
        // The spread of one seed is not a spread.
        let std = if c.ate.len() >= 2 {
            cm(c.ate_stats.map_or(f64::NAN, |a| a.std))
        } else {
            "-".to_string()
        };
        let _ = writeln!(
            s,
            "| {} | {} | {}x{} | {:.1} | {} | {} | {} of {} | {} | {} | {} | {} | {} of {} | {} | {} | {:.2} |",
            c.preset,
            scene_kind(c.dynamic),
            c.size.0,
            c.size.1,
            c.fx,
            c.max_features,
            if c.monocular { "Sim(3)" } else { "SE(3)" },
            c.ate.len(),
            c.seeds,
            stat(|a| a.mean),
            std,
            stat(|a| a.min),
            stat(|a| a.max),
            c.posed,
            c.frames,
            c.never_posed,
            c.first_pose.map_or("-".to_string(), |f| format!("{f}")),
            c.median_ms,
        );
    }
    s.push_str(&dynamic_cost_markdown(cells));
    s
}

/// What the dynamic scene costs, per size: when `cells` hold exactly one static and one dynamic
/// preset, a table of the dynamic preset's ATE mean over the static's, per feature cap, and
/// over all the caps where both have one (the ratio of the sums of their means); empty
/// otherwise.
pub fn dynamic_cost_markdown(cells: &[Cell]) -> String {
    let mut presets: Vec<(&str, bool)> = Vec::new();
    for c in cells {
        if !presets.iter().any(|p| p.0 == c.preset) {
            presets.push((&c.preset, c.dynamic));
        }
    }
    let of_kind = |dynamic: bool| -> Vec<&str> {
        presets
            .iter()
            .filter(|p| p.1 == dynamic)
            .map(|p| p.0)
            .collect()
    };
    let (statics, dynamics) = (of_kind(false), of_kind(true));
    let ([st], [dy]) = (statics.as_slice(), dynamics.as_slice()) else {
        return String::new();
    };
    let mean_of = |preset: &str, size: (u32, u32), cap: usize| {
        cells
            .iter()
            .find(|c| c.preset == preset && c.size == size && c.max_features == cap)
            .and_then(|c| c.ate_stats.map(|a| a.mean))
    };
    let mut sizes: Vec<(u32, u32)> = Vec::new();
    let mut caps: Vec<usize> = Vec::new();
    for c in cells {
        if !sizes.contains(&c.size) {
            sizes.push(c.size);
        }
        if !caps.contains(&c.max_features) {
            caps.push(c.max_features);
        }
    }
    let mut s = format!(
        "\nThe dynamic scene's cost: ATE mean of {} over {}'s, per size and feature cap (`all`: \
         the sum of the means over the caps where both have one).\n\n| size |",
        dy, st
    );
    for cap in &caps {
        let _ = write!(s, " {cap} |");
    }
    s.push_str(" all |\n|---|");
    for _ in 0..=caps.len() {
        s.push_str("---|");
    }
    s.push('\n');
    let ratio = |d: f64, t: f64| format!("{:+.0}%", (d / t - 1.0) * 100.0);
    for &size in &sizes {
        let _ = write!(s, "| {}x{} |", size.0, size.1);
        let (mut sum_d, mut sum_s) = (0.0, 0.0);
        for &cap in &caps {
            match (mean_of(dy, size, cap), mean_of(st, size, cap)) {
                (Some(d), Some(t)) if t > 0.0 => {
                    sum_d += d;
                    sum_s += t;
                    let _ = write!(s, " {} |", ratio(d, t));
                }
                _ => s.push_str(" - |"),
            }
        }
        if sum_s > 0.0 {
            let _ = writeln!(s, " {} |", ratio(sum_d, sum_s));
        } else {
            s.push_str(" - |\n");
        }
    }
    s
}

/// The plot of the cells' ATE mean against the feature cap (centimetres), one line per preset
/// and size: one colour per size (and per preset of the same kind), solid for a static scene,
/// dashed for a dynamic one, a bar from the smallest to the largest seed's ATE; a cell without
/// an ATE leaves a gap.
pub fn cells_svg(cells: &[Cell]) -> Result<(String, crate::export::ChartView)> {
    use crate::export::plot::{line_chart_svg, ChartLine, ChartPoint, PALETTE};
    let mut keys: Vec<(&str, (u32, u32))> = Vec::new();
    let mut sizes: Vec<(u32, u32)> = Vec::new();
    for c in cells {
        if !keys.contains(&(c.preset.as_str(), c.size)) {
            keys.push((&c.preset, c.size));
        }
        if !sizes.contains(&c.size) {
            sizes.push(c.size);
        }
    }
    // The presets of each kind, in order: the n-th of a kind takes the n-th block of colours.
    let mut of_kind: Vec<(&str, bool)> = Vec::new();
    for c in cells {
        if !of_kind.iter().any(|p| p.0 == c.preset) {
            of_kind.push((&c.preset, c.dynamic));
        }
    }
    let rank = |preset: &str, dynamic: bool| {
        of_kind
            .iter()
            .filter(|p| p.1 == dynamic)
            .position(|p| p.0 == preset)
            .unwrap_or(0)
    };
    let lines: Vec<ChartLine> = keys
        .iter()
        .map(|&(preset, size)| {
            let mut row: Vec<&Cell> = cells
                .iter()
                .filter(|c| c.preset == preset && c.size == size)
                .collect();
            row.sort_by_key(|c| c.max_features);
            let dynamic = row.iter().any(|c| c.dynamic);
            let colour_index = sizes.iter().position(|&s| s == size).unwrap_or(0)
                + rank(preset, dynamic) * sizes.len();
            ChartLine {
                label: format!("{preset} ({}) {}x{}", scene_kind(dynamic), size.0, size.1),
                colour: PALETTE[colour_index % PALETTE.len()],
                dashed: dynamic,
                points: row
                    .iter()
                    .map(|c| ChartPoint {
                        x: c.max_features as f64,
                        y: c.ate_stats.map(|a| a.mean * 100.0),
                        range: c.ate_stats.map(|a| (a.min * 100.0, a.max * 100.0)),
                    })
                    .collect(),
            }
        })
        .collect();
    let alignment = if cells.iter().any(|c| c.monocular) {
        "Sim(3)"
    } else {
        "SE(3)"
    };
    line_chart_svg(
        &format!("ATE ({alignment}) against the feature cap: mean over seeds, bar from best to worst seed"),
        "keypoints per keyframe (feature cap)",
        "ATE rmse, mean over seeds [cm]",
        &lines,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kidnapped_indices_skip_the_cut() {
        let mut c = SweepCase {
            preset: "room-static".into(),
            seed: 1,
            width: 64,
            height: 48,
            frames: 10,
            kidnap: Some((3, 7)),
            max_features: 500,
            camera: CameraChoice::Scene,
        };
        assert_eq!(c.indices(), vec![0, 1, 2, 3, 7, 8, 9]);
        c.kidnap = None;
        assert_eq!(c.indices(), (0..10).collect::<Vec<_>>());
    }

    /// A record at `stamp`, with `pose` as the tracker's (world from camera) or lost.
    fn record(index: usize, stamp: f64, pose: Option<[f32; 3]>) -> FrameRecord {
        use slam_core::geometry::se3::Pose;
        use slam_core::tracking::{FrameOutput, PoseCheck, StageCounts, StageTimes};
        FrameRecord {
            index,
            stamp,
            output: FrameOutput {
                state: if pose.is_some() {
                    TrackingState::Tracking
                } else {
                    TrackingState::Lost
                },
                world_from_camera: pose.map(|t| {
                    Pose::new(nalgebra::Rotation3::identity(), nalgebra::Vector3::from(t))
                }),
                counts: StageCounts::default(),
                times: StageTimes::default(),
                keyframe: false,
                check: PoseCheck::default(),
                initialisation: None,
            },
            seconds: 0.001,
            rejection: None,
            points: Vec::new(),
        }
    }

    #[test]
    fn wrong_poses_losses_and_recovery_are_counted() {
        let case = SweepCase {
            preset: "room-static".into(),
            seed: 1,
            width: 64,
            height: 48,
            frames: 12,
            kidnap: Some((3, 6)),
            max_features: 500,
            camera: CameraChoice::Scene,
        };
        let indices = case.indices();
        assert_eq!(indices, vec![0, 1, 2, 3, 6, 7, 8, 9, 10, 11]);
        // The truth moves 10 cm per frame along x; the estimate follows it, but frame 6 (the
        // first after the cut) is lost and frame 9 is 40 cm off.
        let truth = |i: usize| [0.1 * i as f32, 0.0, 0.0];
        let records: Vec<FrameRecord> = indices
            .iter()
            .enumerate()
            .map(|(k, &i)| {
                let pose = match i {
                    6 => None,
                    9 => Some([0.1 * 9.0, 0.4, 0.0]),
                    _ => Some(truth(i)),
                };
                record(k, i as f64 / 30.0, pose)
            })
            .collect();
        let to_traj = |poses: Vec<(f64, [f32; 3])>| {
            Trajectory::from_poses(
                poses
                    .into_iter()
                    .map(|(stamp, t)| StampedPose {
                        stamp,
                        pose: crate::pose::isometry_from_pose(
                            &slam_core::geometry::se3::Pose::new(
                                nalgebra::Rotation3::identity(),
                                nalgebra::Vector3::from(t),
                            ),
                        ),
                    })
                    .collect(),
            )
        };
        let est = to_traj(
            records
                .iter()
                .filter_map(|r| {
                    r.output
                        .world_from_camera
                        .map(|p| (r.stamp, [p.translation.x, p.translation.y, p.translation.z]))
                })
                .collect(),
        );
        let gt = to_traj(
            indices
                .iter()
                .map(|&i| (i as f64 / 30.0, truth(i)))
                .collect(),
        );
        let r = evaluate_case(&case, &indices, records, &est, &gt, false).unwrap();
        assert_eq!((r.posed, r.lost), (9, 1));
        assert_eq!(r.wrong, 1, "only frame 9 is off by more than 10 cm");
        assert!(r.frames.iter().any(|f| f.index == 9 && f.bad_step()));
        assert_eq!(
            r.recovery,
            Some(Recovery {
                frames_to_pose: Some(2),
                wrong_after_cut: 1
            })
        );
        let g = &summarise(std::slice::from_ref(&r))[0];
        assert_eq!((g.seeds, g.wrong, g.lost, g.recovered), (1, 1, 1, (0, 1)));
    }

    /// A trajectory of positions (identity rotations).
    fn positions(poses: &[(f64, [f32; 3])]) -> Trajectory {
        Trajectory::from_poses(
            poses
                .iter()
                .map(|&(stamp, t)| StampedPose {
                    stamp,
                    pose: crate::pose::isometry_from_pose(&slam_core::geometry::se3::Pose::new(
                        nalgebra::Rotation3::identity(),
                        nalgebra::Vector3::from(t),
                    )),
                })
                .collect(),
        )
    }

    /// A case of 12 frames along a curve, tracked as `pose(i)` says (None: no pose), evaluated
    /// monocularly or not.
    fn case_with(
        preset: &str,
        seed: u64,
        cap: usize,
        monocular: bool,
        pose: impl Fn(usize) -> Option<[f32; 3]>,
    ) -> CaseResult {
        let case = SweepCase {
            preset: preset.into(),
            seed,
            width: 64,
            height: 48,
            frames: 12,
            kidnap: None,
            max_features: cap,
            camera: CameraChoice::Scene,
        };
        let indices = case.indices();
        let truth = |i: usize| [0.1 * i as f32, 0.02 * (i * i) as f32, 0.0];
        let records: Vec<FrameRecord> = indices
            .iter()
            .map(|&i| record(i, i as f64 / 30.0, pose(i)))
            .collect();
        let est = positions(
            &records
                .iter()
                .filter_map(|r| {
                    let p = r.output.world_from_camera?;
                    Some((r.stamp, [p.translation.x, p.translation.y, p.translation.z]))
                })
                .collect::<Vec<_>>(),
        );
        let gt = positions(
            &indices
                .iter()
                .map(|&i| (i as f64 / 30.0, truth(i)))
                .collect::<Vec<_>>(),
        );
        let mut r = evaluate_case(&case, &indices, records, &est, &gt, monocular).unwrap();
        r.dynamic = preset.contains("dynamic");
        r.focal_px = (100.0, 100.0);
        r
    }

    #[test]
    fn monocular_cases_are_aligned_in_sim3() {
        // The estimate is the truth at half its scale, as a monocular map may be.
        let half = |i: usize| Some([0.05 * i as f32, 0.01 * (i * i) as f32, 0.0]);
        let mono = case_with("room-static", 1, 500, true, half);
        let a = mono.ate.expect("an ATE");
        assert!(a.rmse < 1e-5, "Sim(3) removes the scale: {}", a.rmse);
        let scale = mono.scale.expect("a monocular case has a scale");
        assert!((scale - 2.0).abs() < 1e-4, "scale {scale}");
        assert_eq!(mono.bad_steps, 0, "steps are judged after the scale");
        // The same estimate judged as RGB-D: SE(3) keeps the scale error.
        let rgbd = case_with("room-static", 1, 500, false, half);
        assert!(rgbd.ate.expect("an ATE").rmse > 0.1);
        assert_eq!(rgbd.scale, None);
        assert!(cases_csv(&[mono])
            .lines()
            .nth(1)
            .unwrap()
            .contains(",sim3,2.0000"));
    }

    #[test]
    fn cells_give_mean_spread_and_missing_ates() {
        // Seed 1 is exact; seed 2 is off by 3 cm along z; seed 3 never gets a pose.
        let exact = |i: usize| Some([0.1 * i as f32, 0.02 * (i * i) as f32, 0.0]);
        let off = |i: usize| Some([0.1 * i as f32, 0.02 * (i * i) as f32, 0.03 * (i % 2) as f32]);
        let results = vec![
            case_with("room-static", 1, 100, false, exact),
            case_with("room-static", 2, 100, false, off),
            case_with("room-static", 3, 100, false, |_| None),
            case_with("room-static", 1, 300, false, |_| None),
            case_with("room-dynamic", 1, 100, false, off),
            case_with("room-dynamic", 1, 300, false, exact),
        ];
        let cells = cells(&results);
        let keys: Vec<(&str, usize)> = cells
            .iter()
            .map(|c| (c.preset.as_str(), c.max_features))
            .collect();
        assert_eq!(
            keys,
            [
                ("room-static", 100),
                ("room-static", 300),
                ("room-dynamic", 100),
                ("room-dynamic", 300)
            ]
        );
        let c = &cells[0];
        assert_eq!((c.seeds, c.ate.len(), c.never_posed), (3, 2, 1));
        assert_eq!((c.posed, c.frames), (24, 36));
        let a = c.ate_stats.unwrap();
        let seed2 = results[1].ate.unwrap().rmse;
        assert!((a.mean - seed2 / 2.0).abs() < 1e-9);
        assert!(
            (a.std - seed2 / 2.0).abs() < 1e-9,
            "population std of [0, e]"
        );
        assert!(a.min < 1e-9 && (a.max - seed2).abs() < 1e-12);
        assert_eq!(cells[1].ate_stats, None);
        assert_eq!(cells[1].never_posed, 1);

        let csv = cells_csv(&cells);
        let rows: Vec<&str> = csv.lines().collect();
        assert_eq!(rows.len(), 5);
        assert!(rows[0].starts_with("preset,scene,width,height,fx,max_features,alignment,seeds,seeds_with_ate,ate_mean_m,ate_std_m,ate_min_m,ate_max_m,posed,frames"));
        assert!(
            rows[2].starts_with("room-static,static,64,48,100.0000,300,se3,1,0,,,,,0,12,"),
            "{}",
            rows[2]
        );
        assert!(
            rows[3].starts_with("room-dynamic,dynamic,64,48,100.0000,100,se3,1,1,"),
            "{}",
            rows[3]
        );
        let md = cells_markdown(&cells);
        let table: Vec<&str> = md.lines().filter(|l| l.starts_with("| room-")).collect();
        assert_eq!(table.len(), 4);
        assert!(
            table[1].contains("| 0 of 1 | - | - | - | - | 0 of 12 | 1 |"),
            "{}",
            table[1]
        );
        // One static and one dynamic preset: the dynamic scene's cost per cap.
        assert!(md.contains("| size | 100 | 300 | all |"), "{md}");
        let cost = md.lines().find(|l| l.starts_with("| 64x48 |")).unwrap();
        // 100: dynamic (off) over static (mean of exact and off) = +100%; 300: no static ATE.
        assert_eq!(cost, "| 64x48 | +100% | - | +100% |");

        let (svg, view) = cells_svg(&cells).unwrap();
        assert_eq!((view.lines, view.points, view.missing), (2, 3, 1));
        assert!(svg.contains("room-static (static) 64x48"));
        assert!(svg.contains("room-dynamic (dynamic) 64x48"));
    }

    #[test]
    fn caps_above_the_capacity_are_refused_before_anything_runs() {
        let case = |cap| SweepCase {
            preset: "room-static".into(),
            seed: 1,
            width: 64,
            height: 48,
            frames: 3,
            kidnap: None,
            max_features: cap,
            camera: CameraChoice::Scene,
        };
        let settings = SweepSettings {
            tracker: TrackerConfig::default(),
            backend: None,
        };
        let ran = AtomicUsize::new(0);
        let done = |_: &CaseResult| {
            ran.fetch_add(1, Ordering::Relaxed);
        };
        let e = run_sweep(&[case(100), case(HOST_MAX_POINTS + 1)], &settings, 1, &done)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("--max-features 1001") && e.contains("1000"),
            "{e}"
        );
        assert_eq!(ran.load(Ordering::Relaxed), 0);
    }

    #[test]
    fn the_study_camera_gives_the_study_focal_lengths() {
        for ((w, h), fx) in [((512, 288), 256.4), ((256, 144), 128.2)] {
            let scene = sweep_scene("room-dynamic", &STUDY_CAMERA).unwrap();
            let c = &scene.file.camera;
            let (cam, warning) = intrinsics(w, h, c.focal_mm, c.film_mm, 1.0);
            assert!((cam.fx - fx).abs() < 0.05 && (cam.fy - cam.fx).abs() < 1e-9);
            assert_eq!(warning, None, "square pixels at 16:9");
            assert_eq!(
                aspect_warning("room-dynamic", &STUDY_CAMERA, w, h).unwrap(),
                None
            );
        }
        assert!(
            aspect_warning("room-static", &CameraChoice::Scene, 512, 288)
                .unwrap()
                .is_some()
        );
        let twin = sweep_scene("room-dynamic:still", &CameraChoice::Scene).unwrap();
        assert!(twin.file.people.is_empty() && twin.file.fans.is_empty());
    }

    #[test]
    fn quantiles_as_numpy() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.5), 2.5);
        assert_eq!(quantile(&v, 0.25), 1.75);
        assert_eq!(quantile(&v, 1.0), 4.0);
        assert!(quantile(&[], 0.5).is_nan());
    }
}
