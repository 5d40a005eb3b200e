//! Single instructions that portable `no_std` Rust does not reach on stable: the only
//! `unsafe` in the core, one `asm!` per function, each giving the bits of its portable twin.
//!
//! Without `std`, `f32::sqrt` is not available and nalgebra's square root is `libm`'s, which on
//! 32-bit ARM is a software routine of some 50 instructions; a Cortex-M4F or M7 has `VSQRT.F32`.
//! Both round correctly (IEEE 754), as the host's `sqrtss` does, so the firmware and the host
//! agree bit for bit; the firmware compares the two on its target before it tracks
//! (`conformance::arch_check`, feature `conformance`).
#![allow(unsafe_code)]

/// The square root of `x`, correctly rounded (IEEE 754): `VSQRT.F32` on ARM cores with a
/// floating-point unit, nalgebra's portable square root elsewhere.
#[inline]
pub fn sqrt_f32(x: f32) -> f32 {
    #[cfg(all(target_arch = "arm", target_feature = "fpregs"))]
    {
        let y: u32;
        // The value goes through a core register: rustc exposes no `vfp2` target feature on
        // these targets, which its `sreg` register class asks for, so `s0` is saved around
        // the instruction instead of being declared.
        // SAFETY: VSQRT.F32 reads and writes `s0` only, which is pushed before and popped
        // after (8 bytes of stack); it touches no other memory, and only FPSCR's cumulative
        // exception flags besides.
        unsafe {
            core::arch::asm!(
                "vpush {{s0}}",
                "vmov s0, {x}",
                "vsqrt.f32 s0, s0",
                "vmov {y}, s0",
                "vpop {{s0}}",
                x = in(reg) x.to_bits(),
                y = lateout(reg) y,
                options(pure, nomem, preserves_flags)
            );
        }
        f32::from_bits(y)
    }
    #[cfg(not(all(target_arch = "arm", target_feature = "fpregs")))]
    {
        portable_sqrt_f32(x)
    }
}

/// The portable square root (nalgebra's: `std`'s on a host, `libm`'s without `std`), which
/// [`sqrt_f32`] matches bit for bit.
#[inline]
pub fn portable_sqrt_f32(x: f32) -> f32 {
    nalgebra::ComplexField::sqrt(x)
}
