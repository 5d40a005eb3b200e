//! `slam sweep`: the tracker over many synthetic sequences, as a benchmark of how results hold
//! across seeds, frame sizes and scenes.
//!
//! Each case is a preset of the renderer at one size and seed, rendered in memory (no files)
//! and tracked with the host tracker exactly as `slam run` tracks a folder. Per case it gives
//! the ATE after SE(3) alignment, the largest position error of any frame with a pose, the
//! frames lost, the frames whose pose is more than [`WRONG_POSE_M`] from the truth, and the
//! consecutive-pose jumps of `slam eval`. A kidnapped case plays frames `0..=a` and then
//! `b..`, and measures how many frames after the cut the tracker needs to give a pose again.
//!
//! Per preset and size, the summary gives the median, worst and spread of ATE over the seeds,
//! and checks the two goals of the reliability issue: no seed above three times the median,
//! and no frame with a pose farther than [`WRONG_POSE_M`] from the truth.

use std::fmt::Write as _;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use slam_core::{PinholeCamera, TrackerConfig, TrackingState};

use crate::error::{Error, Result};
use crate::eval::{ate, increments, AteOptions, IncrementOptions, Stats};
use crate::image::to_gray;
use crate::run::{track_frames, FrameRecord, FrameSource, HostFrame, MapFiles};
use crate::synth::scene::Scene;
use crate::synth::{Scratch, Synthesizer};
use crate::trajectory::{StampedPose, Trajectory};

/// A pose farther than this from the truth (after the trajectory's alignment) is wrong, metres.
pub const WRONG_POSE_M: f64 = 0.10;

/// A frame-to-frame motion whose translation is off by more than this from the truth's is a
/// bad step, metres (the plausibility check judges steps).
pub const BAD_STEP_M: f64 = 0.05;

/// A frame-to-frame motion whose rotation is off by more than this is a bad step, degrees.
pub const BAD_STEP_DEG: f64 = 5.0;

/// One sequence of the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepCase {
    /// Renderer preset.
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

    /// `preset seed WxH`, for messages.
    pub fn name(&self) -> String {
        format!(
            "{} seed {} {}x{}",
            self.preset, self.seed, self.width, self.height
        )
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
    /// Every played frame.
    pub frames: Vec<SweepFrame>,
    /// ATE statistics (metres), `None` with fewer than 3 poses.
    pub ate: Option<Stats>,
    /// Frames that ended Lost.
    pub lost: usize,
    /// Frames with a pose.
    pub posed: usize,
    /// Frames with a pose farther than [`WRONG_POSE_M`] from the truth.
    pub wrong: usize,
    /// Bad steps among the frames with a pose.
    pub bad_steps: usize,
    /// Frames whose pose the plausibility check refused.
    pub refused: usize,
    /// Consecutive-pose jumps (`slam eval`'s: above 10 cm or 10 degrees).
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

/// Renders and tracks one case with `cfg` (its size is set from the case).
pub fn run_case(case: &SweepCase, cfg: &TrackerConfig) -> Result<CaseResult> {
    let name = case.name();
    let scene = Scene::preset(&case.preset)?;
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
    let mut cfg = *cfg;
    cfg.width = w;
    cfg.height = h;
    let indices = case.indices();
    let mut scratch = Scratch::default();
    let mut load = |k: usize| -> Result<HostFrame> {
        let i = indices[k];
        let f = synth.frame(i, &mut scratch);
        Ok(HostFrame {
            stamp: synth.stamp(i),
            gray: to_gray(&f.rgb, 3),
            depth: Some(f.depth),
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
        None,
        &MapFiles::default(),
        &mut |_, _| {},
    )?;
    let gt = ground_truth(&synth, &indices);
    evaluate_case(case, &indices, tracked.frames, &tracked.trajectory, &gt)
}

/// The figures of a tracked case against its ground truth.
fn evaluate_case(
    case: &SweepCase,
    indices: &[usize],
    records: Vec<FrameRecord>,
    est: &Trajectory,
    gt: &Trajectory,
) -> Result<CaseResult> {
    let mut error_at: Vec<Option<f64>> = vec![None; records.len()];
    let mut step_at: Vec<Option<(f64, f64)>> = vec![None; records.len()];
    let (ate_stats, jumps) = if est.len() >= 3 {
        let a = ate(gt, est, &AteOptions::default())?;
        // Stamps are unique and shared by the estimate and the truth.
        for p in &a.pairs {
            if let Some(k) = records.iter().position(|r| r.stamp == p.est_stamp) {
                error_at[k] = Some(p.error);
            }
        }
        let inc = increments(Some(gt), est, &IncrementOptions::default())?;
        for row in &inc.rows {
            let (Some(t), Some(r)) = (row.trans_err, row.rot_err) else {
                continue;
            };
            if let Some(k) = records.iter().position(|f| f.stamp == row.stamps.1) {
                step_at[k] = Some((t, r.to_degrees()));
            }
        }
        (Some(a.stats), inc.jumps)
    } else {
        (None, 0)
    };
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
        ate: ate_stats,
        lost: frames
            .iter()
            .filter(|f| f.record.output.state == TrackingState::Lost)
            .count(),
        posed: frames.iter().filter(|f| has_pose(f)).count(),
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
/// `done(result)` as each finishes; results come back in the order of `cases`.
pub fn run_sweep(
    cases: &[SweepCase],
    cfg: &TrackerConfig,
    jobs: usize,
    done: &(dyn Fn(&CaseResult) + Sync),
) -> Result<Vec<CaseResult>> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<CaseResult>>>> =
        Mutex::new((0..cases.len()).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, cases.len().max(1)) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(case) = cases.get(i) else { break };
                let r = run_case(case, cfg);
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
    all.into_iter()
        .zip(cases)
        .map(|(r, c)| r.unwrap_or_else(|| Err(Error::data(format!("{}: not run", c.name())))))
        .collect()
}

/// The summary of one preset at one size over its seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupSummary {
    /// Preset.
    pub preset: String,
    /// Frame size.
    pub size: (u32, u32),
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

/// Groups `results` by preset and size, in the order they first appear.
pub fn summarise(results: &[CaseResult]) -> Vec<GroupSummary> {
    let mut keys: Vec<(String, (u32, u32))> = Vec::new();
    for r in results {
        let k = (r.case.preset.clone(), (r.case.width, r.case.height));
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|(preset, size)| {
            let group: Vec<&CaseResult> = results
                .iter()
                .filter(|r| r.case.preset == preset && (r.case.width, r.case.height) == size)
                .collect();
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
            }
        })
        .collect()
}

/// The summary as a Markdown table (ATE in centimetres).
pub fn summary_markdown(groups: &[GroupSummary]) -> String {
    let mut s = String::from(
        "| preset | size | seeds | ATE median | worst | IQR | seeds > 3x median | frames lost | \
         poses > 10 cm | max error | jumps | refused | ms/frame | kidnap recovered |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for g in groups {
        let kid = if g.recovered.1 == 0 {
            "-".to_string()
        } else {
            format!("{}/{}", g.recovered.0, g.recovered.1)
        };
        let _ = writeln!(
            s,
            "| {} | {}x{} | {} | {:.2} cm | {:.2} cm | {:.2} cm | {} | {} of {} | {} | {:.1} cm | {} | {} | {:.2} | {} |",
            g.preset,
            g.size.0,
            g.size.1,
            g.seeds,
            g.median * 100.0,
            g.worst * 100.0,
            g.iqr * 100.0,
            g.outliers,
            g.lost,
            g.lost + g.posed,
            g.wrong,
            g.max_error * 100.0,
            g.jumps,
            g.refused,
            g.median_ms,
            kid
        );
    }
    s
}

/// One CSV row per case.
pub fn cases_csv(results: &[CaseResult]) -> String {
    let mut s = String::from(
        "preset,width,height,seed,frames,posed,lost,ate_rmse_m,ate_max_m,wrong,bad_steps,refused,jumps,median_ms,frames_to_pose,wrong_after_cut\n",
    );
    for r in results {
        let c = &r.case;
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{:.3},{},{}",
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
        );
    }
    s
}

/// One CSV row per played frame of every case: the state, the errors against the truth, and
/// what the plausibility check measured (to choose its rules from).
pub fn frames_csv(results: &[CaseResult]) -> String {
    let mut s = String::from(
        "preset,width,height,seed,frame,state,keyframe,error_m,step_error_m,step_error_deg,to_track,tracked,after_orientation,after_gate,pnp_inliers,step_m,step_deg,deviation_m,deviation_deg,inlier_ratio,rms_px,depth_points,depth_agreement,failed\n",
    );
    for r in results {
        let c = &r.case;
        for f in &r.frames {
            let o = &f.record.output;
            let k = &o.check;
            let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.5}"));
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.5},{:.4},{:.5},{:.4},{:.4},{:.3},{},{:.4},{}",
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
            );
        }
    }
    s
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
        let r = evaluate_case(&case, &indices, records, &est, &gt).unwrap();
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

    #[test]
    fn quantiles_as_numpy() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.5), 2.5);
        assert_eq!(quantile(&v, 0.25), 1.75);
        assert_eq!(quantile(&v, 1.0), 4.0);
        assert!(quantile(&[], 0.5).is_nan());
    }
}
