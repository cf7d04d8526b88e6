//! The s3m ECU image's logic, `#![no_std]` and without a heap: the boot-time self-check of the
//! linked weights and the frame loop, generic over a small [`Platform`] (frame input, result
//! output, counters) so that the same code runs in the aarch64 bare-metal image
//! (`src/bin/ecu.rs`, semihosting under QEMU) and in the host build (`host/`, files), where it
//! is tested on every machine.
//!
//! Logging goes through defmt when the `defmt` feature is on (the image and the host build
//! enable it), and nowhere otherwise (`fmt.rs`).
#![no_std]
#![deny(unsafe_code)]
// The core's error carries a tensor name inline; it is returned once per boot or frame.
#![allow(clippy::result_large_err)]

#[macro_use]
mod fmt;
pub mod frame;
#[cfg(feature = "logger")]
pub mod logger;
#[cfg(feature = "profile")]
mod profile;
pub mod singleton;

#[cfg(target_endian = "big")]
compile_error!("the result stream holds the disparity's f32 bytes as little-endian");

use frame::{FRAME_HEADER, FrameHeader, HAS_DISPARITY, HAS_LABELS, ResultHeader, frame_len};
use s3m_core::file::Precision;
use s3m_core::{Error, Image, Model, Outputs, TensorTable};

/// What the image was built for: the camera resolution and the static scratch sized for it
/// (by build.rs, with the core's planner on the linked weights).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Compiled {
    pub width: usize,
    pub height: usize,
    /// f32 elements of the static scratch buffer.
    pub scratch_len: usize,
}

impl Compiled {
    /// Pixels of one camera image.
    pub fn pixels(&self) -> usize {
        self.width * self.height
    }

    /// Bytes of one frame file (header and both images).
    pub fn frame_len(&self) -> usize {
        frame_len(self.width, self.height).unwrap_or(usize::MAX)
    }
}

/// Exit statuses of the image.
pub mod exit {
    /// Every listed frame ran.
    pub const OK: u32 = 0;
    /// The loop ran to the end, but some frames were rejected or failed.
    pub const FRAMES_REJECTED: u32 = 1;
    /// The boot-time self-check failed: nothing ran.
    pub const BOOT_FAILED: u32 = 2;
    /// The platform's input or output could not be opened.
    pub const IO: u32 = 3;
    /// A panic (never expected: the core returns errors as values).
    pub const PANIC: u32 = 101;
}

/// A platform's I/O failure (its own code: a semihosting errno, an OS error number).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct IoError(pub i32);

/// How much of a frame file was read: the file's length and the bytes now in the buffer
/// (`min(len, buffer)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FileRead {
    pub len: usize,
    pub read: usize,
}

/// Instruction/cycle counters of the platform at one instant; absent where it has none.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counters {
    pub cycles: Option<u64>,
    pub instructions: Option<u64>,
    /// A monotonic time in microseconds.
    pub micros: Option<u64>,
}

impl Counters {
    /// `later − self` per counter (wrapping; absent where either is).
    pub fn since(&self, earlier: &Counters) -> Counters {
        let d = |a: Option<u64>, b: Option<u64>| Some(a?.wrapping_sub(b?));
        Counters {
            cycles: d(self.cycles, earlier.cycles),
            instructions: d(self.instructions, earlier.instructions),
            micros: d(self.micros, earlier.micros),
        }
    }
}

/// What the firmware needs from the machine it runs on.
pub trait Platform {
    /// Reads the next frame file of the frame list into `buf` (as much of it as fits);
    /// `None` when the list is done.
    fn next_frame(&mut self, buf: &mut [u8]) -> Option<Result<FileRead, IoError>>;
    /// Appends one result record, given as consecutive parts, to the results stream.
    fn write_result(&mut self, parts: &[&[u8]]) -> Result<(), IoError>;
    /// The counters now.
    fn counters(&mut self) -> Counters;
    /// Told once, after the first inference (the image logs its stack high-water mark).
    fn first_inference_done(&mut self) {}
}

/// Why the image refused to start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BootError {
    /// The linked weights do not load (checksum, header, config, tensors).
    Weights(Error),
    /// The model cannot run at the compiled resolution.
    Resolution(Error),
    /// The static scratch is not the size the model needs at the compiled resolution (the
    /// linked weights are not the file the image was built with).
    Scratch { needed: usize, linked: usize },
    /// Frame or output buffers of another size than the compiled resolution needs.
    Buffers,
}

/// The image's static buffers, at the compiled resolution.
pub struct Buffers<'b> {
    /// One frame file: [`Compiled::frame_len`] bytes.
    pub frame: &'b mut [u8],
    /// [`Compiled::scratch_len`] elements.
    pub scratch: &'b mut [f32],
    /// One disparity map: [`Compiled::pixels`] elements.
    pub disparity: &'b mut [f32],
    /// One label map: [`Compiled::pixels`] elements.
    pub labels: &'b mut [u8],
}

fn precision_name(p: Precision) -> &'static str {
    match p {
        Precision::F32 => "f32",
        Precision::F16 => "f16",
        Precision::Int8 => "int8",
    }
}

/// The boot-time self-check: the linked weights load (header, CRC-32 checksum, config, every
/// tensor), the model runs at the compiled resolution, and the static scratch and buffers are
/// exactly what it needs there. Logs the outcome either way. The tensor table goes into
/// `table` (the image's static: it is too large for the stack).
pub fn boot<'w>(
    weights: &'w [u8],
    table: &'w mut TensorTable,
    compiled: &Compiled,
    buffers: &Buffers,
) -> Result<Model<'w>, BootError> {
    let model = match Model::new(weights, table) {
        Ok(m) => m,
        Err(e) => {
            error!(
                "boot: FAILED: linked weights ({=usize} B) rejected: {}",
                weights.len(),
                shown!(e)
            );
            return Err(BootError::Weights(e));
        }
    };
    let needed = match model.scratch_len(compiled.height, compiled.width) {
        Ok(n) => n,
        Err(e) => {
            error!(
                "boot: FAILED: the model cannot run at the compiled {=usize}x{=usize}: {}",
                compiled.width,
                compiled.height,
                shown!(e)
            );
            return Err(BootError::Resolution(e));
        }
    };
    if needed != compiled.scratch_len || buffers.scratch.len() != compiled.scratch_len {
        error!(
            "boot: FAILED: the model needs {=usize} scratch elements at {=usize}x{=usize}, the image has {=usize}",
            needed,
            compiled.width,
            compiled.height,
            buffers.scratch.len()
        );
        return Err(BootError::Scratch {
            needed,
            linked: buffers.scratch.len(),
        });
    }
    let n = compiled.pixels();
    if buffers.frame.len() != compiled.frame_len()
        || buffers.disparity.len() != n
        || buffers.labels.len() != n
    {
        error!("boot: FAILED: frame or output buffers are not sized for the compiled resolution");
        return Err(BootError::Buffers);
    }
    let cfg = model.config();
    info!(
        "boot ok: weights {=usize} B crc32 {=u32:08x} {=str} {=str} classes {=usize}, {=usize}x{=usize}, scratch {=usize} B",
        weights.len(),
        model.file().checksum(),
        precision_name(model.file().precision()),
        cfg.task.name(),
        cfg.classes,
        compiled.width,
        compiled.height,
        compiled.scratch_len * 4
    );
    Ok(model)
}

/// How a frame loop went.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Summary {
    /// Entries of the frame list.
    pub frames: u32,
    /// Frames that ran and whose results were written.
    pub ok: u32,
    /// Frames refused before inference (unreadable, not a frame, wrong size, truncated).
    pub rejected: u32,
    /// Frames whose inference or result write failed.
    pub failed: u32,
}

impl Summary {
    /// The image's exit status after this loop.
    pub fn exit_status(&self) -> u32 {
        match self.rejected + self.failed {
            0 => exit::OK,
            _ => exit::FRAMES_REJECTED,
        }
    }
}

/// Runs every frame of the platform's list: a frame that cannot be read, is not a frame file,
/// is of another size than the compiled resolution, or is truncated is rejected with a log
/// line and the loop goes on; each frame that runs gets a log line with its id, its
/// cycle/instruction counts and the scratch high-water mark, and one result record.
pub fn run<P: Platform>(
    platform: &mut P,
    model: &Model,
    compiled: &Compiled,
    buffers: &mut Buffers,
) -> Summary {
    let mut s = Summary::default();
    let task = model.config().task;
    let n = compiled.pixels();
    let expected = compiled.frame_len();
    while let Some(read) = platform.next_frame(buffers.frame) {
        let entry = s.frames;
        s.frames += 1;
        let read = match read {
            Ok(r) => r,
            Err(e) => {
                warn!(
                    "frame #{=u32}: rejected: cannot read the frame file ({})",
                    entry, e
                );
                s.rejected += 1;
                continue;
            }
        };
        let head = buffers.frame.get(..read.read).unwrap_or_default();
        let Some(h) = FrameHeader::decode(head) else {
            warn!(
                "frame #{=u32}: rejected: not a frame file ({=usize} B)",
                entry, read.len
            );
            s.rejected += 1;
            continue;
        };
        if (h.width as usize, h.height as usize) != (compiled.width, compiled.height) {
            warn!(
                "frame {=u32}: rejected: {=u32}x{=u32}, the image is built for {=usize}x{=usize}",
                h.id, h.width, h.height, compiled.width, compiled.height
            );
            s.rejected += 1;
            continue;
        }
        if read.len != expected || read.read != expected {
            let what = if read.len < expected {
                "truncated"
            } else {
                "oversized"
            };
            warn!(
                "frame {=u32}: rejected: {=str}: {=usize} B, a {=usize}x{=usize} frame has {=usize} B",
                h.id, what, read.len, compiled.width, compiled.height, expected
            );
            s.rejected += 1;
            continue;
        }
        let pair = buffers.frame.get(FRAME_HEADER..expected);
        // The checks above leave this `Some`; `get` keeps the image free of panic paths.
        let Some((left, right)) = pair.and_then(|p| p.split_at_checked(3 * n)) else {
            error!("frame {=u32}: the frame buffer is not sized for it", h.id);
            s.failed += 1;
            continue;
        };
        let image = |rgb| Image {
            width: compiled.width,
            height: compiled.height,
            rgb,
        };
        let mut outputs = Outputs {
            disparity: task.has_stereo().then_some(&mut buffers.disparity[..]),
            labels: task.has_semantics().then_some(&mut buffers.labels[..]),
            logits: None,
        };
        let start = platform.counters();
        #[cfg(feature = "profile")]
        let mut observer = profile::Profile::new(&mut *platform);
        #[cfg(not(feature = "profile"))]
        let mut observer = ();
        let ran = model.infer(
            &image(left),
            &image(right),
            buffers.scratch,
            &mut outputs,
            &mut observer,
        );
        #[cfg(feature = "profile")]
        observer.finish();
        let took = platform.counters().since(&start);
        if s.ok + s.failed == 0 {
            platform.first_inference_done();
        }
        let stats = match ran {
            Ok(stats) => stats,
            Err(e) => {
                error!("frame {=u32}: inference failed: {}", h.id, shown!(e));
                s.failed += 1;
                continue;
            }
        };
        let flags = if task.has_stereo() { HAS_DISPARITY } else { 0 }
            | if task.has_semantics() { HAS_LABELS } else { 0 };
        let header = ResultHeader {
            id: h.id,
            width: h.width,
            height: h.height,
            flags,
        }
        .encode();
        let disparity: &[u8] = match task.has_stereo() {
            true => bytemuck::cast_slice(&buffers.disparity[..]),
            false => &[],
        };
        let labels: &[u8] = match task.has_semantics() {
            true => &buffers.labels[..],
            false => &[],
        };
        if let Err(e) = platform.write_result(&[&header, disparity, labels]) {
            error!("frame {=u32}: result not written ({})", h.id, e);
            s.failed += 1;
            continue;
        }
        info!(
            "frame {=u32} ok: cycles={} instructions={} time_us={} scratch_high_water={=usize} B",
            h.id, took.cycles, took.instructions, took.micros, stats.scratch_high_water
        );
        s.ok += 1;
    }
    info!(
        "done: {=u32} frames, {=u32} ok, {=u32} rejected, {=u32} failed",
        s.frames, s.ok, s.rejected, s.failed
    );
    s
}
