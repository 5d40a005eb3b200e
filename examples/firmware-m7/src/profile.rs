//! Per-step instruction counts of the pyramid and keyframe stages on frames 0, 11 and 23 of the
//! recording (feature `profile`, not built by default): pyramid build, FAST per level, the
//! whole extraction, orientation of the kept keypoints, BRIEF. Prints `profile ...` lines.
//!
//! It also samples the program counter every [`SAMPLE_PERIOD`] instructions (SysTick) while
//! those steps run and prints `pcprof ADDR COUNT` for every 16-byte block of code that was
//! hit; `examples/firmware-m7/pcprof.py` turns them into a profile by function and line.

use cortex_m_semihosting::hprintln;
use slam_core::config::CornerRanking;
use slam_core::features::brief::describe;
use slam_core::features::fast;
use slam_core::features::orientation::intensity_centroid_angle;
use slam_core::features::{Extractor, KeypointBuffer};
use slam_core::image::pyramid::level_scale_q16;
use slam_core::image::{pyramid_storage_bytes, Pyramid};
use slam_core::sensor::memory::MemorySource;
use slam_core::sensor::Clock;
use slam_core::tracking::embedded::{
    embedded_config, EMBEDDED_CANDIDATES, EMBEDDED_HEIGHT, EMBEDDED_MAX_POINTS, EMBEDDED_PYRAMID,
    EMBEDDED_WIDTH,
};

const PYR: usize = pyramid_storage_bytes(
    EMBEDDED_WIDTH,
    EMBEDDED_HEIGHT,
    EMBEDDED_PYRAMID.levels,
    EMBEDDED_PYRAMID.scale,
);

/// Instructions between two samples of the program counter (a multiple of 40, the
/// instructions per SysTick tick at 25 MHz under `-icount shift=0`).
const SAMPLE_PERIOD: u32 = 1000;
/// Code covered by the histogram (from address 0), in 16-byte blocks.
const BLOCKS: usize = 0x4_0000 / 16;
/// Samples per 16-byte block of code.
static mut HISTOGRAM: [u32; BLOCKS] = [0; BLOCKS];

core::arch::global_asm!(
    ".section .text.SysTick,\"ax\",%progbits",
    ".global SysTick",
    ".type SysTick,%function",
    ".thumb_func",
    "SysTick:",
    "mrs r0, msp",
    "b {sample}",
    sample = sym sample,
);

/// The SysTick handler's body: `frame` is the exception frame (the interrupted PC at word 6).
extern "C" fn sample(frame: *const u32) {
    // SAFETY: `frame` is the main stack pointer at exception entry, which points at the
    // hardware-stacked frame (r0-r3, r12, lr, pc, xpsr); only this handler touches HISTOGRAM
    // while sampling runs.
    unsafe {
        let pc = frame.add(6).read_volatile() as usize;
        #[allow(static_mut_refs)]
        if let Some(h) = HISTOGRAM.get_mut(pc / 16) {
            *h += 1;
        }
    }
}

const SYST_CSR: *mut u32 = 0xE000_E010 as *mut u32;
const SYST_RVR: *mut u32 = 0xE000_E014 as *mut u32;
const SYST_CVR: *mut u32 = 0xE000_E018 as *mut u32;

fn sampling(on: bool) {
    // SAFETY: the SysTick registers of the Cortex-M7; nothing else uses SysTick.
    unsafe {
        if on {
            SYST_RVR.write_volatile(SAMPLE_PERIOD / 40 - 1);
            SYST_CVR.write_volatile(0);
            SYST_CSR.write_volatile(0b111); // processor clock, interrupt, enable
        } else {
            SYST_CSR.write_volatile(0);
        }
    }
}

/// Runs the profile over `frames`, then prints the program-counter histogram.
pub fn run(source: &MemorySource<'_>, clock: &mut impl Clock, frames: &[usize]) {
    sampling(true);
    run_steps(source, clock, frames);
    sampling(false);
    hprintln!("pcprof period={}", SAMPLE_PERIOD);
    // SAFETY: sampling is off, so the handler no longer runs.
    #[allow(static_mut_refs)]
    for (i, &n) in unsafe { HISTOGRAM.iter() }.enumerate() {
        if n > 0 {
            hprintln!("pcprof {:#x} {}", i * 16, n);
        }
    }
}

fn run_steps(source: &MemorySource<'_>, clock: &mut impl Clock, frames: &[usize]) {
    static mut STORAGE: [u8; PYR] = [0; PYR];
    static mut SCRATCH: [u8; 4 * EMBEDDED_WIDTH] = [0; 4 * EMBEDDED_WIDTH];
    static mut EXTRACTOR: Extractor<EMBEDDED_CANDIDATES> = Extractor::new();
    static mut KEYPOINTS: KeypointBuffer<EMBEDDED_MAX_POINTS> =
        KeypointBuffer::<EMBEDDED_MAX_POINTS>::new();
    // SAFETY: called once from main, single core, no interrupts use these.
    #[allow(static_mut_refs)]
    let (storage, scratch, extractor, keypoints) =
        unsafe { (&mut STORAGE, &mut SCRATCH, &mut EXTRACTOR, &mut KEYPOINTS) };
    let cfg = embedded_config();
    for &f in frames {
        let Some(img) = source.gray_view(f) else {
            continue;
        };
        let t0 = clock.now_ns();
        let Ok(pyr) = Pyramid::build(&img, &cfg.pyramid, storage) else {
            hprintln!("profile error: pyramid");
            return;
        };
        let t1 = clock.now_ns();
        hprintln!("profile frame={} pyramid={}", f, t1 - t0);
        let mut fcfg = cfg.extractor.fast;
        fcfg.border_px = fcfg.border_px.max(cfg.extractor.orientation_radius_px + 1);
        let _ = CornerRanking::FastScore;
        let mut fast_total = 0;
        for l in 0..pyr.levels() {
            let Some(level) = pyr.level(l) else { continue };
            let a = clock.now_ns();
            let n = fast::detect(&level, &fcfg, scratch, |_| {}).unwrap_or(0);
            let b = clock.now_ns();
            fast_total += b - a;
            hprintln!(
                "profile frame={} fast_level={} corners={} instructions={}",
                f,
                l,
                n,
                b - a
            );
        }
        let a = clock.now_ns();
        let stats = extractor.extract(&pyr, &cfg.extractor, scratch, keypoints);
        let b = clock.now_ns();
        hprintln!(
            "profile frame={} extract={} fast_sum={} rest={} stats={:?}",
            f,
            b - a,
            fast_total,
            (b - a).saturating_sub(fast_total),
            stats
        );
        let a = clock.now_ns();
        let mut n = 0;
        for k in keypoints.iter() {
            let l = usize::from(k.level);
            let Some(level) = pyr.level(l) else { continue };
            let s = level_scale_q16(pyr.scale(), l);
            let (x, y) = (coord(s, k.x.to_bits()), coord(s, k.y.to_bits()));
            if intensity_centroid_angle(&level, x, y, cfg.extractor.orientation_radius_px).is_some()
            {
                n += 1;
            }
        }
        let b = clock.now_ns();
        hprintln!("profile frame={} orientation={} n={}", f, b - a, n);
        let a = clock.now_ns();
        let mut n = 0;
        for k in keypoints.iter() {
            let l = usize::from(k.level);
            let Some(level) = pyr.level(l) else { continue };
            let s = level_scale_q16(pyr.scale(), l);
            let (x, y) = (coord(s, k.x.to_bits()), coord(s, k.y.to_bits()));
            if describe(&level, x, y, k.angle).is_some() {
                n += 1;
            }
        }
        let b = clock.now_ns();
        hprintln!("profile frame={} brief={} n={}", f, b - a, n);
    }
}

fn coord(s: u32, bits: i32) -> usize {
    let q = (((i64::from(bits) + 32_768) * i64::from(s)) >> 16) - 32_768;
    usize::try_from((q + 32_768) >> 16).unwrap_or(0)
}
