/* QEMU mps2-an386 (Cortex-M4): 4 MiB SSRAM at 0x0, 4 MiB at 0x20000000. Everything is
   placed in RAM at 0x0 (QEMU loads the ELF there; no copy from flash is needed). */
MEMORY { RAM (rwx) : ORIGIN = 0x00000000, LENGTH = 4M  STACKRAM (rw) : ORIGIN = 0x20000000, LENGTH = 4M }
ENTRY(reset_handler)
SECTIONS {
  .text : { KEEP(*(.vectors)) *(.text*) *(.rodata*) . = ALIGN(8); } > RAM
  .ARM.exidx : { *(.ARM.exidx*) } > RAM
  .init_array : { PROVIDE(__init_array_start = .); KEEP(*(.init_array*)) PROVIDE(__init_array_end = .); } > RAM
  .fini_array : { KEEP(*(.fini_array*)) } > RAM
  .data : { *(.data*) . = ALIGN(8); } > RAM
  .bss : { __bss_start__ = .; *(.bss*) *(COMMON) . = ALIGN(8); __bss_end__ = .; } > RAM
  end = .; PROVIDE(_end = .); PROVIDE(__end__ = .);
  __stack = ORIGIN(STACKRAM) + LENGTH(STACKRAM);
  PROVIDE(__heap_limit = ORIGIN(RAM) + LENGTH(RAM));
}
