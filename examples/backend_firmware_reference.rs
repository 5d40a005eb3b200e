//! The host reference of the back-end firmware (`examples/firmware-m7`, binary `backend-m7`):
//! tracks the same embedded recording with the same tracker (`slam_core::tracking::embedded`)
//! and the same back end (`slam_core::backend::embedded`: the keyframe map and the local
//! bundle adjustment, `BackendMode::LocalBundleAdjustment`, no loop closing), driven as the
//! firmware drives it (`frame_done` after every frame, `keyframe_made` after a frame that
//! made a keyframe); prints the same lines (`slam_core::conformance::FrameReport`,
//! `BackendKeyframeReport`, `MapReport`, `MapKeyframeLine`) and the ATE against the
//! recording's ground truth of three trajectories: the tracker alone (the `firmware-m7` run),
//! the tracker's online poses with the back end, and the refined trajectory (each frame placed
//! by its keyframe's final pose, as `slam run` writes it). Given the firmware's output it
//! compares the two line by line:
//!
//! - every count, state, flag, checksum of the tracker's integer stages and termination must be
//!   identical;
//! - poses must agree within 1e-4 m and 1e-4 rad, and the bundle adjustment's costs within a
//!   relative 1e-4;
//! - the map checksums (`mapsum`, every pose and landmark position by its `f32` bits) are
//!   compared and reported: equal means the two maps are bit for bit the same.
//!
//!     cargo run --release --example backend_firmware_reference -- RECORDING_DIR [FIRMWARE_OUT]
//!
//! Exits with status 1 on any difference, naming the line and the field.

use std::path::{Path, PathBuf};

use nalgebra::{Rotation3, Vector3};
use slam::platform::backend::RefinedTrajectory;
use slam::platform::eval::ate::{ate, AteOptions};
use slam::platform::pose::isometry_from_pose;
use slam::platform::trajectory::{StampedPose, Trajectory};
use slam::slam_core::backend::embedded::{embedded_backend_config, EmbeddedBackendResources};
use slam::slam_core::conformance::{
    BackendKeyframeReport, FrameReport, MapKeyframeLine, MapReport,
};
use slam::slam_core::sensor::memory::MemorySource;
use slam::slam_core::tracking::embedded::{embedded_config, EmbeddedResources, EmbeddedTracker};
use slam::slam_core::{LendingFrameSource, NoClock, PinholeCamera};

/// Largest translation difference, metres.
const MAX_TRANSLATION_M: f64 = 1e-4;
/// Largest rotation difference, radians.
const MAX_ROTATION_RAD: f64 = 1e-4;
/// Largest relative difference of a bundle adjustment's cost.
const MAX_COST_RELATIVE: f64 = 1e-4;

fn die(msg: String) -> ! {
    eprintln!("backend_firmware_reference: {msg}");
    std::process::exit(1);
}

/// The lines the comparison reads: the tracker's per-frame lines, the back end's per-keyframe
/// lines, the final map and its keyframes.
fn compared(line: &str) -> bool {
    ["frame=", "backend ", "map ", "mapkf "]
        .iter()
        .any(|p| line.starts_with(p))
}

/// One parsed line: its fields but the poses and costs as text, the poses, the costs, and the
/// map checksum.
#[derive(Debug, Clone, PartialEq)]
struct Line {
    text: String,
    fields: Vec<(String, String)>,
    poses: Vec<([f64; 3], [f64; 3])>,
    costs: Vec<f64>,
    mapsum: Option<String>,
}

fn parse_line(path: &Path, lineno: usize, text: &str) -> Line {
    let bad = |what: &str| -> ! { die(format!("{}:{lineno}: {what}: `{text}`", path.display())) };
    let mut line = Line {
        text: text.to_string(),
        fields: Vec::new(),
        poses: Vec::new(),
        costs: Vec::new(),
        mapsum: None,
    };
    for (n, tok) in text.split_whitespace().enumerate() {
        if n == 0 && !tok.contains('=') {
            line.fields.push(("kind".into(), tok.into()));
            continue;
        }
        let Some((k, v)) = tok.split_once('=') else {
            bad("a field without `=`")
        };
        match k {
            "pose" if v != "none" => {
                let nums = |s: &str| -> [f64; 3] {
                    let v: Vec<f64> = s.split(',').filter_map(|x| x.parse().ok()).collect();
                    <[f64; 3]>::try_from(v)
                        .unwrap_or_else(|_| bad("a pose with other than 3 numbers"))
                };
                let (t, r) = v
                    .strip_prefix("t:")
                    .and_then(|s| s.split_once(";r:"))
                    .unwrap_or_else(|| bad("a malformed pose"));
                line.poses.push((nums(t), nums(r)));
            }
            "cost" if v != "none" => {
                for c in v.split(',') {
                    line.costs.push(
                        c.parse()
                            .unwrap_or_else(|_| bad("a cost that is not a number")),
                    );
                }
            }
            "mapsum" => line.mapsum = Some(v.to_string()),
            "instructions" | "stack_peak_bytes" => {} // firmware only
            _ => line.fields.push((k.to_string(), v.to_string())),
        }
    }
    line
}

fn rotation(r: &[f64; 3]) -> Rotation3<f64> {
    Rotation3::new(Vector3::from(*r))
}

/// A pose as a stamped isometry.
fn stamped(stamp: f64, p: &slam::slam_core::Pose) -> StampedPose {
    StampedPose {
        stamp,
        pose: isometry_from_pose(p),
    }
}

/// The ATE rmse of `est` against `gt`, metres.
fn ate_rmse(gt: &Trajectory, est: Vec<StampedPose>, what: &str) -> (f64, usize) {
    let est = Trajectory::from_poses(est);
    match ate(gt, &est, &AteOptions::default()) {
        Ok(r) => (r.stats.rmse, r.stats.count),
        Err(e) => die(format!("ATE of {what}: {e}")),
    }
}

/// What one pass over the recording gave: the printed lines and the trajectories.
struct Pass {
    lines: Vec<String>,
    online: Vec<StampedPose>,
    refined: Vec<StampedPose>,
}

/// Tracks the recording, with the embedded back end when `backend`.
fn run(data: &[u8], rec_path: &Path, camera: PinholeCamera, backend: bool) -> Pass {
    let mut source = MemorySource::new(data)
        .unwrap_or_else(|e| die(format!("{}: not a recording: {e:?}", rec_path.display())));
    let mut resources = Box::new(EmbeddedResources::new());
    let mut tracker = EmbeddedTracker::new(&mut resources, embedded_config(), camera)
        .unwrap_or_else(|e| die(format!("tracker: {e}")));
    let mut backend_resources = Box::new(EmbeddedBackendResources::new());
    let mut back = backend.then(|| {
        backend_resources
            .backend(embedded_backend_config())
            .unwrap_or_else(|e| die(format!("back end: {e}")))
    });
    let mut pass = Pass {
        lines: Vec::new(),
        online: Vec::new(),
        refined: Vec::new(),
    };
    let mut refined = RefinedTrajectory::default();
    let mut i = 0;
    while let Some((info, frame)) = source
        .lend_frame()
        .unwrap_or_else(|e| die(format!("{}: frame {i}: {e:?}", rec_path.display())))
    {
        let stamp = info.timestamp_ns.unwrap_or(0) as f64 * 1e-9;
        let out = tracker
            .process(frame, &mut NoClock)
            .unwrap_or_else(|e| die(format!("{}: frame {i}: {e}", rec_path.display())));
        pass.lines.push(
            FrameReport {
                index: i,
                output: &out,
                checksums: tracker.checksums(),
            }
            .to_string(),
        );
        if let Some(p) = &out.world_from_camera {
            pass.online.push(stamped(stamp, p));
            if let Some(kf) = tracker.newest_keyframe() {
                refined.frame(stamp, p, kf.frame, &kf.world_from_camera);
                if out.keyframe {
                    refined.keyframe_made(kf.frame, stamp);
                }
            }
        }
        if let Some(b) = back.as_mut() {
            b.frame_done(&tracker);
            if out.keyframe {
                let r = b
                    .keyframe_made(&mut tracker)
                    .unwrap_or_else(|e| die(format!("frame {i}: back end: {e}")));
                pass.lines.push(
                    BackendKeyframeReport {
                        index: i,
                        report: &r,
                        map: b.map(),
                    }
                    .to_string(),
                );
                refined.update(b.map());
            }
        }
        i += 1;
    }
    if let Some(b) = &back {
        pass.lines.push(MapReport { map: b.map() }.to_string());
        for k in b.map().keyframes() {
            pass.lines.push(MapKeyframeLine { keyframe: k }.to_string());
        }
    }
    pass.refined = refined.poses().0;
    pass
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(dir) = args.first().map(PathBuf::from) else {
        eprintln!("usage: backend_firmware_reference RECORDING_DIR [FIRMWARE_OUT]");
        std::process::exit(2);
    };
    let rec_path = dir.join("recording.slmr");
    let data =
        std::fs::read(&rec_path).unwrap_or_else(|e| die(format!("{}: {e}", rec_path.display())));
    let cam_path = dir.join("camera.txt");
    let cam_text = std::fs::read_to_string(&cam_path)
        .unwrap_or_else(|e| die(format!("{}: {e}", cam_path.display())));
    let k: Vec<f32> = cam_text
        .split_whitespace()
        .filter_map(|v| v.parse().ok())
        .collect();
    let [fx, fy, cx, cy] = <[f32; 4]>::try_from(k)
        .unwrap_or_else(|_| die(format!("{}:1: expected `fx fy cx cy`", cam_path.display())));
    let camera = PinholeCamera::new(fx, fy, cx, cy);
    let alone = run(&data, &rec_path, camera, false);
    let with = run(&data, &rec_path, camera, true);
    for l in &with.lines {
        println!("{l}");
    }
    let gt_path = dir.join("groundtruth.txt");
    let gt = Trajectory::read_tum(&gt_path).unwrap_or_else(|e| die(format!("{e}")));
    let frames = alone.lines.len();
    let (a, na) = ate_rmse(&gt, alone.online, "the tracker alone");
    let (o, no) = ate_rmse(&gt, with.online, "the tracker's poses with the back end");
    let (r, nr) = ate_rmse(&gt, with.refined, "the refined trajectory");
    println!(
        "host ATE rmse over {frames} frames: tracker alone {:.2} cm ({na} poses), with the back end: online {:.2} cm ({no} poses), refined {:.2} cm ({nr} poses)",
        a * 100.0,
        o * 100.0,
        r * 100.0
    );
    let Some(fw_path) = args.get(1).map(PathBuf::from) else {
        return;
    };
    let fw_text = std::fs::read_to_string(&fw_path)
        .unwrap_or_else(|e| die(format!("{}: {e}", fw_path.display())));
    let fw: Vec<(usize, Line)> = fw_text
        .lines()
        .enumerate()
        .filter(|(_, l)| compared(l))
        .map(|(n, l)| (n + 1, parse_line(&fw_path, n + 1, l)))
        .collect();
    let host: Vec<Line> = with
        .lines
        .iter()
        .enumerate()
        .map(|(n, l)| parse_line(Path::new("host"), n + 1, l))
        .collect();
    if fw.len() != host.len() {
        die(format!(
            "{}: {} compared lines (frame=, backend, map, mapkf), the host printed {}",
            fw_path.display(),
            fw.len(),
            host.len()
        ));
    }
    let (mut worst_t, mut worst_r, mut worst_c) = (0.0f64, 0.0f64, 0.0f64);
    let (mut sums, mut sums_equal) = (0usize, 0usize);
    let (mut poses, mut poses_equal) = (0usize, 0usize);
    for ((n, f), h) in fw.iter().zip(&host) {
        let at = format!("{}:{n}", fw_path.display());
        if f.fields != h.fields {
            die(format!(
                "{at}: firmware `{}` differs from host `{}`",
                f.text, h.text
            ));
        }
        if f.poses.len() != h.poses.len() || f.costs.len() != h.costs.len() {
            die(format!(
                "{at}: one build has a pose or cost the other has not: firmware `{}`, host `{}`",
                f.text, h.text
            ));
        }
        for ((ft, fr), (ht, hr)) in f.poses.iter().zip(&h.poses) {
            poses += 1;
            poses_equal += usize::from(ft == ht && fr == hr);
            let dt = (Vector3::from(*ft) - Vector3::from(*ht)).norm();
            let dr = rotation(fr).rotation_to(&rotation(hr)).angle();
            worst_t = worst_t.max(dt);
            worst_r = worst_r.max(dr);
            if dt > MAX_TRANSLATION_M || dr > MAX_ROTATION_RAD {
                die(format!(
                    "{at}: pose differs from the host's by {dt:.2e} m, {dr:.2e} rad (allowed {MAX_TRANSLATION_M:e} m, {MAX_ROTATION_RAD:e} rad): firmware `{}`, host `{}`",
                    f.text, h.text
                ));
            }
        }
        for (fc, hc) in f.costs.iter().zip(&h.costs) {
            let d = (fc - hc).abs() / hc.abs().max(1e-30);
            worst_c = worst_c.max(if fc == hc { 0.0 } else { d });
            if d > MAX_COST_RELATIVE {
                die(format!(
                    "{at}: cost {fc} differs from the host's {hc} by {d:.2e} (allowed {MAX_COST_RELATIVE:e})"
                ));
            }
        }
        if let (Some(fs), Some(hs)) = (&f.mapsum, &h.mapsum) {
            sums += 1;
            sums_equal += usize::from(fs == hs);
        }
    }
    let keyframes = host
        .iter()
        .filter(|l| l.text.starts_with("backend "))
        .count();
    println!(
        "firmware == host: {frames} frames and {keyframes} keyframes, counts, states and checksums of the integer stages identical; {poses_equal} of {poses} poses identical as printed, all within {worst_t:.2e} m and {worst_r:.2e} rad, costs within {worst_c:.2e}; map bit for bit equal after {sums_equal} of {sums} lines (mapsum)"
    );
}
