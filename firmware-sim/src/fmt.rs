//! Logging shim (embassy's `fmt.rs` pattern): with the `defmt` feature the macros are defmt's,
//! without it they only evaluate their arguments, so the logic builds and is tested on a host
//! that links no defmt logger.
#![allow(unused_macros)]

#[cfg(feature = "defmt")]
macro_rules! info {
    ($($t:tt)*) => { ::defmt::info!($($t)*) };
}
#[cfg(not(feature = "defmt"))]
macro_rules! info {
    ($s:literal $(, $x:expr)* $(,)?) => {{ let _ = ($( & $x ),*); }};
}

#[cfg(feature = "defmt")]
macro_rules! warn {
    ($($t:tt)*) => { ::defmt::warn!($($t)*) };
}
#[cfg(not(feature = "defmt"))]
macro_rules! warn {
    ($s:literal $(, $x:expr)* $(,)?) => {{ let _ = ($( & $x ),*); }};
}

#[cfg(feature = "defmt")]
macro_rules! error {
    ($($t:tt)*) => { ::defmt::error!($($t)*) };
}
#[cfg(not(feature = "defmt"))]
macro_rules! error {
    ($s:literal $(, $x:expr)* $(,)?) => {{ let _ = ($( & $x ),*); }};
}

/// A core error in a log line: formatted by its `Display` on the device (no allocation:
/// defmt writes `core::fmt` output straight into the frame).
#[cfg(feature = "defmt")]
macro_rules! shown {
    ($e:expr) => {
        ::defmt::Display2Format(&$e)
    };
}
#[cfg(not(feature = "defmt"))]
macro_rules! shown {
    ($e:expr) => {
        $e
    };
}
