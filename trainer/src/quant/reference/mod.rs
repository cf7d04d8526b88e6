//! The trainer's integer reference of the int8 network (placeholder until written).
