//! The host reference of the object firmware (`examples/firmware-m7`, binary `object-m7`):
//! tracks the same embedded recording (`examples/object_firmware_recording.rs`) with the same
//! tracker type, configuration and re-detector (`slam_core::object::embedded`), started on the
//! same box after frame 0, through the same in-memory frame source; prints the same per-frame
//! lines (`slam_core::conformance::ObjectReport`) and the boxes' mean IoU against the
//! recording's ground truth, and, given the firmware's output, compares the two frame by
//! frame:
//!
//! - the state, the box (the exact `f32` bits), the corner counts, the fit (inliers and the
//!   exact RMS), the re-detections and the checksum of the corners (ids and fixed-point
//!   positions) must be identical;
//! - the accumulated angle, a sum of `atan2`s (the host's `std` and the firmware's `libm` may
//!   round those differently in the last bit), must agree within 1e-5 rad.
//!
//!     cargo run --release --example object_firmware_reference -- RECORDING_DIR [FIRMWARE_OUT]
//!
//! Exits with status 1 on any difference, naming the frame and the field.

use std::path::{Path, PathBuf};

use slam::slam_core::conformance::{object_corner_checksum, ObjectReport};
use slam::slam_core::object::embedded::{
    embedded_object_config, EmbeddedObjectRedetector, EmbeddedObjectResources,
    EmbeddedObjectTracker,
};
use slam::slam_core::object::ObjectBox;
use slam::slam_core::sensor::memory::MemorySource;

/// Largest difference of the accumulated angle, radians.
const MAX_ANGLE_RAD: f64 = 1e-5;

fn die(msg: String) -> ! {
    eprintln!("object_firmware_reference: {msg}");
    std::process::exit(1);
}

/// One parsed frame line: every field but the angle as text, and the angle.
#[derive(Debug, Clone, PartialEq)]
struct Line {
    frame: usize,
    fields: Vec<(String, String)>,
    angle: f64,
}

fn parse_line(path: &Path, lineno: usize, text: &str) -> Line {
    let bad = |what: &str| -> ! {
        die(format!(
            "{}:{lineno}: {what} (expected `frame=N state=.. box=.. angle=.. corners=.. tracked=.. fit=.. redetections=.. sums=..`)",
            path.display()
        ))
    };
    let mut fields = Vec::new();
    let (mut frame, mut angle) = (None, None);
    for tok in text.split_whitespace() {
        let Some((k, v)) = tok.split_once('=') else {
            bad("a field without `=`")
        };
        match k {
            "frame" => frame = v.parse().ok(),
            "angle" => angle = v.parse().ok(),
            "instructions" => {} // firmware only
            _ => fields.push((k.to_string(), v.to_string())),
        }
    }
    Line {
        frame: frame.unwrap_or_else(|| bad("no frame number")),
        fields,
        angle: angle.unwrap_or_else(|| bad("no angle")),
    }
}

/// `x,y,w,h` of an `init_box.txt` or `groundtruth_rect.txt` row.
fn parse_box(text: &str) -> Option<ObjectBox> {
    let v: Vec<f32> = text
        .trim()
        .split(',')
        .map(|s| s.trim().parse().ok())
        .collect::<Option<_>>()?;
    match v.as_slice() {
        [x, y, w, h] => Some(ObjectBox::new(*x, *y, *w, *h)),
        _ => None,
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(dir) = args.first().map(PathBuf::from) else {
        eprintln!("usage: object_firmware_reference RECORDING_DIR [FIRMWARE_OUT]");
        std::process::exit(2);
    };
    let read = |name: &str| -> Vec<u8> {
        let p = dir.join(name);
        std::fs::read(&p).unwrap_or_else(|e| die(format!("{}: {e}", p.display())))
    };
    let data = read("recording.slmr");
    let init_text = String::from_utf8_lossy(&read("init_box.txt")).into_owned();
    let init = parse_box(&init_text).unwrap_or_else(|| {
        die(format!(
            "{}:1: expected `x,y,w,h`",
            dir.join("init_box.txt").display()
        ))
    });
    let gt_text = String::from_utf8_lossy(&read("groundtruth_rect.txt")).into_owned();
    let truth: Vec<Option<ObjectBox>> = gt_text.lines().map(parse_box).collect();
    let source = MemorySource::new(&data).unwrap_or_else(|e| {
        die(format!(
            "{}: not a recording: {e:?}",
            dir.join("recording.slmr").display()
        ))
    });
    let mut resources = Box::new(EmbeddedObjectResources::new());
    let mut tracker = EmbeddedObjectTracker::new(&mut resources, embedded_object_config())
        .unwrap_or_else(|e| die(format!("tracker: {e}")));
    let mut detector = EmbeddedObjectRedetector::default();
    let mut host = Vec::new();
    let (mut iou_sum, mut lost) = (0.0f64, 0usize);
    for i in 0..source.len() {
        let Some(frame) = source.gray_view(i) else {
            die(format!("frame {i}: not in the recording"))
        };
        tracker
            .process(frame, &mut detector)
            .unwrap_or_else(|e| die(format!("frame {i}: {e}")));
        if i == 0 {
            tracker
                .start(0, init, &mut detector)
                .unwrap_or_else(|e| die(format!("frame 0: the initial box {init:?}: {e}")));
        }
        let Some(out) = tracker.output(0) else {
            die(format!("frame {i}: no object 0"))
        };
        let line = ObjectReport {
            index: i,
            output: &out,
            corners_sum: object_corner_checksum(tracker.corners(0)),
        }
        .to_string();
        println!("{line}");
        match (out.bbox, truth.get(i).copied().flatten()) {
            (Some(b), Some(t)) => iou_sum += f64::from(b.iou(&t)),
            (None, _) => lost += 1,
            _ => {}
        }
        host.push(parse_line(Path::new("host"), i + 1, &line));
    }
    println!(
        "host mean IoU {:.3} against the true boxes over {} frames ({} without a box)",
        iou_sum / host.len().max(1) as f64,
        host.len(),
        lost
    );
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
    let mut worst = 0.0f64;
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
        let d = (f.angle - h.angle).abs();
        worst = worst.max(d);
        if d.is_nan() || d > MAX_ANGLE_RAD {
            die(format!(
                "{}: frame {}: angle {} differs from the host's {} by {d:.2e} rad (allowed {MAX_ANGLE_RAD:e})",
                fw_path.display(),
                h.frame,
                f.angle,
                h.angle
            ));
        }
    }
    println!(
        "object firmware == host: {} frames, states, boxes (exact f32), counts, fits and corner checksums identical, angles within {worst:.2e} rad",
        host.len()
    );
}
