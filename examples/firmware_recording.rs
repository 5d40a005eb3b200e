//! Renders the firmware's embedded RGB-D sequence with our synthetic renderer: the
//! `room-static` preset at 320x240 (seed 1; `SIZE`, e.g. `640x480`, for another size, as the
//! Cortex-A53 firmware uses), `FRAMES` frames (default 30), written as
//!
//! - `recording.slmr`: the frames in `slam_core::sensor::memory`'s recording layout (gray and
//!   little-endian depth, 230,408 bytes a frame), which the firmware embeds and reads in place;
//! - `camera.txt`: `fx fy cx cy` of the pinhole camera, which the firmware's build script turns
//!   into constants;
//! - `groundtruth.txt`: the exact camera-to-world poses in TUM format.
//!
//!     cargo run --release --example firmware_recording -- OUT_DIR [FRAMES [SIZE]]
//!
//! `examples/firmware-m7/run.sh` and `examples/firmware-a53/run.sh` (at 640x480) run it; `examples/firmware_reference.rs` tracks the same
//! recording on the host and compares with what the firmware printed.

use std::path::PathBuf;

use slam::platform::image::to_gray;
use slam::platform::synth::scene::Scene;
use slam::platform::synth::{Scratch, Synthesizer};
use slam::platform::trajectory::{StampedPose, Trajectory};
use slam::slam_core::sensor::memory::RecordingHeader;
use slam::slam_core::sensor::DepthFormat;
use slam::slam_core::tracking::embedded::{EMBEDDED_HEIGHT, EMBEDDED_WIDTH};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(out) = args.first().map(PathBuf::from) else {
        eprintln!("usage: firmware_recording OUT_DIR [FRAMES [WIDTHxHEIGHT]]");
        std::process::exit(2);
    };
    let frames: usize = match args.get(1).map(|s| s.parse()) {
        None => 30,
        Some(Ok(n)) if n > 0 => n,
        Some(_) => {
            eprintln!(
                "firmware_recording: FRAMES must be a positive integer, got {:?}",
                args[1]
            );
            std::process::exit(2);
        }
    };
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("{}: cannot create: {e}", out.display());
        std::process::exit(1);
    }
    let (w, h) = match args.get(2) {
        None => (EMBEDDED_WIDTH, EMBEDDED_HEIGHT),
        Some(s) => match s
            .split_once('x')
            .and_then(|(w, h)| Some((w.parse::<u16>().ok()?, h.parse::<u16>().ok()?)))
        {
            Some((w, h)) if w > 0 && h > 0 => (usize::from(w), usize::from(h)),
            _ => {
                eprintln!("firmware_recording: SIZE must be WIDTHxHEIGHT, got {s:?}");
                std::process::exit(2);
            }
        },
    };
    let scene = Scene::preset("room-static").expect("built-in preset");
    let synth = Synthesizer::new(scene, Some(w as u32), Some(h as u32), 1, None)
        .expect("the built-in preset renders");
    let cam = &synth.camera;
    let units = cam.depth_factor.round() as u16;
    let header = RecordingHeader {
        width: w as u16,
        height: h as u16,
        frame_count: frames as u32,
        depth: Some(DepthFormat {
            units_per_metre: units,
            invalid: None,
        }),
    };
    let mut data = header.to_bytes().to_vec();
    let mut scratch = Scratch::default();
    let mut gt = Vec::new();
    for i in 0..frames {
        let f = synth.frame(i, &mut scratch);
        let stamp = synth.stamp(i);
        data.extend_from_slice(&((stamp * 1e9).round() as u64).to_le_bytes());
        data.extend_from_slice(&to_gray(&f.rgb, 3));
        for d in &f.depth {
            data.extend_from_slice(&d.to_le_bytes());
        }
        gt.push(StampedPose {
            stamp,
            pose: synth.pose(i),
        });
    }
    let write = |name: &str, bytes: &[u8]| {
        let p = out.join(name);
        if let Err(e) = std::fs::write(&p, bytes) {
            eprintln!("{}: cannot write: {e}", p.display());
            std::process::exit(1);
        }
    };
    write("recording.slmr", &data);
    write(
        "camera.txt",
        format!("{} {} {} {}\n", cam.fx, cam.fy, cam.cx, cam.cy).as_bytes(),
    );
    if let Err(e) = Trajectory::from_poses(gt).write_tum(&out.join("groundtruth.txt")) {
        eprintln!("{e}");
        std::process::exit(1);
    }
    println!(
        "wrote {} ({frames} frames {w}x{h}, {} bytes, depth {units} units per metre), camera.txt, groundtruth.txt",
        out.join("recording.slmr").display(),
        data.len()
    );
}
