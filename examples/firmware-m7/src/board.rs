//! What both firmware binaries share besides the timer and the stack paint: the instruction
//! clock, the timer calibration, the deliberate failures of the self-tests, and the exit of
//! QEMU with failure on any error, panic or fault.

use cortex_m_rt::{exception, ExceptionFrame};
use cortex_m_semihosting::{debug, hprintln};
use slam_core::Clock;

use crate::timer;

/// A clock of instructions, read from timer 0 (`-icount shift=0`: 1 ns each).
pub struct InstructionClock {
    per_tick: u64,
    last: u32,
    total: u64,
}

impl InstructionClock {
    /// A clock from now, at `per_tick` instructions per timer tick (from [`calibrate`]).
    pub fn start(per_tick: u32) -> Self {
        Self {
            per_tick: u64::from(per_tick),
            last: timer::now(),
            total: 0,
        }
    }
}

impl Clock for InstructionClock {
    fn now_ns(&mut self) -> u64 {
        let v = timer::now();
        self.total += u64::from(timer::ticks_between(self.last, v)) * self.per_tick;
        self.last = v;
        self.total
    }
}

/// Calibrates the timer and prints the calibration; `None` when ticks do not grow linearly with
/// the instruction count (QEMU started without `-icount shift=0`, or real hardware).
pub fn calibrate() -> Option<u32> {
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
pub fn selftest() {
    #[cfg(feature = "selftest-panic")]
    panic!("selftest-panic: deliberate panic");
    #[cfg(feature = "selftest-fault")]
    cortex_m::asm::udf();
    #[cfg(feature = "selftest-hang")]
    halt();
}

/// Spins forever.
pub fn halt() -> ! {
    loop {
        cortex_m::asm::nop();
    }
}

/// Exits QEMU with failure.
pub fn fail() -> ! {
    debug::exit(debug::EXIT_FAILURE);
    halt()
}

/// Exits QEMU with success.
pub fn succeed() -> ! {
    debug::exit(debug::EXIT_SUCCESS);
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
