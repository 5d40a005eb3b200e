//! The slam-core tracker on a Cortex-M7 (QEMU `mps2-an500`).
//!
//! Tracks the embedded 320x240 RGB-D recording (rendered by our synthetic renderer, see
//! `build.rs`) with the firmware-sized tracker of `slam_core::tracking::embedded`, the same
//! type and configuration the host reference (`examples/firmware_reference.rs`) runs. All
//! memory is `static` (no heap): one `EmbeddedResources`. Frames are lent in place from the
//! recording through the `LendingFrameSource` trait of
//! `slam_core::sensor::memory::MemorySource`, the in-memory implementation of the frame-source
//! traits a camera driver implements. It prints over semihosting:
//!
//! - the timer calibration (`calibration_loop ...`, `calibration ...`);
//! - `buffers ...`: the static buffers;
//! - per frame, the line of `slam_core::conformance::FrameReport` (state, pose, counts,
//!   checksums of the pyramid, keypoints and tracked positions) followed by
//!   ` instructions=total,pyramid,flow,cull,voting,ransac,pnp,keyframe`
//!   (voting: the dynamic prior and the triangle votes; ransac: the RANSAC on F and the
//!   epipolar filter);
//! - `summary frames=.. tracked=.. lost=.. instructions_median=.. instructions_max=..
//!   stack_peak_bytes=..`;
//!
//! then exits QEMU with success; with failure on any error, panic or fault.
#![no_std]
#![no_main]

mod board;
#[cfg(feature = "profile")]
mod profile;
mod stack;
mod timer;

use board::{calibrate, fail, selftest, InstructionClock};
use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use slam_core::conformance::{median_max, FrameReport};
use slam_core::sensor::memory::MemorySource;
use slam_core::tracking::embedded::{
    embedded_config, EmbeddedResources, EmbeddedTracker, EMBEDDED_PIXEL_BYTES,
};
use slam_core::{Clock, LendingFrameSource, PinholeCamera, TrackingState};

mod recording {
    include!(concat!(env!("OUT_DIR"), "/recording.rs"));
}

/// Most frames the summary keeps instruction counts of.
const MAX_FRAMES: usize = 256;

#[entry]
fn main() -> ! {
    // cortex-m-rt turns these into `&'static mut` references that only `main` holds.
    static mut RESOURCES: EmbeddedResources = EmbeddedResources::new();
    static mut INSTRUCTIONS: [u64; MAX_FRAMES] = [0; MAX_FRAMES];

    stack::paint();
    selftest();
    match slam_core::conformance::arch_check::check_sqrt() {
        Ok(n) => hprintln!(
            "arch sqrt_f32: {} values, bit for bit the portable square root",
            n
        ),
        Err((x, a, b)) => {
            hprintln!(
                "firmware error: arch sqrt_f32({}) = {:#x}, the portable square root gives {:#x}",
                x,
                a,
                b
            );
            fail()
        }
    }
    timer::start();
    let Some(per_tick) = calibrate() else { fail() };
    hprintln!(
        "buffers tracker_pixel_bytes={} tracker_resources_bytes={} tracker_bytes={} recording_bytes={}",
        EMBEDDED_PIXEL_BYTES,
        core::mem::size_of::<EmbeddedResources>() - EMBEDDED_PIXEL_BYTES,
        core::mem::size_of::<EmbeddedTracker<'static>>(),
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
    let mut source = match MemorySource::new(&recording::RECORDING) {
        Ok(s) => s,
        Err(e) => {
            hprintln!("firmware error: recording: {:?}", e);
            fail()
        }
    };
    let mut clock = InstructionClock::start(per_tick);
    #[cfg(feature = "profile")]
    profile::run(&source, &mut clock, &[0, 11, 23]);
    let (mut frames, mut lost) = (0usize, 0usize);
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
        let total = clock.now_ns() - t0;
        if let Some(slot) = INSTRUCTIONS.get_mut(frames) {
            *slot = total;
        }
        let t = out.times;
        let report = FrameReport {
            index: frames,
            output: &out,
            checksums: tracker.checksums(),
        };
        hprintln!(
            "{} instructions={},{},{},{},{},{},{},{}",
            report,
            total,
            t.pyramid_ns,
            t.flow_ns,
            t.cull_ns,
            t.voting_ns,
            t.ransac_ns,
            t.pnp_ns,
            t.keyframe_ns
        );
        if out.state == TrackingState::Lost {
            lost += 1;
        }
        frames += 1;
    }
    let (median, max) = median_max(&mut INSTRUCTIONS[..frames.min(MAX_FRAMES)]);
    hprintln!(
        "summary frames={} tracked={} lost={} instructions_median={} instructions_max={} stack_peak_bytes={}",
        frames,
        frames - lost,
        lost,
        median,
        max,
        stack::peak_bytes()
    );
    if frames == 0 {
        hprintln!("firmware error: the recording has no frames");
        fail()
    }
    board::succeed()
}
