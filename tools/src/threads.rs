//! The host's [`Executor`] for the core: `--threads N` workers for one frame's layers, a rayon
//! pool whose threads stay up between layers (a layer's jobs take from a few microseconds to
//! milliseconds, so spawning threads per layer would cost more than some of them). The
//! caller's thread is one of the workers: it runs a layer's first job itself while the pool's
//! `N - 1` threads run the others, so a layer wakes one thread fewer and no core idles
//! waiting for the layer to end. One thread runs every job on the caller's thread, no pool.

use crate::CliError;
use s3m_core::exec::{Executor, MAX_WORKERS};

pub struct Threads {
    pool: Option<rayon::ThreadPool>,
    workers: usize,
}

impl Threads {
    /// `n` workers (1 ..= the core's [`MAX_WORKERS`]).
    pub fn new(n: usize) -> Result<Self, CliError> {
        if !(1..=MAX_WORKERS).contains(&n) {
            return Err(
                format!("--threads {n}: the core splits a layer over 1 to {MAX_WORKERS}").into(),
            );
        }
        let pool = match n {
            1 => None,
            _ => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n - 1)
                    .thread_name(|i| format!("s3m-worker-{i}"))
                    .build()
                    .map_err(|e| format!("{n} threads: {e}"))?,
            ),
        };
        Ok(Self { pool, workers: n })
    }
}

impl Executor for Threads {
    fn workers(&self) -> usize {
        self.workers
    }

    fn run(&self, jobs: &mut [&mut (dyn FnMut() + Send)]) {
        match (&self.pool, jobs) {
            (Some(pool), [first, rest @ ..]) => pool.in_place_scope(|s| {
                for job in rest.iter_mut() {
                    s.spawn(move |_| job());
                }
                first();
            }),
            (_, jobs) => jobs.iter_mut().for_each(|job| job()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::infer::predict;
    use s3m_core::{Model, TensorTable};

    /// Both bundled models on a pair large enough that every kind of layer is split: the
    /// same disparity bits and labels on 1, 2 and 3 threads, the caller's thread one of them
    /// (tools/tests/threads.rs compares `s3m infer`'s files, whose PNGs hold 1/256 px).
    #[test]
    fn any_thread_count_gives_the_same_bits() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let (left, right) = s3m_synth::synthetic_pair(320, 96, 6, 3);
        for file in ["edge-synthetic-f16", "edge-synthetic-int8"] {
            let bytes = std::fs::read(root.join(format!("models/{file}.safetensors"))).unwrap();
            let mut table = TensorTable::new();
            let model = Model::new(&bytes, &mut table).unwrap();
            let run = |n| {
                let threads = Threads::new(n).unwrap();
                let mut scratch = Vec::new();
                let p = predict(&model, &left, &right, &mut scratch, &mut (), &threads).unwrap();
                let bits: Vec<u32> = p.disparity.unwrap().iter().map(|d| d.to_bits()).collect();
                (bits, p.labels.unwrap())
            };
            let one = run(1);
            assert!(one.0.iter().any(|&b| b != 0), "{file}: a disparity at all");
            for n in [2, 3] {
                assert!(run(n) == one, "{file}: {n} threads differ from one");
            }
        }
    }
}
