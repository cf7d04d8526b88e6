//! Activation ranges from calibration frames: the core's f32 network (which matches the
//! trainer to 1e−6) runs each frame and hands every layer output ("tap") to [`Ranges`].

use s3m_core::{Image, Model, Observer, Outputs, Stage, TapData};
use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

/// How a tensor's range is chosen from what calibration saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RangeMethod {
    /// The smallest and largest value seen.
    MinMax,
    /// The given percentile of each tail (e.g. 99.99: the 0.01 % most extreme values of each
    /// side saturate), from a deterministic sample of every tap's values.
    Percentile(f64),
}

impl fmt::Display for RangeMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RangeMethod::MinMax => f.write_str("minmax"),
            RangeMethod::Percentile(p) => write!(f, "percentile:{p}"),
        }
    }
}

impl FromStr for RangeMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}`: expected minmax or percentile:P with 50 < P ≤ 100");
        match s.split_once(':') {
            None if s == "minmax" => Ok(RangeMethod::MinMax),
            Some(("percentile", p)) => {
                let p: f64 = p.parse().map_err(|_| bad())?;
                match p > 50.0 && p <= 100.0 {
                    true => Ok(RangeMethod::Percentile(p)),
                    false => Err(bad()),
                }
            }
            _ => Err(bad()),
        }
    }
}

/// Values kept per tap for percentiles: about this many per frame and tap.
const SAMPLES_PER_FRAME: usize = 8192;

/// Per tap: the extremes and a strided sample of its values over all frames.
#[derive(Debug, Default, Clone)]
pub struct TapStats {
    pub min: f64,
    pub max: f64,
    pub count: u64,
    samples: Vec<f32>,
}

impl TapStats {
    fn add(&mut self, data: &[f32]) {
        if self.count == 0 {
            self.min = f64::INFINITY;
            self.max = f64::NEG_INFINITY;
        }
        for &v in data {
            self.min = self.min.min(f64::from(v));
            self.max = self.max.max(f64::from(v));
        }
        self.count += data.len() as u64;
        let step = data.len().div_ceil(SAMPLES_PER_FRAME).max(1);
        self.samples.extend(data.iter().step_by(step));
    }

    /// The range by `method`.
    pub fn range(&self, method: RangeMethod) -> (f64, f64) {
        match method {
            RangeMethod::MinMax => (self.min, self.max),
            RangeMethod::Percentile(p) => {
                let mut s = self.samples.clone();
                s.sort_by(f32::total_cmp);
                let at = |q: f64| {
                    let i = ((s.len() - 1) as f64 * q).round() as usize;
                    f64::from(s[i])
                };
                let tail = 1.0 - p / 100.0;
                (at(tail).max(self.min), at(1.0 - tail).min(self.max))
            }
        }
    }
}

/// Every tap's statistics, by name, over the frames run so far.
#[derive(Debug, Default)]
pub struct Ranges {
    pub taps: BTreeMap<String, TapStats>,
    /// Tap names in forward order, as the first frame emitted them.
    pub order: Vec<String>,
    frames: usize,
}

impl Observer for Ranges {
    fn stage(&mut self, _: Stage) {}
    fn wants_taps(&self) -> bool {
        true
    }
    fn tap(&mut self, name: &str, _shape: [usize; 3], data: TapData<'_>) {
        if let TapData::F32(values) = data {
            if self.frames == 0 {
                self.order.push(name.to_string());
            }
            self.taps.entry(name.to_string()).or_default().add(values);
        }
    }
}

impl Ranges {
    /// Runs `model` on one pair (RGB8, `h`×`w`) and records its taps. (The core's error is
    /// returned once per frame: its size costs nothing.)
    #[allow(clippy::result_large_err)]
    pub fn run(
        &mut self,
        model: &Model,
        scratch: &mut Vec<f32>,
        (left, right): (&[u8], &[u8]),
        (h, w): (usize, usize),
    ) -> Result<(), s3m_core::Error> {
        let need = model.scratch_len(h, w)?;
        scratch.resize(need, 0.0);
        let image = |rgb| Image {
            rgb,
            height: h,
            width: w,
        };
        model.infer(
            &image(left),
            &image(right),
            scratch,
            &mut Outputs::default(),
            self,
        )?;
        self.frames += 1;
        Ok(())
    }

    pub fn frames(&self) -> usize {
        self.frames
    }
}
