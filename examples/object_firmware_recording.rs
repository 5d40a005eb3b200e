//! Renders the object firmware's embedded sequence with our synthetic renderer: the `block`
//! preset (`platform::synth::block`, seed 1) at 320x240 (the preset's camera with the same field
//! of view, focal 262.5), `FRAMES` frames (default 40), written as
//!
//! - `recording.slmr`: the gray frames in `slam_core::sensor::memory`'s recording layout
//!   (no depth, 76,808 bytes a frame), which the firmware embeds and reads in place;
//! - `init_box.txt`: `x,y,w,h` of frame 0's box, the box the tracker is started on (each
//!   number the shortest exact form of an `f32`, so that firmware and host start on the same
//!   bits);
//! - `groundtruth_rect.txt`: the block's true box a frame (`x,y,w,h`).
//!
//!     cargo run --release --example object_firmware_recording -- OUT_DIR [FRAMES]
//!
//! `examples/firmware-m7/run.sh` runs it (with `FW_BIN=object-m7`);
//! `examples/object_firmware_reference.rs` tracks the same recording on the host and compares
//! with what the firmware printed.

use std::fmt::Write as _;
use std::path::PathBuf;

use slam::platform::synth::block::{render_view, truth_box, View};
use slam::slam_core::sensor::memory::RecordingHeader;

/// Frame size.
const WIDTH: usize = 320;
/// Frame height.
const HEIGHT: usize = 240;
/// Frame rate of the timestamps, Hz.
const RATE_HZ: f64 = 30.0;

fn die(msg: String) -> ! {
    eprintln!("object_firmware_recording: {msg}");
    std::process::exit(1);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(out) = args.first().map(PathBuf::from) else {
        eprintln!("usage: object_firmware_recording OUT_DIR [FRAMES]");
        std::process::exit(2);
    };
    let frames: usize = match args.get(1).map(|s| s.parse()) {
        None => 40,
        Some(Ok(n)) if n > 0 => n,
        Some(_) => {
            eprintln!(
                "object_firmware_recording: FRAMES must be a positive integer, got {:?}",
                args[1]
            );
            std::process::exit(2);
        }
    };
    std::fs::create_dir_all(&out).unwrap_or_else(|e| die(format!("{}: {e}", out.display())));
    let view = View::scaled(WIDTH, HEIGHT);
    let header = RecordingHeader {
        width: WIDTH as u16,
        height: HEIGHT as u16,
        frame_count: frames as u32,
        depth: None,
    };
    let mut data = header.to_bytes().to_vec();
    let mut gt = String::new();
    for k in 0..frames {
        let (gray, _) = render_view(k, 1, &view);
        let stamp = (k as f64 / RATE_HZ * 1e9).round() as u64;
        data.extend_from_slice(&stamp.to_le_bytes());
        data.extend_from_slice(&gray);
        let [x, y, w, h] = truth_box(k, &view);
        let _ = writeln!(gt, "{x:.3},{y:.3},{w:.3},{h:.3}");
    }
    let [x, y, w, h] = truth_box(0, &view).map(|v| v as f32);
    let write = |name: &str, bytes: &[u8]| {
        let p = out.join(name);
        std::fs::write(&p, bytes).unwrap_or_else(|e| die(format!("{}: {e}", p.display())));
    };
    write("recording.slmr", &data);
    write("init_box.txt", format!("{x},{y},{w},{h}\n").as_bytes());
    write("groundtruth_rect.txt", gt.as_bytes());
    println!(
        "wrote {} ({frames} frames {WIDTH}x{HEIGHT} of the block preset, {} bytes), init_box.txt ({x},{y},{w},{h}), groundtruth_rect.txt",
        out.join("recording.slmr").display(),
        data.len()
    );
}
