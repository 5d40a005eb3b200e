//! The slam-core object tracker on a Cortex-M7 (QEMU `mps2-an500`).
//!
//! Tracks one object, the textured block of the synthetic `block` preset, through the embedded
//! 320x240 gray recording (rendered by our synthetic renderer, see `build.rs`) with the
//! firmware-sized object tracker of `slam_core::object::embedded` (one object of at most 50
//! corners, the template re-detector), the same types and configuration the host reference
//! (`examples/object_firmware_reference.rs`) runs. No heap: one `static`
//! `EmbeddedObjectResources` (all zero bytes, in `.bss`) and the re-detector on `main`'s
//! stack (its configuration is not zero, so a `static` of it would be in `.data`). Frames are
//! lent in place from the recording in PSRAM (`MemorySource::gray_view`) to the tracker, an
//! `ObjectTracker<.., InPlace>`, which uses each as level 0 of its pyramid: no copy of a frame
//! in RAM. It is started on the recording's initial box after frame 0.
//! It prints over semihosting:
//!
//! - the timer calibration (`calibration_loop ...`, `calibration ...`);
//! - `buffers ...`: the static buffers;
//! - per frame, the line of `slam_core::conformance::ObjectReport` (state, box, angle, corner
//!   counts, fit, re-detections, checksum of the corners) followed by
//!   ` instructions=total,process,start` (`start` is 0 but on frame 0);
//! - `summary frames=.. tracked=.. lost=.. redetections=.. instructions_median=..
//!   instructions_max=.. stack_peak_bytes=..`;
//!
//! then exits QEMU with success; with failure on any error, panic or fault.
#![no_std]
#![no_main]

#[path = "../board.rs"]
mod board;
#[path = "../stack.rs"]
mod stack;
#[path = "../timer.rs"]
mod timer;

use board::{calibrate, fail, selftest, InstructionClock};
use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use slam_core::conformance::{median_max, object_corner_checksum, ObjectReport};
use slam_core::object::embedded::{
    embedded_object_config, EmbeddedObjectRedetector, EmbeddedObjectResources,
    EmbeddedObjectTracker, OBJECT_EMBEDDED_PIXEL_BYTES,
};
use slam_core::object::redetect::RedetectConfig;
use slam_core::object::{ObjectBox, ObjectState};
use slam_core::sensor::memory::MemorySource;
use slam_core::Clock;

mod recording {
    include!(concat!(env!("OUT_DIR"), "/object_recording.rs"));
}

/// Most frames the summary keeps instruction counts of.
const MAX_FRAMES: usize = 256;

#[entry]
fn main() -> ! {
    // cortex-m-rt turns these into `&'static mut` references that only `main` holds.
    static mut RESOURCES: EmbeddedObjectResources = EmbeddedObjectResources::new();
    static mut INSTRUCTIONS: [u64; MAX_FRAMES] = [0; MAX_FRAMES];

    stack::paint();
    selftest();
    timer::start();
    let Some(per_tick) = calibrate() else { fail() };
    hprintln!(
        "buffers object_pixel_bytes={} object_resources_bytes={} redetector_bytes={} tracker_bytes={} recording_bytes={}",
        OBJECT_EMBEDDED_PIXEL_BYTES,
        core::mem::size_of::<EmbeddedObjectResources>() - OBJECT_EMBEDDED_PIXEL_BYTES,
        core::mem::size_of::<EmbeddedObjectRedetector>(),
        core::mem::size_of::<EmbeddedObjectTracker<'static>>(),
        recording::RECORDING_BYTES
    );
    let mut redetector = EmbeddedObjectRedetector::new(RedetectConfig::DEFAULT);
    let detector = &mut redetector;
    let mut tracker = match EmbeddedObjectTracker::new(RESOURCES, embedded_object_config()) {
        Ok(t) => t,
        Err(e) => {
            hprintln!("firmware error: tracker: {}", e);
            fail()
        }
    };
    let source = match MemorySource::new(&recording::RECORDING) {
        Ok(s) => s,
        Err(e) => {
            hprintln!("firmware error: recording: {:?}", e);
            fail()
        }
    };
    let [x, y, w, h] = recording::INIT_BOX;
    let init = ObjectBox::new(x, y, w, h);
    let mut clock = InstructionClock::start(per_tick);
    let (mut frames, mut lost) = (0usize, 0usize);
    while let Some(frame) = source.gray_view(frames) {
        let t0 = clock.now_ns();
        if let Err(e) = tracker.process(frame, detector) {
            hprintln!("firmware error: frame {}: {}", frames, e);
            fail()
        }
        let t1 = clock.now_ns();
        let t2 = if frames == 0 {
            if let Err(e) = tracker.start(0, init, detector) {
                hprintln!("firmware error: frame 0: the initial box: {}", e);
                fail()
            }
            clock.now_ns()
        } else {
            t1
        };
        let total = t2 - t0;
        if let Some(slot) = INSTRUCTIONS.get_mut(frames) {
            *slot = total;
        }
        let Some(out) = tracker.output(0) else {
            hprintln!("firmware error: frame {}: no object 0", frames);
            fail()
        };
        let report = ObjectReport {
            index: frames,
            output: &out,
            corners_sum: object_corner_checksum(tracker.corners(0)),
        };
        hprintln!("{} instructions={},{},{}", report, total, t1 - t0, t2 - t1);
        if out.state == ObjectState::Lost {
            lost += 1;
        }
        frames += 1;
    }
    let redetections = tracker.output(0).map_or(0, |o| o.redetections);
    let (median, max) = median_max(&mut INSTRUCTIONS[..frames.min(MAX_FRAMES)]);
    hprintln!(
        "summary frames={} tracked={} lost={} redetections={} instructions_median={} instructions_max={} stack_peak_bytes={}",
        frames,
        frames - lost,
        lost,
        redetections,
        median,
        max,
        stack::peak_bytes()
    );
    if frames == 0 || frames != source.len() {
        hprintln!(
            "firmware error: {} of the recording's {} frames",
            frames,
            source.len()
        );
        fail()
    }
    board::succeed()
}
