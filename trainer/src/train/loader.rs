//! Data loading off the training thread: the micro-batches ahead of the step are decoded and
//! augmented on worker threads. Each micro-batch stays a function of its index alone (the run's
//! seed and the index: `run::micro_batch`), and the step takes them in index order, so what a
//! step trains on does not depend on the number of workers, their timing, or a resume.

use std::ops::Range;
use std::sync::mpsc::{Receiver, sync_channel};
use std::thread::Scope;

/// How many loader threads, and how many items each may hold ready.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoaderConfig {
    pub workers: usize,
    pub ahead: usize,
}

impl Default for LoaderConfig {
    /// Two workers, two items each: a CPU step takes seconds and a frame's decoding and
    /// augmentation tens of milliseconds; a GPU run raises `workers` (`--loader-workers`).
    fn default() -> Self {
        Self {
            workers: 2,
            ahead: 2,
        }
    }
}

/// Items `make(u)` for `u` in a range, made on worker threads and handed out in order.
/// Worker `w` makes every `workers`-th item from `start + w`, at most `ahead` before it is
/// taken; dropping the `Prefetch` stops the workers after the item they are making.
pub struct Prefetch<T> {
    queues: Vec<Receiver<T>>,
    start: usize,
    next: usize,
}

impl<T: Send> Prefetch<T> {
    pub fn spawn<'scope, 'env, F>(
        scope: &'scope Scope<'scope, 'env>,
        items: Range<usize>,
        cfg: LoaderConfig,
        make: &'env F,
    ) -> Self
    where
        F: Fn(usize) -> T + Sync,
        T: 'scope,
    {
        let workers = cfg.workers.max(1);
        let queues = (0..workers)
            .map(|w| {
                let (tx, rx) = sync_channel(cfg.ahead.max(1));
                let mine = items.clone().skip(w).step_by(workers);
                scope.spawn(move || {
                    for u in mine {
                        if tx.send(make(u)).is_err() {
                            break;
                        }
                    }
                });
                rx
            })
            .collect();
        Self {
            queues,
            start: items.start,
            next: items.start,
        }
    }

    /// The next item in order; `None` past the range (or if its worker died).
    pub fn next_item(&mut self) -> Option<T> {
        let w = (self.next - self.start) % self.queues.len().max(1);
        let item = self.queues.get(w)?.recv().ok()?;
        self.next += 1;
        Some(item)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn items_come_in_order_whatever_the_workers_timing() {
        // Items with uneven, reversed costs: the later ones are ready first.
        let make = |u: usize| {
            std::thread::sleep(Duration::from_millis(((20 - u) % 7) as u64));
            u * u
        };
        for workers in [1, 2, 3, 5] {
            let got: Vec<usize> = std::thread::scope(|s| {
                let cfg = LoaderConfig { workers, ahead: 2 };
                let mut p = Prefetch::spawn(s, 4..20, cfg, &make);
                std::iter::from_fn(|| p.next_item()).collect()
            });
            assert_eq!(got, (4..20).map(|u| u * u).collect::<Vec<_>>(), "{workers}");
        }
    }

    #[test]
    fn dropping_it_stops_the_workers() {
        let made = std::sync::atomic::AtomicUsize::new(0);
        let make = |u: usize| {
            made.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            u
        };
        std::thread::scope(|s| {
            let mut p = Prefetch::spawn(s, 0..1_000_000, LoaderConfig::default(), &make);
            assert_eq!(p.next_item(), Some(0));
            assert_eq!(p.next_item(), Some(1));
        });
        // Two workers, each at most `ahead` items queued plus one in hand, then stopped.
        let n = made.load(std::sync::atomic::Ordering::Relaxed);
        assert!(n <= 2 + 2 * (2 + 2), "{n} items made");
    }
}
