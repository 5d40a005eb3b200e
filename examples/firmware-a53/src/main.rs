//! The slam-core tracker on a Cortex-A53 (QEMU `virt`, bare metal, EL1, MMU off).
//!
//! Tracks the embedded 640x480 RGB-D recording (rendered by our synthetic renderer, see
//! `build.rs`) with the host's tracker: `slam_core::Tracker` with the capacities of the
//! `platform` crate's `HostTracker` (1000 points per keyframe, 8 keyframes, 4096 extractor
//! candidates) and `TrackerConfig::new(640, 480)`, its defaults. Frames are lent in place from
//! the recording (`MemorySource`'s `LendingFrameSource`) to the tracker, which reads them as
//! level 0 of its pyramids (`InPlace`: the same arithmetic as the host's copying tracker). All
//! memory is `static` (no heap): one `TrackerResources` in `.bss`. It prints over semihosting:
//!
//! - the counter calibration (`calibration_loop ...`, `calibration ...`);
//! - `buffers ...`: the static buffers;
//! - per frame, the line of `slam_core::conformance::FrameReport` (state, pose, counts,
//!   checksums) followed by ` instructions=total,pyramid,flow,cull,voting,ransac,pnp,keyframe`
//!   (voting: the dynamic prior and the triangle votes; ransac: the RANSAC on F and the
//!   epipolar filter);
//! - `summary frames=.. tracked=.. lost=.. instructions_median=.. instructions_max=..`;
//!
//! then exits QEMU with status 0; with 1 on any error, panic or exception.
#![no_std]
#![no_main]

mod boot;
mod semihosting;
mod timer;

use slam_core::config::{PyramidConfig, DEFAULT_PYRAMID_LEVELS, DEFAULT_PYRAMID_SCALE};
use slam_core::conformance::{median_max, FrameReport};
use slam_core::sensor::memory::MemorySource;
use slam_core::tracking::tracker_pixel_bytes;
use slam_core::{
    Clock, InPlace, LendingFrameSource, PinholeCamera, Tracker, TrackerConfig, TrackerResources,
    TrackingState,
};
use timer::InstructionClock;

mod recording {
    include!(concat!(env!("OUT_DIR"), "/recording.rs"));
}

/// Frame width, pixels.
const WIDTH: usize = 640;
/// Frame height, pixels.
const HEIGHT: usize = 480;
/// Points per keyframe: `platform::run::HOST_MAX_POINTS`.
const MAX_POINTS: usize = 1000;
/// Keyframes kept for relocalisation: `platform::run::HOST_KEYFRAMES`.
const KEYFRAMES: usize = 8;
/// Extractor candidates: `platform::run::HOST_CANDIDATES`.
const CANDIDATES: usize = 4096;
/// The default pyramid of `TrackerConfig::new` (4 levels at 0.6).
const PYRAMID: PyramidConfig = PyramidConfig {
    levels: DEFAULT_PYRAMID_LEVELS,
    scale: DEFAULT_PYRAMID_SCALE,
};
/// Pixel storage of a tracker reading 640x480 frames in place.
const PIXEL_BYTES: usize = tracker_pixel_bytes::<InPlace>(WIDTH, HEIGHT, &PYRAMID);

/// Every buffer of the tracker.
type Resources = TrackerResources<MAX_POINTS, KEYFRAMES, CANDIDATES, [u8; PIXEL_BYTES]>;
/// The tracker: the host's capacities, frames read in place.
type A53Tracker<'r> = Tracker<'r, MAX_POINTS, KEYFRAMES, CANDIDATES, InPlace>;

/// Most frames the summary keeps instruction counts of.
const MAX_FRAMES: usize = 256;

/// The tracker's buffers (all zero bytes: `.bss`).
static mut RESOURCES: Resources = Resources::new();

/// Exits QEMU with failure after printing `what`.
fn fail(what: core::fmt::Arguments<'_>) -> ! {
    hprintln!("firmware error: {}", what);
    semihosting::exit(1)
}

/// Calibrates the counter and prints the calibration; fails when ticks do not grow linearly
/// with the instruction count (QEMU started without `-icount shift=0`, or real hardware).
fn calibrate() -> u64 {
    let cal = timer::calibrate();
    let ipt = cal.instructions_per_tick;
    let mut max_dev: u64 = 0;
    for (&n, &t) in cal.iterations.iter().zip(cal.ticks.iter()) {
        let instructions = 2 * n;
        let predicted = t * ipt;
        max_dev = max_dev.max(predicted.abs_diff(instructions));
        hprintln!(
            "calibration_loop iterations={} instructions={} ticks={} ticks_x_ipt={}",
            n,
            instructions,
            t,
            predicted
        );
    }
    hprintln!(
        "calibration timer=cntvct_el0 cntfrq_hz={} instructions_per_tick={} max_deviation_instructions={}",
        timer::frequency(),
        ipt,
        max_dev
    );
    // Quantisation is one tick; allow two for the reads around the loop.
    if ipt == 0 || max_dev > 2 * ipt {
        fail(format_args!(
            "counter ticks are not linear in instructions (run QEMU with -icount shift=0)"
        ));
    }
    ipt
}

/// The Rust entry, called once by `_start` (`boot.rs`).
extern "C" fn main() -> ! {
    #[cfg(feature = "selftest-panic")]
    panic!("selftest-panic: deliberate panic");
    #[cfg(feature = "selftest-fault")]
    boot::udf();

    // SAFETY: `main` runs once, on the only core, with no interrupts enabled; this is the only
    // reference to RESOURCES ever made.
    let resources: &'static mut Resources = unsafe { &mut *core::ptr::addr_of_mut!(RESOURCES) };
    let mut instructions = [0u64; MAX_FRAMES];

    let per_tick = calibrate();
    hprintln!(
        "buffers tracker_pixel_bytes={} tracker_resources_bytes={} tracker_bytes={} recording_bytes={}",
        PIXEL_BYTES,
        core::mem::size_of::<Resources>() - PIXEL_BYTES,
        core::mem::size_of::<A53Tracker<'static>>(),
        recording::RECORDING_BYTES
    );
    let [fx, fy, cx, cy] = recording::CAMERA;
    let camera = PinholeCamera::new(fx, fy, cx, cy);
    let config = TrackerConfig::new(WIDTH, HEIGHT);
    let mut tracker = match A53Tracker::new(resources, config, camera) {
        Ok(t) => t,
        Err(e) => fail(format_args!("tracker: {}", e)),
    };
    let mut source = match MemorySource::new(&recording::RECORDING) {
        Ok(s) => s,
        Err(e) => fail(format_args!("recording: {:?}", e)),
    };
    let mut clock = InstructionClock::start(per_tick);
    let (mut frames, mut lost) = (0usize, 0usize);
    loop {
        let frame = match source.lend_frame() {
            Ok(Some((_, frame))) => frame,
            Ok(None) => break,
            Err(e) => fail(format_args!("frame {}: {:?}", frames, e)),
        };
        let t0 = clock.now_ns();
        let out = match tracker.process(frame, &mut clock) {
            Ok(o) => o,
            Err(e) => fail(format_args!("frame {}: {}", frames, e)),
        };
        let total = clock.now_ns() - t0;
        if let Some(slot) = instructions.get_mut(frames) {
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
    let (median, max) = median_max(&mut instructions[..frames.min(MAX_FRAMES)]);
    hprintln!(
        "summary frames={} tracked={} lost={} instructions_median={} instructions_max={}",
        frames,
        frames - lost,
        lost,
        median,
        max
    );
    if frames == 0 {
        fail(format_args!("the recording has no frames"));
    }
    semihosting::exit(0)
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("firmware panic: {}", info);
    semihosting::exit(1)
}
