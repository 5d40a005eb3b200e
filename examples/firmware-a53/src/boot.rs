//! The entry point and the exception vectors, the only assembly besides the semihosting call
//! and the timer reads.
//!
//! QEMU starts the ELF at `_start` in EL1 with the MMU and caches off. `_start` sets the stack
//! pointer to `__stack_top` (`link.x`), zeroes `.bss` (`__bss_start..__bss_end`, 16-byte
//! aligned), enables FP/SIMD at EL1 and EL0 (`CPACR_EL1.FPEN = 0b11`: the tracker's code
//! uses floating point and NEON, which trap until then), turns the MMU and caches on with an
//! identity map (below), installs the exception vectors and branches to the Rust `main`.
//!
//! The MMU: with it off every data access is to Device memory, where an unaligned access
//! faults, so the target's baseline builds with `+strict-align` and LLVM assembles each
//! unaligned vector load from bytes (nearly three times the instructions per frame in the LK
//! loops). With RAM mapped as Normal memory, unaligned accesses are allowed (`SCTLR_EL1.A =
//! 0`) and `.cargo/config.toml` builds with `-strict-align`. One level-1 table of 1 GiB blocks
//! (4 KiB granule, `T0SZ = 25`: 39-bit addresses): `0x0000_0000..0x3fff_ffff` (flash and
//! devices) Device-nGnRnE, `0x4000_0000..0x7fff_ffff` (RAM) Normal write-back, inner
//! shareable; nothing else is mapped. Any exception (there are no interrupts enabled, so a synchronous one: an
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

    // Identity map: block descriptors (bits 1:0 = 0b01) with AF (bit 10); AttrIndx (bits
    // 4:2) 0 = Device-nGnRnE, 1 = Normal; SH (bits 9:8) 0b11 = inner shareable.
    ldr x0, =__page_table
    mov x1, #0x401
    str x1, [x0]
    ldr x1, =0x40000705
    str x1, [x0, #8]
    // MAIR_EL1: Attr0 = 0x00 (Device-nGnRnE), Attr1 = 0xff (Normal, write-back, allocate).
    mov x1, #0xff00
    msr mair_el1, x1
    // TCR_EL1: T0SZ = 25, IRGN0 = ORGN0 = 0b01 (write-back), SH0 = 0b11, TG0 = 4 KiB,
    // EPD1 = 1 (no walks through TTBR1), IPS = 0 (32-bit physical addresses).
    ldr x1, =0x803519
    msr tcr_el1, x1
    msr ttbr0_el1, x0
    isb
    tlbi vmalle1
    dsb ish
    isb
    // SCTLR_EL1: M (MMU), C (data cache), I (instruction cache) on; A (alignment check) off.
    mrs x1, sctlr_el1
    mov x2, #0x1005
    orr x1, x1, x2
    bic x1, x1, #2
    msr sctlr_el1, x1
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

    // The level-1 translation table, zeroed with .bss before it is filled.
    .section .bss.page_table, "aw", @nobits
    .balign 4096
__page_table:
    .space 4096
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
