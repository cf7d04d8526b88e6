//! The one-cycle learning-rate schedule (decision 11), as a pure function of the step so a
//! resumed run needs no scheduler state.

/// Linear one-cycle as RAFT-Stereo's PyTorch OneCycleLR(anneal linear, no momentum cycling):
/// from max/25 up to max over the first `pct` of the cycle, then down to max/(25·10⁴).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneCycle {
    pub max_lr: f64,
    /// Length of the cycle in steps (the run's steps + 100, as RAFT-Stereo).
    pub total: usize,
    pub pct: f64,
}

impl OneCycle {
    pub const DIV: f64 = 25.0;
    pub const FINAL_DIV: f64 = 1e4;

    pub fn for_run(max_lr: f64, steps: usize, pct: f64) -> Self {
        Self {
            max_lr,
            total: steps + 100,
            pct,
        }
    }

    /// Learning rate of step `step` (0-based).
    pub fn lr(&self, step: usize) -> f64 {
        let start = self.max_lr / Self::DIV;
        let end = start / Self::FINAL_DIV;
        let peak = (self.pct * self.total as f64 - 1.0).max(0.0);
        let last = (self.total - 1) as f64;
        let s = (step as f64).min(last);
        if s <= peak && peak > 0.0 {
            start + (self.max_lr - start) * s / peak
        } else {
            self.max_lr + (end - self.max_lr) * (s - peak) / (last - peak).max(1.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warms_up_then_anneals_linearly() {
        let s = OneCycle::for_run(2e-4, 9900, 0.01); // total 10000, peak at step 99
        assert!((s.lr(0) - 8e-6).abs() < 1e-15);
        assert!((s.lr(99) - 2e-4).abs() < 1e-15);
        assert!((s.lr(49) - (8e-6 + (2e-4 - 8e-6) * 49.0 / 99.0)).abs() < 1e-15);
        assert!((s.lr(9999) - 8e-10).abs() < 1e-18);
        assert!(s.lr(5000) < s.lr(4000));
    }
}
