//! The entry point and the exception vectors, the only assembly besides the semihosting call
//! and the timer reads.
//!
//! QEMU starts the ELF at `_start` in EL1 with the MMU and caches off. `_start` sets the stack
//! pointer to `__stack_top` (`link.x`), zeroes `.bss` (`__bss_start..__bss_end`, 16-byte
//! aligned), enables FP/SIMD at EL1 and EL0 (`CPACR_EL1.FPEN = 0b11`: the tracker's code
//! uses floating point and NEON, which trap until then), installs [`VECTORS`] and branches to
//! the Rust `main`. Any exception (there are no interrupts enabled, so a synchronous one: an
//! undefined instruction, an abort) reaches [`exception`], which prints the syndrome and exits
//! QEMU with failure.

use core::arch::{asm, global_asm};

use crate::semihosting;

global_asm!(
    r#"
    .section .text.boot, "ax"
    .global _start
_start:
    ldr x0, =__stack_top
    mov sp, x0
    ldr x0, =__bss_start
    ldr x1, =__bss_end
1:  cmp x0, x1
    b.hs 2f
    stp xzr, xzr, [x0], #16
    b 1b
2:  mov x0, #(3 << 20)
    msr cpacr_el1, x0
    isb
    ldr x0, =__vectors
    msr vbar_el1, x0
    isb
    bl {main}
3:  wfe
    b 3b

    // 16 entries of 0x80 bytes (current EL with SP_EL0 / SP_ELx, lower EL AArch64 / AArch32;
    // synchronous, IRQ, FIQ, SError each): each passes its number to the Rust handler.
    .balign 2048
__vectors:
    .set idx, 0
    .rept 16
    .balign 128
    mov x0, #idx
    b {exception}
    .set idx, idx + 1
    .endr
"#,
    main = sym crate::main,
    exception = sym exception,
);

/// The exception handler of every vector: prints the vector number, `ESR_EL1`, `ELR_EL1` and
/// `FAR_EL1` and exits QEMU with failure.
extern "C" fn exception(vector: u64) -> ! {
    let (esr, elr, far): (u64, u64, u64);
    // SAFETY: reads of EL1 system registers, which have no side effects.
    unsafe {
        asm!("mrs {}, esr_el1", out(reg) esr, options(nomem, nostack));
        asm!("mrs {}, elr_el1", out(reg) elr, options(nomem, nostack));
        asm!("mrs {}, far_el1", out(reg) far, options(nomem, nostack));
    }
    crate::hprintln!(
        "firmware exception vector={} esr_el1={:#x} elr_el1={:#x} far_el1={:#x}",
        vector,
        esr,
        elr,
        far
    );
    semihosting::exit(1)
}

/// Executes an undefined instruction (the `selftest-fault` feature).
#[cfg(feature = "selftest-fault")]
pub fn udf() {
    // SAFETY: traps to the exception vector, which exits QEMU.
    unsafe { asm!("udf #0", options(nomem, nostack)) }
}
