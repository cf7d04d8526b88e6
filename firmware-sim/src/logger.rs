//! The defmt global logger of the image and of the host build (feature `logger`): encoded
//! frames go, 256 bytes at a time, to a sink the binary installs (the image: a semihosting
//! file; the host build: a file), and are decoded on the host with the binary's ELF
//! (`s3m-ecu-tool log`).
//!
//! One writer at a time: a frame is written between `acquire` and `release` by the holder of
//! `BUSY`; a log line begun while another is being written (a panic inside a log call, a
//! second thread on the host) is dropped rather than interleaved into the first.
#![allow(unsafe_code)]

use core::cell::UnsafeCell;
use core::sync::atomic::{AtomicBool, Ordering};

/// Where encoded bytes go.
pub type Sink = fn(&[u8]);

const CAP: usize = 256;

struct State {
    sink: Option<Sink>,
    encoder: defmt::Encoder,
    buf: [u8; CAP],
    used: usize,
}

struct Shared {
    busy: AtomicBool,
    state: UnsafeCell<State>,
}

// SAFETY: `state` is touched only by the holder of `busy`.
unsafe impl Sync for Shared {}

static LOG: Shared = Shared {
    busy: AtomicBool::new(false),
    state: UnsafeCell::new(State {
        sink: None,
        encoder: defmt::Encoder::new(),
        buf: [0; CAP],
        used: 0,
    }),
};

/// Set by `acquire` when its frame got the state; the frame's `write`/`release` check it.
static HELD: AtomicBool = AtomicBool::new(false);

/// The state, if this caller takes `busy` (released by [`unlock`]).
fn lock() -> Option<&'static mut State> {
    if LOG.busy.swap(true, Ordering::Acquire) {
        return None;
    }
    // SAFETY: `busy` was clear and is now held by this caller: no other reference exists
    // until `unlock`.
    Some(unsafe { &mut *LOG.state.get() })
}

fn unlock() {
    LOG.busy.store(false, Ordering::Release);
}

/// The state of the frame that holds it (between `acquire` and `release`).
fn held() -> Option<&'static mut State> {
    if !HELD.load(Ordering::Acquire) {
        return None;
    }
    // SAFETY: `HELD` is set only while the current frame holds `busy` (set in `acquire` after
    // taking it, cleared in `release` before giving it back): the frame's calls are the only
    // users, and each call's reference ends with the call.
    Some(unsafe { &mut *LOG.state.get() })
}

/// Installs the sink; frames logged before are dropped. Returns false if a log line is being
/// written right now (it cannot be, from a single thread).
pub fn install(sink: Sink) -> bool {
    match lock() {
        Some(s) => {
            s.sink = Some(sink);
            unlock();
            true
        }
        None => false,
    }
}

fn emit(buf: &mut [u8; CAP], used: &mut usize, sink: Option<Sink>, bytes: &[u8]) {
    for &b in bytes {
        if *used >= CAP {
            drain(buf, used, sink);
        }
        // Always a slot after the drain; `get_mut` keeps the image free of panic paths.
        if let Some(slot) = buf.get_mut(*used) {
            *slot = b;
            *used += 1;
        }
    }
}

fn drain(buf: &[u8; CAP], used: &mut usize, sink: Option<Sink>) {
    if let Some(sink) = sink {
        sink(buf.get(..*used).unwrap_or(buf));
    }
    *used = 0;
}

#[defmt::global_logger]
struct Logger;

// SAFETY: defmt calls `write`, `flush` and `release` only between `acquire` and `release` of
// one frame; each touches the state only when `HELD` says that frame holds it.
unsafe impl defmt::Logger for Logger {
    fn acquire() {
        let Some(s) = lock() else {
            return; // nested or concurrent: this frame is dropped
        };
        HELD.store(true, Ordering::Release);
        let State {
            sink,
            encoder,
            buf,
            used,
        } = s;
        encoder.start_frame(|b| emit(buf, used, *sink, b));
    }

    unsafe fn flush() {
        if let Some(s) = held() {
            drain(&s.buf, &mut s.used, s.sink);
        }
    }

    unsafe fn release() {
        let Some(s) = held() else {
            return;
        };
        let State {
            sink,
            encoder,
            buf,
            used,
        } = s;
        encoder.end_frame(|b| emit(buf, used, *sink, b));
        drain(buf, used, *sink);
        HELD.store(false, Ordering::Release);
        unlock();
    }

    unsafe fn write(bytes: &[u8]) {
        if let Some(s) = held() {
            let State {
                sink,
                encoder,
                buf,
                used,
            } = s;
            encoder.write(bytes, |b| emit(buf, used, *sink, b));
        }
    }
}
