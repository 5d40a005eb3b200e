/* QEMU mps2-an500 (Cortex-M7), from QEMU's hw/arm/mps2.c and `info mtree`:
 *   0x0000_0000 .. 0x003f_ffff  ZBT SSRAM1, 4 MiB (mirrored at 0x0040_0000): code + rodata
 *   0x2000_0000 .. 0x203f_ffff  ZBT SSRAM2&3, 4 MiB (mirrored at 0x2040_0000): data, bss, stack
 * QEMU loads the ELF straight into SSRAM1, so "FLASH" is RAM here; the firmware never writes it.
 * The image (75 KiB) plus pyramid (~120 KiB) and scratch need about 300 KiB, well inside RAM.
 */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
