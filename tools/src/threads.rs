//! The host's [`Executor`] for the core: `--threads N` workers for one frame's layers, a rayon
//! pool whose threads stay up between layers (a layer's jobs take from a few microseconds to
//! milliseconds, so spawning threads per layer would cost more than some of them). One
//! thread runs the jobs on the caller's thread, with no pool.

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
                    .num_threads(n)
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
        match &self.pool {
            None => jobs.iter_mut().for_each(|job| job()),
            Some(pool) => pool.scope(|s| {
                for job in jobs.iter_mut() {
                    s.spawn(move |_| job());
                }
            }),
        }
    }
}
