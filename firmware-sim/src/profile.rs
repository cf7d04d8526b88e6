//! Where a frame's instructions go on the ECU (the `profile` feature; `S3M_ECU_PROFILE=1
//! firmware-sim/run.sh` builds it and sums the log): an observer of the forward pass that reads
//! the platform's cycle counter (under QEMU's `-icount shift=0`, the instruction count) at every
//! layer tap and stage boundary and logs `profile STAGE LAYER COUNT`, the count since the line
//! before. A layer's count holds the work since the previous tap (its conv, and the untapped
//! resizes, lookups and element-wise operations before it); what a stage does after its last
//! tap is logged as its layer `(untapped)`. So every instruction of the pass is in exactly one
//! line. The counter is read again after each line, so the logging itself is not counted.

use crate::Platform;
use s3m_core::{Observer, Stage, TapData};

pub struct Profile<'p, P: Platform> {
    platform: &'p mut P,
    /// The counter after the last line.
    last: Option<u64>,
    stage: Option<Stage>,
}

impl<'p, P: Platform> Profile<'p, P> {
    pub fn new(platform: &'p mut P) -> Self {
        let last = platform.counters().cycles;
        Self {
            platform,
            last,
            stage: None,
        }
    }

    /// One line for the work since the last, then the counter read anew.
    fn line(&mut self, layer: &str) {
        let now = self.platform.counters().cycles;
        if let (Some(now), Some(last), Some(stage)) = (now, self.last, self.stage) {
            let count = now.wrapping_sub(last);
            info!("profile {=str} {=str} {=u64}", name(stage), layer, count);
        }
        self.last = self.platform.counters().cycles;
    }

    /// The last stage's untapped tail; call when the pass is done.
    pub fn finish(&mut self) {
        self.line("(untapped)");
    }
}

impl<P: Platform> Observer for Profile<'_, P> {
    fn stage(&mut self, stage: Stage) {
        match self.stage {
            Some(_) => self.line("(untapped)"),
            None => self.last = self.platform.counters().cycles,
        }
        self.stage = Some(stage);
    }

    fn wants_taps(&self) -> bool {
        true
    }

    fn tap(&mut self, layer: &str, _: [usize; 3], _: TapData<'_>) {
        self.line(layer);
    }
}

fn name(stage: Stage) -> &'static str {
    match stage {
        Stage::Input => "input",
        Stage::Encoder => "encoder",
        Stage::Correlation => "correlation",
        Stage::Update => "update",
        Stage::Upsample => "upsample",
        Stage::Ffa => "ffa",
        Stage::Decoder => "decoder",
        Stage::Output => "output",
    }
}
