//! Several cores for one frame, without allocation: the caller hands the core an
//! [`Executor`] (the host implements it with threads, an ECU image with its cores) and the
//! convolutions split each pass's output channels between its workers. Every output value is
//! computed by exactly the same operations whichever worker computes it, so the result is
//! bit-identical for any number of workers; each worker has its own accumulators and window
//! of input rows in the scratch, which is why the scratch is planned for a worker count.

use crate::Error;

/// Most workers one call uses (more are not asked for).
pub const MAX_WORKERS: usize = 16;

/// Runs a kernel's jobs in parallel.
pub trait Executor {
    /// Workers the jobs of one call may run on (1 ..= [`MAX_WORKERS`]; the scratch is planned
    /// for this many).
    fn workers(&self) -> usize;

    /// Runs every job once, each on one worker (at most [`Executor::workers`] jobs), and
    /// returns when all have returned.
    fn run(&self, jobs: &mut [&mut (dyn FnMut() + Send)]);
}

/// One worker: the caller's thread.
#[derive(Clone, Copy, Debug, Default)]
pub struct Serial;

impl Executor for Serial {
    fn workers(&self) -> usize {
        1
    }

    fn run(&self, jobs: &mut [&mut (dyn FnMut() + Send)]) {
        for job in jobs {
            job();
        }
    }
}

/// `job(part)` for every part on `exec`'s workers (parts.len() ≤ workers); the first error.
pub fn for_each<P: Send>(
    exec: &dyn Executor,
    parts: &mut [P],
    job: &(dyn Fn(&mut P) -> Result<(), Error> + Sync),
) -> Result<(), Error> {
    if parts.len() > MAX_WORKERS {
        return Err(Error::LAYOUT);
    }
    // One part: on the caller's thread, no hand-over.
    if let [part] = parts {
        return job(part);
    }
    // A job the executor never ran leaves its error: wrong output is never silent.
    let mut results = [const { Err::<(), Error>(Error::LAYOUT) }; MAX_WORKERS];
    let mut closures = heapless::Vec::<_, MAX_WORKERS>::new();
    for (part, result) in parts.iter_mut().zip(&mut results) {
        let closure = move || *result = job(part);
        closures.push(closure).map_err(|_| Error::LAYOUT)?;
    }
    // Pushed, not collected: heapless's `FromIterator` panics on overflow.
    let mut jobs = heapless::Vec::<&mut (dyn FnMut() + Send), MAX_WORKERS>::new();
    for c in closures.iter_mut() {
        jobs.push(c).map_err(|_| Error::LAYOUT)?;
    }
    exec.run(&mut jobs);
    drop(jobs);
    drop(closures);
    let ran = parts.len();
    results
        .into_iter()
        .take(ran)
        .find(Result::is_err)
        .unwrap_or(Ok(()))
}

/// Below this many output elements a kernel's work is not split: handing it to another core
/// would cost more than it saves.
pub const MIN_SPLIT: usize = 1 << 14;

/// What [`in_parts`] runs on each part.
pub type PartJob<'f, T, U> = dyn Fn(usize, &mut [T], &[U]) -> Result<(), Error> + Sync + 'f;

/// `f(first, dst_part, src_part)` over `dst` and `src` cut at the same unit boundaries (units
/// of `units.0` elements of `dst`, `units.1` of `src`, as many of each) into one part per
/// worker, `first` the index of the part's first unit; serial below [`MIN_SPLIT`] elements.
pub fn in_parts<T: Send, U: Sync>(
    (exec, workers): (&dyn Executor, usize),
    (dst, src): (&mut [T], &[U]),
    units: (usize, usize),
    f: &PartJob<'_, T, U>,
) -> Result<(), Error> {
    let n = dst.len() / units.0.max(1);
    if n * units.0 != dst.len() || n * units.1 != src.len() {
        return Err(Error::LAYOUT);
    }
    let used = workers.min(n).min(dst.len() / MIN_SPLIT).max(1);
    if used == 1 {
        return f(0, dst, src);
    }
    let mut parts = heapless::Vec::<(usize, &mut [T], &[U]), MAX_WORKERS>::new();
    let (mut d, mut s) = (dst, src);
    for i in 0..used {
        let range = share(n, i, used);
        let (dh, dt) = core::mem::take(&mut d)
            .split_at_mut_checked(range.len() * units.0)
            .ok_or(Error::LAYOUT)?;
        let (sh, st) = s
            .split_at_checked(range.len() * units.1)
            .ok_or(Error::LAYOUT)?;
        parts
            .push((range.start, dh, sh))
            .map_err(|_| Error::LAYOUT)?;
        (d, s) = (dt, st);
    }
    for_each(exec, &mut parts, &|(first, d, s)| f(*first, d, s))
}

/// The kernel calls of a worker's output channels `chans`: consecutive ranges of at most
/// `group` channels, as even as that allows (64 channels on two workers: 32 each, in calls of
/// 5, 5, 6, 5, 5, 6), so that workers' shares differ by one channel, not by a group. Each
/// output value is computed the same way in a call of any width, so the split changes no bit.
pub fn groups_of(
    chans: core::ops::Range<usize>,
    group: usize,
) -> impl Iterator<Item = core::ops::Range<usize>> + Clone {
    let n = chans.len();
    let calls = n.div_ceil(group.max(1));
    (0..calls).map(move |j| {
        let r = share(n, j, calls);
        chans.start + r.start..chans.start + r.end
    })
}

/// The range of `n` items worker `i` of `workers` takes (contiguous, sizes differing by at
/// most one).
pub fn share(n: usize, i: usize, workers: usize) -> core::ops::Range<usize> {
    let w = workers.max(1);
    (n * i / w)..(n * (i + 1) / w)
}

#[cfg(test)]
pub(crate) mod tests {
    extern crate std;
    use super::*;

    /// One std thread per job: what a host gives the core.
    pub(crate) struct Threads(pub usize);

    impl Executor for Threads {
        fn workers(&self) -> usize {
            self.0
        }

        fn run(&self, jobs: &mut [&mut (dyn FnMut() + Send)]) {
            std::thread::scope(|s| {
                for job in jobs.iter_mut() {
                    s.spawn(job);
                }
            });
        }
    }

    #[test]
    fn shares_cover_every_item_once_in_order() {
        for n in 0..20 {
            for w in 1..7 {
                let ends: std::vec::Vec<_> = (0..w).map(|i| share(n, i, w)).collect();
                assert_eq!(ends[0].start, 0);
                assert_eq!(ends[w - 1].end, n);
                assert!(ends.windows(2).all(|p| p[0].end == p[1].start));
                assert!(
                    ends.iter()
                        .all(|r| r.len() == n / w || r.len() == n / w + 1)
                );
            }
        }
    }

    #[test]
    fn groups_tile_a_share_with_calls_of_at_most_a_group() {
        let calls: std::vec::Vec<_> = groups_of(3..35, 6).collect();
        assert_eq!(calls, [3..8, 8..13, 13..19, 19..24, 24..29, 29..35]);
        for n in 0..40 {
            for group in 1..9 {
                let calls: std::vec::Vec<_> = groups_of(5..5 + n, group).collect();
                assert_eq!(calls.len(), n.div_ceil(group));
                assert!(calls.iter().all(|r| !r.is_empty() && r.len() <= group));
                assert!(calls.windows(2).all(|p| p[0].end == p[1].start));
                assert_eq!(calls.first().map_or(5, |r| r.start), 5);
                assert_eq!(calls.last().map_or(5 + n, |r| r.end), 5 + n);
            }
        }
    }

    #[test]
    fn every_part_runs_once_and_the_first_error_comes_back() {
        let mut parts = [0u32; 5];
        for_each(&Threads(5), &mut parts, &|p: &mut u32| {
            *p += 1;
            Ok(())
        })
        .unwrap();
        assert_eq!(parts, [1; 5]);
        parts[3] = 7;
        let e = for_each(&Threads(5), &mut parts, &|p: &mut u32| match *p {
            7 => Err(Error::NoClasses),
            _ => Ok(()),
        });
        assert_eq!(e, Err(Error::NoClasses));
        // More parts than workers a call may use: refused, nothing run.
        let mut many = [0u32; MAX_WORKERS + 1];
        let e = for_each(&Threads(1), &mut many, &|p: &mut u32| {
            *p += 1;
            Ok(())
        });
        assert_eq!((e, many), (Err(Error::LAYOUT), [0; MAX_WORKERS + 1]));
    }

    /// An executor that drops its jobs.
    struct Lazy;

    impl Executor for Lazy {
        fn workers(&self) -> usize {
            2
        }

        fn run(&self, _: &mut [&mut (dyn FnMut() + Send)]) {}
    }

    #[test]
    fn jobs_an_executor_never_ran_are_an_error() {
        let mut parts = [0u32; 2];
        let e = for_each(&Lazy, &mut parts, &|p: &mut u32| {
            *p = 1;
            Ok(())
        });
        assert_eq!((e, parts), (Err(Error::LAYOUT), [0, 0]));
    }

    #[test]
    fn in_parts_cuts_at_unit_boundaries_and_covers_everything_once() {
        use core::sync::atomic::{AtomicUsize, Ordering};
        let units = 2 * MIN_SPLIT;
        let src: std::vec::Vec<u32> = (0..3 * units as u32).collect();
        for (workers, calls) in [(1, 1), (3, 3)] {
            let mut dst = std::vec![0u32; 2 * units];
            let called = AtomicUsize::new(0);
            in_parts(
                (&Threads(workers), workers),
                (&mut dst, &src),
                (2, 3),
                &|first, d, s| {
                    called.fetch_add(1, Ordering::Relaxed);
                    assert_eq!((d.len() / 2, d.len() % 2), (s.len() / 3, 0));
                    assert_eq!(s.first(), Some(&(3 * first as u32)));
                    for (d, s) in d.chunks_exact_mut(2).zip(s.chunks_exact(3)) {
                        d.copy_from_slice(&[s[0], s[1] + s[2]]);
                    }
                    Ok(())
                },
            )
            .unwrap();
            assert_eq!(called.into_inner(), calls);
            for (u, d) in dst.chunks_exact(2).enumerate() {
                let s = 3 * u as u32;
                assert_eq!(d, [s, 2 * s + 3], "unit {u}");
            }
        }
        // Below MIN_SPLIT elements: one part.
        let mut small = [0u8; 100];
        let called = AtomicUsize::new(0);
        in_parts(
            (&Threads(3), 3),
            (&mut small, &[(); 0]),
            (1, 0),
            &|_, _, _| {
                called.fetch_add(1, Ordering::Relaxed);
                Ok(())
            },
        )
        .unwrap();
        assert_eq!(called.into_inner(), 1);
    }
}
