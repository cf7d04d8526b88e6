//! Training: AdamW with a one-cycle schedule, global gradient clipping, fixed-statistics BN,
//! decision-12 augmentation, validation on a held-out split, JSON-lines metrics and atomic
//! checkpoints with exact resume.

pub mod batch;
pub mod bench;
pub mod checkpoint;
pub mod clip;
pub mod evaluate;
pub mod loader;
pub mod precision;
pub mod run;
pub mod schedule;
pub mod step;
