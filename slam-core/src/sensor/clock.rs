//! The board's clock, read around each tracker stage for its timing.

/// A monotonic clock for per-stage timing. The core cannot read a clock itself: a host passes
/// one built on `std::time::Instant`, firmware one built on a hardware timer (or, under QEMU
/// with `-icount shift=0`, one that counts instructions).
pub trait Clock {
    /// Nanoseconds since an arbitrary origin.
    fn now_ns(&mut self) -> u64;
}

/// A clock that always reads 0: no timing, and no cost.
#[derive(Debug, Clone, Copy, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct NoClock;

impl Clock for NoClock {
    fn now_ns(&mut self) -> u64 {
        0
    }
}
