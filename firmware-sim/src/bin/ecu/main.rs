//! The s3m ECU image for `aarch64-unknown-none` (a Cortex-A53-class SoC), run under
//! `qemu-system-aarch64 -machine virt -cpu cortex-a53 -semihosting`: the weight file linked in
//! (16-byte aligned), every buffer static and sized at build time (build.rs), no heap, defmt
//! logging to the host through semihosting.
//!
//! Boot: `_start` enables FP/SIMD and the MMU with the caches (an identity map), zeroes `.bss`,
//! paints the stack and calls `ecu_main`, which
//! opens `defmt.bin`, runs the self-check of `s3m_firmware_sim::boot` on the linked weights
//! and the frame loop over `frames.txt` (paths of frame files), appending results to
//! `results.bin`; logs the stack high-water mark after `Model::new`, after the first inference
//! and at the end, and exits through semihosting with the loop's status (0 all frames ran, 1
//! some rejected, 2 boot self-check failed, 3 I/O).
//!
//! No panic path is left in what the image runs: build.sh checks the linked image with
//! `panic-paths.py` (a panic handler that calls an undefined symbol cannot prove it here, see
//! there), so the handler below is never reached.
#![no_std]
#![no_main]

mod semihosting;

use core::sync::atomic::{AtomicUsize, Ordering};
use s3m_core::TensorTable;
use s3m_firmware_sim::frame::{ListLines, list_lines};
use s3m_firmware_sim::singleton::Singleton;
use s3m_firmware_sim::{Buffers, Compiled, Counters, FileRead, IoError, Platform, exit};
use semihosting::{File, MODE_READ, MODE_WRITE};

/// The semihosting handle of `defmt.bin` (usize::MAX: not open).
static LOG_FILE: AtomicUsize = AtomicUsize::new(usize::MAX);

/// The logger's sink: appends to `defmt.bin` (a log that cannot be written cannot be logged).
fn log_sink(bytes: &[u8]) {
    let _ = semihosting::write_handle(LOG_FILE.load(Ordering::Relaxed), bytes);
}

/// The linked weight file's storage: 16-byte aligned, as the core's readers of f32/i16/i32
/// tensors in place want.
#[repr(C, align(16))]
pub struct Aligned<B: ?Sized>(B);

mod linked {
    use super::Aligned;
    include!(concat!(env!("OUT_DIR"), "/linked.rs"));
}
use linked::{HEIGHT, SCRATCH_LEN, WEIGHTS, WIDTH};

const PIXELS: usize = WIDTH * HEIGHT;
const FRAME_LEN: usize = s3m_firmware_sim::frame::FRAME_HEADER + 6 * PIXELS;
const LIST_CAP: usize = 16 * 1024;

/// Every buffer of the image, in `.bss` (the weights' tensor table too: 70 KiB).
struct Memory {
    table: TensorTable,
    scratch: [f32; SCRATCH_LEN],
    frame: [u8; FRAME_LEN],
    disparity: [f32; PIXELS],
    labels: [u8; PIXELS],
    list: [u8; LIST_CAP],
}

static MEMORY: Singleton<Memory> = Singleton::new(Memory {
    table: TensorTable::new(),
    scratch: [0.0; SCRATCH_LEN],
    frame: [0; FRAME_LEN],
    disparity: [0.0; PIXELS],
    labels: [0; PIXELS],
    list: [0; LIST_CAP],
});

/// Fills the stack at boot; words still holding it were never used.
const STACK_PAINT: u64 = 0x5AA5_5AA5_C33C_C33C;

core::arch::global_asm!(
    r#"
    .section .text._start, "ax"
    .global _start
_start:
    // Only core 0 runs the image (QEMU virt starts the others parked unless -smp > 1).
    mrs     x0, mpidr_el1
    and     x0, x0, #0xff
    cbnz    x0, 9f
    // CPACR_EL1.FPEN = 0b11: FP/SIMD at EL1 and EL0, before any FP/SIMD instruction.
    mov     x0, #(3 << 20)
    msr     cpacr_el1, x0
    isb
    // The MMU on, identity-mapped by 1 GiB blocks: the first GiB (flash, UART, GIC) as
    // Device-nGnRnE and never executed, the second (all of the image: link.x) as Normal
    // write-back memory, the rest unmapped. Normal memory takes unaligned accesses, which
    // with the MMU off (everything Device) fault: so the image is built without
    // +strict-align (build.sh), and a real core runs it with its caches on.
    ldr     x0, ={mair}
    msr     mair_el1, x0
    ldr     x0, ={tcr}
    msr     tcr_el1, x0
    adrp    x0, ecu_translation_table
    msr     ttbr0_el1, x0
    isb
    tlbi    vmalle1
    dsb     nsh
    isb
    mrs     x0, sctlr_el1
    ldr     x1, ={sctlr_on}
    orr     x0, x0, x1
    bic     x0, x0, #(1 << 1)
    msr     sctlr_el1, x0
    isb
    // Zero .bss.
    ldr     x0, =__bss_start
    ldr     x1, =__bss_end
1:  cmp     x0, x1
    b.hs    2f
    str     xzr, [x0], #8
    b       1b
    // Paint the stack (the high-water mark is measured against this).
2:  ldr     x0, =__stack_bottom
    ldr     x1, =__stack_top
    ldr     x2, ={paint}
3:  cmp     x0, x1
    b.hs    4f
    str     x2, [x0], #8
    b       3b
4:  mov     sp, x1
    bl      ecu_main
9:  wfe
    b       9b

    .section .rodata.ecu_translation_table, "a"
    .balign 4096
ecu_translation_table:
    .quad   {device_block}
    .quad   0x40000000 | {normal_block}
    .fill   510, 8, 0
    "#,
    paint = const STACK_PAINT,
    mair = const MAIR,
    tcr = const TCR,
    sctlr_on = const SCTLR_ON,
    device_block = const DEVICE_BLOCK,
    normal_block = const NORMAL_BLOCK,
);

/// MAIR_EL1: attribute 0 Device-nGnRnE, attribute 1 Normal, inner and outer write-back,
/// read- and write-allocate.
const MAIR: u64 = 0xFF << 8;
/// TCR_EL1: 39-bit addresses from TTBR0 (T0SZ 25: the walk starts at level 1, 1 GiB a
/// block), 4 KiB granule, table walks cacheable and inner shareable, TTBR1 walks off
/// (EPD1), 4 GiB of physical addresses (IPS 0).
const TCR: u64 = 25 | (1 << 8) | (1 << 10) | (3 << 12) | (1 << 23);
/// SCTLR_EL1's MMU (M), data cache (C) and instruction cache (I) enables; the alignment
/// check (A) is cleared beside them.
const SCTLR_ON: u64 = (1 << 0) | (1 << 2) | (1 << 12);
/// A level-1 block descriptor's low bits: valid block (0b01), access flag (AF).
const BLOCK: u64 = 0b01 | (1 << 10);
/// Device-nGnRnE (attribute 0), never executable (PXN, UXN).
const DEVICE_BLOCK: u64 = BLOCK | (1 << 53) | (1 << 54);
/// Normal (attribute 1), inner shareable.
const NORMAL_BLOCK: u64 = BLOCK | (1 << 2) | (3 << 8);

/// The stack's size in link.x.
const STACK_SIZE: usize = 0x40_0000;

unsafe extern "C" {
    static __stack_bottom: u64;
    static __stack_top: u64;
}

/// Bytes of the stack ever used: from the top down to the deepest word that lost its paint.
fn stack_high_water() -> usize {
    // Only the addresses of the linker's symbols are taken (no read: that needs no unsafe).
    let (bottom, top) = (
        core::ptr::addr_of!(__stack_bottom) as usize,
        core::ptr::addr_of!(__stack_top) as usize,
    );
    let mut p = bottom;
    while p < top {
        // SAFETY: inside the stack region of link.x, 8-byte aligned; the words read lie below
        // the deepest point the stack reached, so nothing live is read (a volatile read, so it
        // is really done).
        if unsafe { core::ptr::read_volatile(p as *const u64) } != STACK_PAINT {
            break;
        }
        p += 8;
    }
    top - p
}

/// The PMU's cycle counter (PMCCNTR_EL0, 64-bit). Under QEMU it runs at a nominal 1 GHz of
/// QEMU's clock; with `-icount shift=0` (run.sh) that clock advances 1 ns per instruction, so
/// the count is the exact, deterministic number of instructions executed.
struct Pmu;

impl Pmu {
    fn start() -> Pmu {
        // SAFETY: EL1 system register writes that only configure the PMU: PMCCFILTR_EL0 0
        // (count at EL1), PMCR_EL0 E|C|LC (enable, reset, 64-bit cycle counter),
        // PMCNTENSET_EL0 bit 31 (the cycle counter).
        unsafe {
            core::arch::asm!(
                "msr pmccfiltr_el0, xzr",
                "mov x0, #0x45",
                "msr pmcr_el0, x0",
                "mov x0, #(1 << 31)",
                "msr pmcntenset_el0, x0",
                "isb",
                out("x0") _,
                options(nostack)
            );
        }
        Pmu
    }

    fn cycles(&self) -> u64 {
        let cycles: u64;
        // SAFETY: a read of the cycle counter (enabled in `start`).
        unsafe {
            core::arch::asm!(
                "isb",
                "mrs {c}, pmccntr_el0",
                c = out(reg) cycles,
                options(nostack, nomem)
            );
        }
        cycles
    }
}

/// The generic timer's virtual count in microseconds.
fn micros() -> u64 {
    let (count, freq): (u64, u64);
    // SAFETY: reads of the generic timer's count and frequency registers.
    unsafe {
        core::arch::asm!(
            "isb",
            "mrs {c}, cntvct_el0",
            "mrs {f}, cntfrq_el0",
            c = out(reg) count,
            f = out(reg) freq,
            options(nostack, nomem)
        );
    }
    match freq {
        0 => 0,
        f => (u128::from(count) * 1_000_000 / u128::from(f)) as u64,
    }
}

/// Frames and results through semihosting: `frames.txt`, `results.bin`.
struct Semihosted {
    list: ListLines<'static>,
    results: File,
    pmu: Pmu,
}

impl Platform for Semihosted {
    fn next_frame(&mut self, buf: &mut [u8]) -> Option<Result<FileRead, IoError>> {
        let name = self.list.next()?;
        let read = (|| {
            let file = File::open(name, MODE_READ)?;
            let len = file.len()?;
            let want = len.min(buf.len());
            let read = file.read(&mut buf[..want])?;
            Ok(FileRead { len, read })
        })();
        Some(read.map_err(IoError))
    }

    fn write_result(&mut self, parts: &[&[u8]]) -> Result<(), IoError> {
        for p in parts {
            self.results.write_all(p).map_err(IoError)?;
        }
        Ok(())
    }

    fn counters(&mut self) -> Counters {
        Counters {
            cycles: Some(self.pmu.cycles()),
            // INST_RETIRED (event counter 0) is 32 bits on ARMv8.0 and wraps within a stage
            // of the network; under QEMU's icount the cycle count is the instruction count.
            instructions: None,
            micros: Some(micros()),
        }
    }

    fn first_inference_done(&mut self) {
        log_stack("the first inference");
    }
}

#[unsafe(no_mangle)]
extern "C" fn ecu_main() -> ! {
    semihosting::exit(run())
}

fn run() -> u32 {
    match File::open(b"defmt.bin", MODE_WRITE) {
        // Kept open until exit: semihosting closes it with the program.
        Ok(f) => LOG_FILE.store(f.into_handle(), Ordering::Relaxed),
        Err(_) => return exit::IO,
    }
    s3m_firmware_sim::logger::install(log_sink);
    let Some(mem) = MEMORY.take() else {
        return exit::IO;
    };
    let compiled = Compiled {
        width: WIDTH,
        height: HEIGHT,
        scratch_len: SCRATCH_LEN,
    };
    let Memory {
        table,
        scratch,
        frame,
        disparity,
        labels,
        list,
    } = mem;
    let mut buffers = Buffers {
        frame,
        scratch,
        disparity,
        labels,
    };
    let weights: &'static [u8] = &WEIGHTS.0;
    let booted = s3m_firmware_sim::boot(weights, table, &compiled, &buffers);
    log_stack("Model::new");
    let Ok(model) = booted else {
        return exit::BOOT_FAILED;
    };
    let list_len = match File::open(b"frames.txt", MODE_READ).and_then(|f| {
        let len = f.len()?;
        if len > list.len() {
            return Err(-1);
        }
        f.read(&mut list[..len])
    }) {
        Ok(n) => n,
        Err(e) => {
            defmt::error!(
                "frames.txt: cannot read it ({=i32}; at most {=usize} B)",
                e,
                LIST_CAP
            );
            return exit::IO;
        }
    };
    let results = match File::open(b"results.bin", MODE_WRITE) {
        Ok(f) => f,
        Err(e) => {
            defmt::error!("results.bin: cannot create it ({=i32})", e);
            return exit::IO;
        }
    };
    let list: &'static [u8] = &list[..list_len];
    let mut platform = Semihosted {
        list: list_lines(list),
        results,
        pmu: Pmu::start(),
    };
    let summary = s3m_firmware_sim::run(&mut platform, &model, &compiled, &mut buffers);
    log_stack("the frame loop");
    summary.exit_status()
}

fn log_stack(after: &str) {
    let (used, size) = (stack_high_water(), STACK_SIZE);
    if used >= size {
        defmt::error!(
            "stack high-water {=usize} B of {=usize} B after {=str}: the stack overflowed",
            used,
            size,
            after
        );
    } else {
        defmt::info!(
            "stack high-water {=usize} B of {=usize} B after {=str}",
            used,
            size,
            after
        );
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    defmt::error!("panic: {}", defmt::Display2Format(info));
    semihosting::exit(exit::PANIC)
}
