/* QEMU mps2-an500 (Cortex-M7), from QEMU's hw/arm/mps2.c and `info mtree`:
 *   0x0000_0000 .. 0x003f_ffff  ZBT SSRAM1, 4 MiB: code + rodata ("FLASH")
 *   0x2000_0000 .. 0x203f_ffff  ZBT SSRAM2&3, 4 MiB: data, bss, stack ("RAM")
 *   0x6000_0000 .. 0x60ff_ffff  PSRAM, 16 MiB: the embedded recording (input data, as a
 *                               camera's frames would arrive in external RAM; not counted as
 *                               flash or RAM by the budgets)
 * QEMU loads the ELF straight into these RAMs, so "FLASH" is RAM here; the firmware never
 * writes it. The budgets (budgets.toml at the repository root) hold .text + .rodata to flash
 * size and .data + .bss plus the painted stack to RAM size of a real part.
 */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
  PSRAM : ORIGIN = 0x60000000, LENGTH = 16M
}

SECTIONS
{
  .recording : ALIGN(4)
  {
    KEEP(*(.recording .recording.*));
  } > PSRAM
} INSERT AFTER .rodata;
