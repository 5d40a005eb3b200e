//! Instruction counting on QEMU through the generic timer's virtual counter `CNTVCT_EL0`.
//!
//! Under `-icount shift=0` QEMU advances its virtual clock by exactly 1 ns per guest
//! instruction, and the generic timer counts that clock at `CNTFRQ_EL0` (62.5 MHz on QEMU's
//! virt board: one tick per 16 instructions). The counter is 64 bits, so it does not wrap.
//! [`calibrate`] measures the ticks-to-instructions ratio at run time against a loop of known
//! length instead of trusting `CNTFRQ_EL0`.
//!
//! On real silicon the same reads give timer ticks, not instructions; use the PMU's
//! instruction counter (`PMEVCNTR<n>_EL0` with event 0x08) there.

use core::arch::asm;

/// The counter's frequency, Hz (`CNTFRQ_EL0`).
pub fn frequency() -> u64 {
    let f: u64;
    // SAFETY: read of a system register readable at EL1, without side effects.
    unsafe { asm!("mrs {}, cntfrq_el0", out(reg) f, options(nomem, nostack)) };
    f
}

/// The current counter value (`CNTVCT_EL0`; the `isb` keeps it after earlier instructions).
#[inline(always)]
pub fn now() -> u64 {
    let v: u64;
    // SAFETY: read of the virtual counter, accessible at EL1, without side effects.
    unsafe { asm!("isb", "mrs {}, cntvct_el0", out(reg) v, options(nomem, nostack)) };
    v
}

/// Executes exactly `2 * n` instructions (`subs` + `b.ne` per iteration), for `n >= 1`.
#[inline(never)]
pub fn spin(n: u64) {
    let n = n.max(1);
    // SAFETY: a register-only countdown loop; touches no memory and no stack.
    unsafe {
        asm!(
            "2:",
            "subs {0}, {0}, #1",
            "b.ne 2b",
            inout(reg) n => _,
            options(nomem, nostack),
        );
    }
}

/// Ticks taken by `spin(n)`, counter reads included.
pub fn ticks_of_spin(n: u64) -> u64 {
    let t0 = now();
    spin(n);
    now().wrapping_sub(t0)
}

/// Result of [`calibrate`].
pub struct Calibration {
    /// Loop lengths measured (iterations of the 2-instruction loop).
    pub iterations: [u64; 3],
    /// Ticks measured for each loop length.
    pub ticks: [u64; 3],
    /// Instructions per tick, from the slope between the shortest and longest loop.
    pub instructions_per_tick: u64,
}

/// Measures the counter against loops of 10^4, 10^5 and 10^6 iterations (2 instructions
/// each). The slope between the first and last cancels the fixed cost of the reads and call.
pub fn calibrate() -> Calibration {
    let iterations = [10_000u64, 100_000, 1_000_000];
    let mut ticks = [0u64; 3];
    for (t, &n) in ticks.iter_mut().zip(iterations.iter()) {
        *t = ticks_of_spin(n);
    }
    let d_instr = 2 * (iterations[2] - iterations[0]);
    let d_ticks = ticks[2].saturating_sub(ticks[0]).max(1);
    // Rounded to the nearest integer; QEMU's ratio is an exact integer (1e9 / CNTFRQ).
    let ipt = (d_instr + d_ticks / 2) / d_ticks;
    Calibration {
        iterations,
        ticks,
        instructions_per_tick: ipt,
    }
}

/// A clock of instructions for the tracker's stage times (`-icount shift=0`: 1 ns each).
pub struct InstructionClock {
    per_tick: u64,
    start: u64,
}

impl InstructionClock {
    /// A clock from now, at `per_tick` instructions per tick (from [`calibrate`]).
    pub fn start(per_tick: u64) -> Self {
        Self {
            per_tick,
            start: now(),
        }
    }
}

impl slam_core::Clock for InstructionClock {
    fn now_ns(&mut self) -> u64 {
        now().wrapping_sub(self.start) * self.per_tick
    }
}
