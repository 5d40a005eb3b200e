//! The slam-core tracker and back end on a Cortex-M7 (QEMU `mps2-an500`).
//!
//! Tracks the embedded 320x240 RGB-D recording of `firmware-m7` (rendered by our synthetic
//! renderer, see `build.rs`) with the same firmware-sized tracker
//! (`slam_core::tracking::embedded`), and runs the firmware-sized back end of
//! `slam_core::backend::embedded` beside it: a keyframe map whose keyframes share landmarks
//! and a local bundle adjustment of the newest keyframe's window
//! (`BackendMode::LocalBundleAdjustment`), driven as the host's `slam run` drives it:
//! `Backend::frame_done` after every frame, `Backend::keyframe_made` after a frame that made a
//! keyframe. No loop closing: 30 frames (one second) revisit no place, and a loop is at least
//! 300 frames back (`LoopConfig`). The same types and configuration as the host reference
//! (`examples/backend_firmware_reference.rs`). No heap: one `static EmbeddedResources` and one
//! `static EmbeddedBackendResources` (both all zero bytes, in `.bss`). It prints over
//! semihosting:
//!
//! - the timer calibration (`calibration_loop ...`, `calibration ...`);
//! - `buffers ...`: the static buffers and the map's records;
//! - per frame, the line of `slam_core::conformance::FrameReport` followed by
//!   ` instructions=total,tracker,backend` (`backend`: `frame_done`, and `keyframe_made` on a
//!   keyframe);
//! - after a frame that made a keyframe, the line of
//!   `slam_core::conformance::BackendKeyframeReport` followed by
//!   ` instructions=total,association,insert,local_ba,write_back` (of `keyframe_made`);
//! - the map at the end (`MapReport`, then one `MapKeyframeLine` per keyframe);
//! - `summary frames=.. tracked=.. lost=.. keyframes=.. instructions_median=..
//!   instructions_max=.. tracker_instructions_median=.. keyframe_instructions_median=..
//!   keyframe_instructions_max=.. local_ba_instructions_max=.. landmarks=.. observations=..
//!   retired=.. stack_peak_bytes=..` (`instructions_*` per frame, tracker and back end);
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
use slam_core::backend::embedded::{
    embedded_backend_config, EmbeddedBackend, EmbeddedBackendResources, EmbeddedBackendScratch,
    EMBEDDED_MAP_BYTES, EMBEDDED_MAP_KEYFRAMES, EMBEDDED_MAP_LANDMARKS, EMBEDDED_MAP_OBSERVATIONS,
};
use slam_core::backend::embedded::{
    EMBEDDED_BA_LANDMARKS, EMBEDDED_BA_OBSERVATIONS, EMBEDDED_BA_POSES,
};
use slam_core::conformance::{
    median_max, BackendKeyframeReport, FrameReport, MapKeyframeLine, MapReport,
};
use slam_core::map::keyframe_map::{KeyframeRecord, Landmark, MapObservation};
use slam_core::optim::bundle::LocalBundle;
use slam_core::sensor::memory::MemorySource;
use slam_core::tracking::embedded::{
    embedded_config, EmbeddedResources, EmbeddedTracker, EMBEDDED_PIXEL_BYTES,
};
use slam_core::{Clock, LendingFrameSource, PinholeCamera, TrackingState};

mod recording {
    include!(concat!(env!("OUT_DIR"), "/recording.rs"));
}

/// The local bundle adjustment inside the back end's scratch.
type EmbeddedLocalBundle =
    LocalBundle<EMBEDDED_BA_POSES, EMBEDDED_BA_LANDMARKS, EMBEDDED_BA_OBSERVATIONS>;

/// Most frames the summary keeps instruction counts of.
const MAX_FRAMES: usize = 256;
/// Most keyframes the summary keeps instruction counts of.
const MAX_KEYFRAMES: usize = 64;

#[entry]
fn main() -> ! {
    // cortex-m-rt turns these into `&'static mut` references that only `main` holds.
    static mut RESOURCES: EmbeddedResources = EmbeddedResources::new();
    static mut BACKEND: EmbeddedBackendResources = EmbeddedBackendResources::new();
    static mut INSTRUCTIONS: [u64; MAX_FRAMES] = [0; MAX_FRAMES];
    static mut TRACKER_INSTRUCTIONS: [u64; MAX_FRAMES] = [0; MAX_FRAMES];
    static mut KEYFRAME_INSTRUCTIONS: [u64; MAX_KEYFRAMES] = [0; MAX_KEYFRAMES];

    stack::paint();
    selftest();
    timer::start();
    let Some(per_tick) = calibrate() else { fail() };
    hprintln!(
        "buffers tracker_pixel_bytes={} tracker_resources_bytes={} tracker_bytes={} backend_resources_bytes={} map_bytes={} backend_scratch_bytes={} local_bundle_bytes={} backend_bytes={} keyframe_record_bytes={} landmark_bytes={} observation_bytes={} map_keyframes={} map_landmarks={} map_observations={} recording_bytes={}",
        EMBEDDED_PIXEL_BYTES,
        core::mem::size_of::<EmbeddedResources>() - EMBEDDED_PIXEL_BYTES,
        core::mem::size_of::<EmbeddedTracker<'static>>(),
        core::mem::size_of::<EmbeddedBackendResources>(),
        EMBEDDED_MAP_BYTES,
        core::mem::size_of::<EmbeddedBackendScratch>(),
        core::mem::size_of::<EmbeddedLocalBundle>(),
        core::mem::size_of::<EmbeddedBackend<'static>>(),
        core::mem::size_of::<KeyframeRecord>(),
        core::mem::size_of::<Landmark>(),
        core::mem::size_of::<MapObservation>(),
        EMBEDDED_MAP_KEYFRAMES,
        EMBEDDED_MAP_LANDMARKS,
        EMBEDDED_MAP_OBSERVATIONS,
        recording::RECORDING_BYTES
    );
    let [fx, fy, cx, cy] = recording::CAMERA;
    let camera = PinholeCamera::new(fx, fy, cx, cy);
    let mut tracker = match EmbeddedTracker::new(RESOURCES, embedded_config(), camera) {
        Ok(t) => t,
        Err(e) => {
            hprintln!("firmware error: tracker: {}", e);
            fail()
        }
    };
    let mut backend = match BACKEND.backend(embedded_backend_config()) {
        Ok(b) => b,
        Err(e) => {
            hprintln!("firmware error: back end: {}", e);
            fail()
        }
    };
    let mut source = match MemorySource::new(&recording::RECORDING) {
        Ok(s) => s,
        Err(e) => {
            hprintln!("firmware error: recording: {:?}", e);
            fail()
        }
    };
    let mut clock = InstructionClock::start(per_tick);
    let (mut frames, mut lost, mut keyframes) = (0usize, 0usize, 0usize);
    let mut local_ba_max = 0u64;
    loop {
        let frame = match source.lend_frame() {
            Ok(Some((_, frame))) => frame,
            Ok(None) => break,
            Err(e) => {
                hprintln!("firmware error: frame {}: {:?}", frames, e);
                fail()
            }
        };
        let t0 = clock.now_ns();
        let out = match tracker.process(frame, &mut clock) {
            Ok(o) => o,
            Err(e) => {
                hprintln!("firmware error: frame {}: {}", frames, e);
                fail()
            }
        };
        let t1 = clock.now_ns();
        backend.frame_done(&tracker);
        let report = if out.keyframe {
            match backend.keyframe_made_timed(&mut tracker, &mut clock) {
                Ok(r) => Some(r),
                Err(e) => {
                    hprintln!("firmware error: frame {}: back end: {}", frames, e);
                    fail()
                }
            }
        } else {
            None
        };
        let t2 = clock.now_ns();
        if let Some(slot) = INSTRUCTIONS.get_mut(frames) {
            *slot = t2 - t0;
        }
        if let Some(slot) = TRACKER_INSTRUCTIONS.get_mut(frames) {
            *slot = t1 - t0;
        }
        let line = FrameReport {
            index: frames,
            output: &out,
            checksums: tracker.checksums(),
        };
        hprintln!("{} instructions={},{},{}", line, t2 - t0, t1 - t0, t2 - t1);
        if let Some(r) = &report {
            let t = r.times;
            let total = t.association_ns + t.insert_ns + t.local_ba_ns + t.write_back_ns;
            if let Some(slot) = KEYFRAME_INSTRUCTIONS.get_mut(keyframes) {
                *slot = total;
            }
            local_ba_max = local_ba_max.max(t.local_ba_ns);
            keyframes += 1;
            let line = BackendKeyframeReport {
                index: frames,
                report: r,
                map: backend.map(),
            };
            hprintln!(
                "{} instructions={},{},{},{},{}",
                line,
                total,
                t.association_ns,
                t.insert_ns,
                t.local_ba_ns,
                t.write_back_ns
            );
        }
        if out.state == TrackingState::Lost {
            lost += 1;
        }
        frames += 1;
    }
    let map = backend.map();
    hprintln!("{}", MapReport { map });
    for k in map.keyframes() {
        hprintln!("{}", MapKeyframeLine { keyframe: k });
    }
    let n = frames.min(MAX_FRAMES);
    let (median, max) = median_max(&mut INSTRUCTIONS[..n]);
    let (tracker_median, _) = median_max(&mut TRACKER_INSTRUCTIONS[..n]);
    let (kf_median, kf_max) =
        median_max(&mut KEYFRAME_INSTRUCTIONS[..keyframes.min(MAX_KEYFRAMES)]);
    hprintln!(
        "summary frames={} tracked={} lost={} keyframes={} instructions_median={} instructions_max={} tracker_instructions_median={} keyframe_instructions_median={} keyframe_instructions_max={} local_ba_instructions_max={} landmarks={} observations={} retired={} stack_peak_bytes={}",
        frames,
        frames - lost,
        lost,
        keyframes,
        median,
        max,
        tracker_median,
        kf_median,
        kf_max,
        local_ba_max,
        map.landmark_count(),
        map.observation_count(),
        map.stats().keyframes_retired,
        stack::peak_bytes()
    );
    if frames == 0 || keyframes == 0 {
        hprintln!(
            "firmware error: {} frames, {} keyframes: nothing for the back end",
            frames,
            keyframes
        );
        fail()
    }
    board::succeed()
}
