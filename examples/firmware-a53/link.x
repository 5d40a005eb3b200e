/* QEMU virt (hw/arm/virt.c): RAM from 0x4000_0000 (-m 512M: up to 0x5fff_ffff). QEMU loads
 * the ELF's segments where they are linked and starts at its entry point in EL1 with the MMU
 * off; it may place the device tree at the start of RAM, so the image starts 1 MiB in.
 *
 *   .text .rodata     code and constants
 *   .recording        the embedded RGB-D recording (input data, as a camera's frames would
 *                     arrive in RAM)
 *   .data .bss        (.bss zeroed by _start: the tracker's resources)
 *   .stack            8 MiB, growing down from __stack_top
 */
ENTRY(_start)

MEMORY
{
  RAM : ORIGIN = 0x40100000, LENGTH = 511M
}

SECTIONS
{
  .text : ALIGN(4096)
  {
    KEEP(*(.text.boot));
    *(.text .text.*);
  } > RAM

  .rodata : ALIGN(16)
  {
    *(.rodata .rodata.*);
  } > RAM

  .recording : ALIGN(16)
  {
    KEEP(*(.recording .recording.*));
  } > RAM

  .data : ALIGN(16)
  {
    *(.data .data.*);
  } > RAM

  .bss (NOLOAD) : ALIGN(16)
  {
    __bss_start = .;
    *(.bss .bss.*);
    *(COMMON);
    . = ALIGN(16);
    __bss_end = .;
  } > RAM

  .stack (NOLOAD) : ALIGN(16)
  {
    __stack_bottom = .;
    . += 8M;
    __stack_top = .;
  } > RAM

  /DISCARD/ :
  {
    *(.ARM.exidx .ARM.exidx.*);
    *(.eh_frame .eh_frame_hdr);
  }
}
