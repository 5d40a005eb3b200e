//! Smoke firmware for slam-core on a Cortex-M7 (QEMU `mps2-an500`).
//!
//! Runs the same three stages as the host reference (`examples/smoke_reference.rs`, through
//! `slam_core::features::smoke`): render the 320x240 test pattern, build the default pyramid,
//! extract keypoints. It prints over semihosting:
//! - the timer calibration (`calibration_loop ...` and `calibration ...` lines),
//! - `keypoints=<N> checksum=0x<8 hex>`, the line the host reference must print identically,
//! - `render_instructions=<n>`, `pyramid_instructions=<n>` and `detect_instructions=<n>`,
//!
//! then exits QEMU with success; with failure on any error, panic or fault.
#![no_std]
#![no_main]

mod timer;

use cortex_m_rt::{entry, exception, ExceptionFrame};
use cortex_m_semihosting::{debug, hprintln};
use slam_core::features::smoke::{
    self, SmokeResult, SMOKE_CANDIDATES, SMOKE_IMAGE_BYTES, SMOKE_MAX_KEYPOINTS,
    SMOKE_PYRAMID_BYTES, SMOKE_SCRATCH_BYTES,
};
use slam_core::features::{Extractor, KeypointBuffer};

/// Instruction counts of the three stages.
struct StageInstructions {
    render: u64,
    pyramid: u64,
    detect: u64,
}

#[entry]
fn main() -> ! {
    // cortex-m-rt turns these into `&'static mut` references that only `main` holds.
    static mut IMAGE: [u8; SMOKE_IMAGE_BYTES] = [0; SMOKE_IMAGE_BYTES];
    static mut PYRAMID: [u8; SMOKE_PYRAMID_BYTES] = [0; SMOKE_PYRAMID_BYTES];
    static mut SCRATCH: [u8; SMOKE_SCRATCH_BYTES] = [0; SMOKE_SCRATCH_BYTES];
    static mut EXTRACTOR: Extractor<SMOKE_CANDIDATES> = Extractor::new();
    static mut KEYPOINTS: KeypointBuffer<SMOKE_MAX_KEYPOINTS> = KeypointBuffer::new();

    selftest();

    timer::start();
    let ipt = match calibrate() {
        Some(ipt) => ipt,
        None => fail(),
    };
    hprintln!(
        "buffers image_bytes={} pyramid_bytes={} scratch_bytes={} extractor_bytes={} keypoint_buffer_bytes={}",
        SMOKE_IMAGE_BYTES,
        SMOKE_PYRAMID_BYTES,
        SMOKE_SCRATCH_BYTES,
        core::mem::size_of::<Extractor<SMOKE_CANDIDATES>>(),
        core::mem::size_of::<KeypointBuffer<SMOKE_MAX_KEYPOINTS>>()
    );

    match run(IMAGE, PYRAMID, SCRATCH, EXTRACTOR, KEYPOINTS, ipt) {
        Ok((result, counts)) => {
            hprintln!(
                "keypoints={} checksum=0x{:08x}",
                result.keypoints,
                result.checksum
            );
            hprintln!("render_instructions={}", counts.render);
            hprintln!("pyramid_instructions={}", counts.pyramid);
            hprintln!("detect_instructions={}", counts.detect);
            debug::exit(debug::EXIT_SUCCESS);
            halt()
        }
        Err(e) => {
            hprintln!("firmware error: {}", e);
            fail()
        }
    }
}

/// The three smoke stages, each timed on its own.
fn run(
    image: &mut [u8],
    pyramid_storage: &mut [u8],
    scratch: &mut [u8],
    extractor: &mut Extractor<SMOKE_CANDIDATES>,
    out: &mut KeypointBuffer<SMOKE_MAX_KEYPOINTS>,
    instructions_per_tick: u32,
) -> Result<(SmokeResult, StageInstructions), slam_core::Error> {
    let ipt = u64::from(instructions_per_tick);
    let t0 = timer::now();
    smoke::render_image(image)?;
    let t1 = timer::now();
    let pyramid = smoke::build_pyramid(image, pyramid_storage)?;
    let t2 = timer::now();
    let result = smoke::detect(&pyramid, extractor, scratch, out)?;
    let t3 = timer::now();
    let counts = StageInstructions {
        render: u64::from(timer::ticks_between(t0, t1)) * ipt,
        pyramid: u64::from(timer::ticks_between(t1, t2)) * ipt,
        detect: u64::from(timer::ticks_between(t2, t3)) * ipt,
    };
    Ok((result, counts))
}

/// Calibrates the timer and prints the calibration; `None` when ticks do not grow linearly with
/// the instruction count (QEMU started without `-icount shift=0`, or real hardware).
fn calibrate() -> Option<u32> {
    let cal = timer::calibrate();
    let ipt = cal.instructions_per_tick;
    let mut max_dev: u64 = 0;
    for (&n, &t) in cal.iterations.iter().zip(cal.ticks.iter()) {
        let instructions = 2 * u64::from(n);
        let predicted = u64::from(t) * u64::from(ipt);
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
        "calibration timer=cmsdk_apb_timer0@0x40000000 instructions_per_tick={} max_deviation_instructions={}",
        ipt,
        max_dev
    );
    // Quantisation is one tick; allow two for the reads around the loop.
    if ipt == 0 || max_dev > 2 * u64::from(ipt) {
        hprintln!("firmware error: timer ticks are not linear in instructions (run QEMU with -icount shift=0)");
        return None;
    }
    Some(ipt)
}

/// Deliberate failures, so that CI can check that run.sh reports them.
fn selftest() {
    #[cfg(feature = "selftest-panic")]
    panic!("selftest-panic: deliberate panic");
    #[cfg(feature = "selftest-fault")]
    cortex_m::asm::udf();
    #[cfg(feature = "selftest-hang")]
    halt();
}

fn halt() -> ! {
    loop {
        cortex_m::asm::nop();
    }
}

fn fail() -> ! {
    debug::exit(debug::EXIT_FAILURE);
    halt()
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("firmware panic: {}", info);
    fail()
}

#[exception]
unsafe fn HardFault(ef: &ExceptionFrame) -> ! {
    hprintln!("firmware hard fault: {:?}", ef);
    fail()
}

#[exception]
unsafe fn DefaultHandler(irqn: i16) {
    hprintln!("firmware unexpected exception {}", irqn);
    fail()
}
