//! The int8 network (docs/int8-scheme.md): calibration and export on the host, and the
//! trainer's independent integer reference that the core must match bit for bit.

pub mod reference;
