//! The kernels of the f32 arithmetic ([`crate::arith::F32`]), each with exactly the semantics of the trainer's Burn
//! op (padding, align-corners, count-include-pad). Portable Rust, plus one AVX2/FMA kernel
//! (`simd`) with its portable twin; the tests compare each with its definition, and `tests/`
//! compares the whole network with Burn.

pub mod act;
pub mod conv;
pub mod corr;
pub mod io;
#[cfg(target_arch = "aarch64")]
pub mod neon;
pub mod norm;
pub mod pool;
pub mod resize;
pub mod simd;
pub mod upsample;
pub mod window;
