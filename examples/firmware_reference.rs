//! The host reference of the Cortex-M7 and Cortex-A53 firmware: tracks the same embedded
//! recording with the same tracker type and configuration through the same in-memory frame
//! source (a 320x240 recording: the Cortex-M7's `slam_core::tracking::embedded`; any other
//! size, e.g. the Cortex-A53's 640x480: the host's tracker, `platform::run::HostTracker` with
//! `TrackerConfig::new(width, height)`), prints the same per-frame lines
//! (`slam_core::conformance::FrameReport`) and the ATE against the recording's ground
//! truth, and, given the firmware's output, compares the two frame by frame:
//!
//! - the state, the keyframe flag, the stage counts and the checksums of the integer stages
//!   (pyramid, detected keypoints, tracked positions) must be identical;
//! - the poses must agree within 1e-4 m and 1e-4 rad.
//!
//!     cargo run --release --example firmware_reference -- RECORDING_DIR [FIRMWARE_OUT]
//!
//! Exits with status 1 on any difference, naming the frame and the field.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use slam::platform::eval::ate::{ate, AteOptions};
use slam::platform::run::{HostResources, HostTracker};
use slam::platform::trajectory::{StampedPose, Trajectory};
use slam::slam_core::conformance::FrameReport;
use slam::slam_core::sensor::memory::{MemorySource, RecordingHeader};
use slam::slam_core::tracking::embedded::{
    embedded_config, EmbeddedResources, EmbeddedTracker, EMBEDDED_HEIGHT, EMBEDDED_WIDTH,
};
use slam::slam_core::tracking::tracker_pixel_bytes;
use slam::slam_core::{
    Copied, Error, Frame, LendingFrameSource, NoClock, PinholeCamera, Pose, TrackerConfig,
    TrackerResources,
};

/// Largest translation difference, metres.
const MAX_TRANSLATION_M: f64 = 1e-4;
/// Largest rotation difference, radians.
const MAX_ROTATION_RAD: f64 = 1e-4;

fn die(msg: String) -> ! {
    eprintln!("firmware_reference: {msg}");
    std::process::exit(1);
}

/// One parsed frame line: everything but the pose as text, and the pose.
#[derive(Debug, Clone, PartialEq)]
struct Line {
    frame: usize,
    fields: Vec<(String, String)>,
    pose: Option<([f64; 3], [f64; 3])>,
}

fn parse_line(path: &Path, lineno: usize, text: &str) -> Line {
    let bad = |what: &str| -> ! {
        die(format!(
            "{}:{lineno}: {what} (expected `frame=N state=.. keyframe=.. pose=t:x,y,z;r:x,y,z|none counts=.. sums=..`)",
            path.display()
        ))
    };
    let mut fields = Vec::new();
    let (mut frame, mut pose) = (None, None);
    for tok in text.split_whitespace() {
        let Some((k, v)) = tok.split_once('=') else {
            bad("a field without `=`")
        };
        match k {
            "frame" => frame = v.parse().ok(),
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
                pose = Some((nums(t), nums(r)));
            }
            "instructions" => {} // firmware only
            _ => fields.push((k.to_string(), v.to_string())),
        }
    }
    Line {
        frame: frame.unwrap_or_else(|| bad("no frame number")),
        fields,
        pose,
    }
}

/// The rotation of a rotation vector, in f64 (so that comparing two nearly equal rotations is
/// not swamped by f32 rounding).
fn rotation(r: &[f64; 3]) -> nalgebra::Rotation3<f64> {
    nalgebra::Rotation3::new(Vector3::from(*r))
}

/// The tracker of the recording's size: the firmware-sized one at 320x240, else the host's.
enum AnyTracker<'r> {
    Embedded(EmbeddedTracker<'r>),
    Host(HostTracker<'r>),
}

impl<'r> AnyTracker<'r> {
    /// Tracks `frame` (number `index`): its pose and its `FrameReport` line.
    fn track(&mut self, index: usize, frame: Frame<'r>) -> Result<(Option<Pose>, String), Error> {
        let (out, checksums) = match self {
            Self::Embedded(t) => (t.process(frame, &mut NoClock)?, t.checksums()),
            Self::Host(t) => (t.process(&frame, &mut NoClock)?, t.checksums()),
        };
        let line = FrameReport {
            index,
            output: &out,
            checksums,
        }
        .to_string();
        Ok((out.world_from_camera, line))
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(dir) = args.first().map(PathBuf::from) else {
        eprintln!("usage: firmware_reference RECORDING_DIR [FIRMWARE_OUT]");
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
    let mut source = MemorySource::new(&data)
        .unwrap_or_else(|e| die(format!("{}: not a recording: {e:?}", rec_path.display())));
    let header = RecordingHeader::parse(&data)
        .unwrap_or_else(|e| die(format!("{}: not a recording: {e:?}", rec_path.display())));
    let (w, h) = (usize::from(header.width), usize::from(header.height));
    let camera = PinholeCamera::new(fx, fy, cx, cy);
    let mut embedded_resources;
    let mut host_resources: Box<HostResources>;
    let mut tracker = if (w, h) == (EMBEDDED_WIDTH, EMBEDDED_HEIGHT) {
        embedded_resources = Box::new(EmbeddedResources::new());
        AnyTracker::Embedded(
            EmbeddedTracker::new(&mut embedded_resources, embedded_config(), camera)
                .unwrap_or_else(|e| die(format!("tracker: {e}"))),
        )
    } else {
        let cfg = TrackerConfig::new(w, h);
        let pixels = vec![0u8; tracker_pixel_bytes::<Copied>(w, h, &cfg.pyramid)];
        host_resources = Box::new(TrackerResources::with_pixels(pixels));
        AnyTracker::Host(
            HostTracker::new(&mut host_resources, cfg, camera)
                .unwrap_or_else(|e| die(format!("tracker: {e}"))),
        )
    };
    let mut host = Vec::new();
    let mut estimate = Vec::new();
    let mut i = 0;
    while let Some((info, frame)) = source
        .lend_frame()
        .unwrap_or_else(|e| die(format!("{}: frame {i}: {e:?}", rec_path.display())))
    {
        let (pose, line) = tracker
            .track(i, frame)
            .unwrap_or_else(|e| die(format!("{}: frame {i}: {e}", rec_path.display())));
        println!("{line}");
        if let Some(p) = pose {
            let q = UnitQuaternion::from_rotation_matrix(&nalgebra::convert::<
                _,
                nalgebra::Rotation3<f64>,
            >(p.rotation));
            let t = p.translation;
            estimate.push(StampedPose {
                stamp: info.timestamp_ns.unwrap_or(0) as f64 * 1e-9,
                pose: Isometry3::from_parts(
                    Translation3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z)),
                    UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.i, q.j, q.k)),
                ),
            });
        }
        host.push(parse_line(Path::new("host"), i + 1, &line));
        i += 1;
    }
    let gt_path = dir.join("groundtruth.txt");
    let gt = Trajectory::read_tum(&gt_path).unwrap_or_else(|e| die(format!("{e}")));
    let est = Trajectory::from_poses(estimate);
    match ate(&gt, &est, &AteOptions::default()) {
        Ok(r) => println!(
            "host ATE rmse {:.4} m over {} frames ({} frames, {} with a pose)",
            r.stats.rmse,
            r.stats.count,
            host.len(),
            est.len()
        ),
        Err(e) => die(format!("ATE: {e}")),
    }
    let Some(fw_path) = args.get(1).map(PathBuf::from) else {
        return;
    };
    let fw_text = std::fs::read_to_string(&fw_path)
        .unwrap_or_else(|e| die(format!("{}: {e}", fw_path.display())));
    let fw: Vec<Line> = fw_text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.starts_with("frame="))
        .map(|(n, l)| parse_line(&fw_path, n + 1, l))
        .collect();
    if fw.len() != host.len() {
        die(format!(
            "{}: {} frame lines, the host tracked {} frames",
            fw_path.display(),
            fw.len(),
            host.len()
        ));
    }
    let (mut worst_t, mut worst_r) = (0.0f64, 0.0f64);
    for (f, h) in fw.iter().zip(&host) {
        if f.frame != h.frame || f.fields != h.fields {
            die(format!(
                "{}: frame {}: firmware `{:?}` differs from host `{:?}`",
                fw_path.display(),
                h.frame,
                f.fields,
                h.fields
            ));
        }
        match (&f.pose, &h.pose) {
            (None, None) => {}
            (Some((ft, fr)), Some((ht, hr))) => {
                let dt = (Vector3::from(*ft) - Vector3::from(*ht)).norm();
                let dr = rotation(fr).rotation_to(&rotation(hr)).angle();
                worst_t = worst_t.max(dt);
                worst_r = worst_r.max(dr);
                if dt > MAX_TRANSLATION_M || dr > MAX_ROTATION_RAD {
                    die(format!(
                        "{}: frame {}: pose differs from the host's by {dt:.2e} m, {dr:.2e} rad (allowed {MAX_TRANSLATION_M:e} m, {MAX_ROTATION_RAD:e} rad)",
                        fw_path.display(),
                        h.frame
                    ));
                }
            }
            _ => die(format!(
                "{}: frame {}: one build has a pose and the other none",
                fw_path.display(),
                h.frame
            )),
        }
    }
    println!(
        "firmware == host: {} frames, integer stages and counts identical, poses within {worst_t:.2e} m and {worst_r:.2e} rad",
        host.len()
    );
}
