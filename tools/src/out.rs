//! Standard output that a closed pipe does not turn into a panic.
//!
//! `println!` panics when stdout is a pipe whose reader has gone (`s3m inspect --tensors M |
//! head -1`). Every command prints through [`outln!`] instead: once the reader has gone, further
//! lines are dropped and the command finishes its work (files are still written) and exits 0,
//! as the reader asked for no more. Any other write error (a full disk behind `> file`) is kept
//! and reported by [`finish`], so the exit status says that output was lost.

use std::io::{ErrorKind, Write};
use std::sync::Mutex;

/// The state of stdout: still open, closed by its reader, or failed with an error.
static STATE: Mutex<State> = Mutex::new(State::Open);

enum State {
    Open,
    ReaderGone,
    Failed(std::io::Error),
}

/// Writes `args` to stdout, unless it was closed or failed before.
pub fn write(args: std::fmt::Arguments<'_>) {
    let mut state = STATE.lock().unwrap_or_else(|e| e.into_inner());
    if !matches!(*state, State::Open) {
        return;
    }
    let mut stdout = std::io::stdout().lock();
    if let Err(e) = stdout.write_fmt(args).and_then(|()| stdout.flush()) {
        *state = match e.kind() {
            ErrorKind::BrokenPipe => State::ReaderGone,
            _ => State::Failed(e),
        };
    }
}

/// The error that lost output, if any (a reader that went away is none).
pub fn finish() -> Result<(), std::io::Error> {
    let mut state = STATE.lock().unwrap_or_else(|e| e.into_inner());
    match std::mem::replace(&mut *state, State::Open) {
        State::Failed(e) => Err(e),
        State::Open | State::ReaderGone => Ok(()),
    }
}

/// `println!` through [`write`].
#[macro_export]
macro_rules! outln {
    () => { $crate::out::write(format_args!("\n")) };
    ($($arg:tt)*) => { $crate::out::write(format_args!("{}\n", format_args!($($arg)*))) };
}

/// `print!` through [`write`].
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => { $crate::out::write(format_args!($($arg)*)) };
}
