/* The s3m ECU image on QEMU's `virt` machine: RAM from 0x40000000 (run with -m 1G or more);
   the kernel is linked at 0x40080000 (the platform notes' verified address). */
ENTRY(_start)

MEMORY
{
  RAM : ORIGIN = 0x40080000, LENGTH = 0x3FF80000
}

SECTIONS
{
  .text : ALIGN(4096)
  {
    KEEP(*(.text._start))
    *(.text .text.*)
  } > RAM

  .rodata : ALIGN(16)
  {
    *(.rodata .rodata.*)
  } > RAM

  .data : ALIGN(16)
  {
    *(.data .data.*)
  } > RAM

  .bss (NOLOAD) : ALIGN(16)
  {
    __bss_start = .;
    *(.bss .bss.*)
    *(COMMON)
    . = ALIGN(16);
    __bss_end = .;
  } > RAM

  /* Painted at boot; the untouched part after the frames gives the stack high-water mark. */
  .stack (NOLOAD) : ALIGN(16)
  {
    __stack_bottom = .;
    . += 0x400000; /* STACK_SIZE in src/bin/ecu/main.rs */
    __stack_top = .;
  } > RAM

  /DISCARD/ :
  {
    *(.ARM.exidx .ARM.exidx.*)
    *(.eh_frame .eh_frame_hdr)
  }
}
