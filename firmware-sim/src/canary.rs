//! No-std canary: a `#![no_std] #![no_main]` binary that links the core's forward pass (weight
//! file reader, f32 inference) and metrics.
//!
//! If any dependency of the core pulled in `std`, linking fails with "duplicate lang item
//! `panic_impl`"; if anything allocated, with "no global memory allocator found". Build it with
//! `firmware-sim/canary.sh` (panic=abort, no C start files).
#![no_std]
#![no_main]

use s3m_core::metrics::{ConfusionMatrix, StereoAccumulator};
use s3m_core::{Image, Model, Outputs};

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}

/// The host's prebuilt `libcore` refers to this symbol from its unwind tables; with
/// panic=abort nothing ever calls it.
#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}

/// The core's rlib is built with the host's default panic=unwind (canary.sh sets abort for
/// this crate only), so its cleanup paths name this symbol; the panic handler never unwinds.
#[unsafe(no_mangle)]
pub extern "C" fn _Unwind_Resume() -> ! {
    loop {}
}

/// Entry point in place of the C runtime's; returns a value derived from the core so the
/// linker keeps the code.
#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    let mut stereo = StereoAccumulator::default();
    stereo.add(1.5, 1.0);
    let mut seg = ConfusionMatrix::new(2).unwrap_or_else(|_| loop {});
    seg.add(0, 1);
    // The whole forward pass is reachable from here (the bytes are opaque to the optimiser).
    let bytes: &[u8] = core::hint::black_box(&[]);
    let ran = Model::new(bytes, &mut s3m_core::TensorTable::new()).and_then(|model| {
        let rgb = [0u8; 3 * 32 * 32];
        let image = Image {
            width: 32,
            height: 32,
            rgb: &rgb,
        };
        let mut scratch = [0.0f32; 1024];
        let mut out = Outputs::default();
        model.infer(&image, &image, &mut scratch, &mut out, &mut ())
    });
    let keep = stereo.metrics().pixels + seg.total() + u64::from(ran.is_ok());
    loop {
        core::hint::black_box(keep);
    }
}
