//! Instruction counting on QEMU through the CMSDK APB timer 0 of the mps2 boards.
//!
//! Under `-icount shift=0` QEMU advances its virtual clock by exactly 1 ns per guest instruction,
//! and every timer reads that clock. Timer 0 (`0x4000_0000`) is a 32-bit down-counter clocked by
//! the board's 25 MHz system clock, so one tick is 40 instructions and the counter wraps after
//! 2^32 ticks (about 1.7 * 10^11 instructions). [`calibrate`] measures the ticks-to-instructions
//! ratio at run time against a loop of known length instead of trusting that 40.
//!
//! On real silicon the same reads give 25 MHz timer ticks, not instructions; use DWT.CYCCNT
//! there (QEMU does not model it).

use core::arch::asm;
use core::ptr::{read_volatile, write_volatile};

const TIMER0_BASE: usize = 0x4000_0000;
const CTRL: *mut u32 = TIMER0_BASE as *mut u32;
const VALUE: *mut u32 = (TIMER0_BASE + 0x04) as *mut u32;
const RELOAD: *mut u32 = (TIMER0_BASE + 0x08) as *mut u32;

/// Starts timer 0 as a free-running 32-bit down-counter (no interrupt).
pub fn start() {
    // SAFETY: fixed MMIO addresses of the CMSDK APB timer 0 on every mps2 board; nothing else in
    // this firmware touches that peripheral.
    unsafe {
        write_volatile(CTRL, 0);
        write_volatile(RELOAD, u32::MAX);
        write_volatile(VALUE, u32::MAX);
        write_volatile(CTRL, 1); // ENABLE, internal clock, no interrupt
    }
}

/// The current counter value (counts down).
#[inline(always)]
pub fn now() -> u32 {
    // SAFETY: read of the timer's VALUE register, see `start`.
    unsafe { read_volatile(VALUE) }
}

/// Ticks elapsed between two [`now`] readings (the counter counts down and may wrap once).
#[inline(always)]
pub fn ticks_between(start: u32, end: u32) -> u32 {
    start.wrapping_sub(end)
}

/// Executes exactly `2 * n` instructions (`subs` + `bne` per iteration), for `n >= 1`.
#[inline(never)]
pub fn spin(n: u32) {
    let n = n.max(1);
    // SAFETY: a register-only countdown loop; touches no memory and no stack.
    unsafe {
        asm!(
            "2:",
            "subs {0}, {0}, #1",
            "bne 2b",
            inout(reg) n => _,
            options(nomem, nostack),
        );
    }
}

/// Ticks taken by `spin(n)`, timer reads included.
pub fn ticks_of_spin(n: u32) -> u32 {
    let t0 = now();
    spin(n);
    let t1 = now();
    ticks_between(t0, t1)
}

/// Result of [`calibrate`].
pub struct Calibration {
    /// Loop lengths measured (iterations of the 2-instruction loop).
    pub iterations: [u32; 3],
    /// Ticks measured for each loop length.
    pub ticks: [u32; 3],
    /// Instructions per timer tick, from the slope between the shortest and longest loop.
    pub instructions_per_tick: u32,
}

/// Measures the timer against loops of 10^4, 10^5 and 10^6 iterations (2 instructions each).
/// The slope between the first and last cancels the fixed cost of the reads and the call.
pub fn calibrate() -> Calibration {
    let iterations = [10_000u32, 100_000, 1_000_000];
    let mut ticks = [0u32; 3];
    for (t, &n) in ticks.iter_mut().zip(iterations.iter()) {
        *t = ticks_of_spin(n);
    }
    let d_instr = 2 * u64::from(iterations[2] - iterations[0]);
    let d_ticks = u64::from(ticks[2].saturating_sub(ticks[0])).max(1);
    // Rounded to the nearest integer; QEMU's ratio is an exact integer (1e9 / clock in Hz).
    let ipt = (d_instr + d_ticks / 2) / d_ticks;
    Calibration {
        iterations,
        ticks,
        instructions_per_tick: u32::try_from(ipt).unwrap_or(u32::MAX),
    }
}
