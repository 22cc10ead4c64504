//! The process-wide thread count and a deterministic parallel map.
//!
//! Work is split into items whose boundaries do not depend on the thread count (frequency
//! points, fixed sample blocks); each item is computed by the same code whichever thread runs it,
//! and the results are returned (and combined by the caller) in item order. So any thread count
//! gives the same bits: threads only change which core computes an item, never what is summed
//! with what.

use std::cell::Cell;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The largest thread count [`set_threads`] accepts.
pub const MAX_THREADS: usize = 256;

/// 0: not set, use [`std::thread::available_parallelism`].
static THREADS: AtomicUsize = AtomicUsize::new(0);

/// Sets the number of threads the library may use (clamped to `1 ..= MAX_THREADS`); `0` returns
/// to the default, all the machine's cores.
pub fn set_threads(n: usize) {
    THREADS.store(n.min(MAX_THREADS), Ordering::Relaxed);
}

/// Serialises [`with_threads`], so that callers comparing thread counts (tests) do not change
/// each other's count halfway.
static WITH_THREADS: Mutex<()> = Mutex::new(());

/// `f()` with the thread count set to `n` ([`set_threads`]), the previous count restored after
/// (also when `f` panics). Calls are serialised by a process-wide lock (so `f` must not call
/// `with_threads` itself); a bare [`set_threads`] elsewhere is not.
pub fn with_threads<T>(n: usize, f: impl FnOnce() -> T) -> T {
    struct Restore(usize);
    impl Drop for Restore {
        fn drop(&mut self) {
            THREADS.store(self.0, Ordering::Relaxed);
        }
    }
    let _lock = WITH_THREADS.lock().unwrap_or_else(|e| e.into_inner());
    let _restore = Restore(THREADS.load(Ordering::Relaxed));
    set_threads(n);
    f()
}

thread_local! {
    /// Set on the threads [`map_indexed`] spawns: parallel work inside an item (a frequency grid
    /// inside a Monte Carlo draw) runs on its worker, as the outer map already uses the threads.
    static IN_WORKER: Cell<bool> = const { Cell::new(false) };
}

/// The number of threads the library may use: the value given to [`set_threads`], else the
/// machine's available parallelism; 1 on a thread [`map_indexed`] spawned.
pub fn threads() -> usize {
    if IN_WORKER.with(Cell::get) {
        return 1;
    }
    match THREADS.load(Ordering::Relaxed) {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()).min(MAX_THREADS),
        n => n,
    }
}

/// `f(i)` for every `i < count`, in index order, on up to [`threads`] threads (contiguous runs of
/// indices per thread). `f` must not depend on which thread runs it.
pub fn map_indexed<T: Send>(count: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let workers = threads().min(count);
    if workers <= 1 {
        return (0..count).map(f).collect();
    }
    let per = count.div_ceil(workers);
    let f = &f;
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..workers)
            .map(|w| {
                let range = w * per..((w + 1) * per).min(count);
                scope.spawn(move || {
                    IN_WORKER.with(|w| w.set(true));
                    range.map(f).collect::<Vec<T>>()
                })
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))).collect()
    })
}

/// `f(range)` for [`threads`] contiguous ranges covering `0..count`, in order, one per thread.
/// For work whose every index is computed alone (a frequency point): how the indices are grouped
/// then changes no bit, and each thread sets up its scratch space once.
pub fn map_ranges<T: Send>(count: usize, f: impl Fn(std::ops::Range<usize>) -> T + Sync) -> Vec<T> {
    let workers = threads().min(count).max(1);
    let per = count.div_ceil(workers);
    map_indexed(workers, |w| f((w * per).min(count)..((w + 1) * per).min(count)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_map_keeps_the_index_order_whatever_the_thread_count() {
        let expected: Vec<usize> = (0..37).map(|i| i * i).collect();
        for t in [1, 2, 3, 8] {
            with_threads(t, || {
                assert_eq!(threads(), t);
                assert_eq!(map_indexed(37, |i| i * i), expected);
                let joined: Vec<usize> = map_ranges(37, |r| r.map(|i| i * i).collect::<Vec<_>>()).concat();
                assert_eq!(joined, expected);
            });
        }
        assert!(threads() >= 1);
    }

    /// A map inside an item runs on that item's worker (no threads of threads), in order.
    #[test]
    fn a_nested_map_runs_on_its_worker() {
        let nested = with_threads(3, || {
            map_indexed(6, |i| {
                assert_eq!(threads(), 1);
                let inner = map_indexed(4, |j| (j, std::thread::current().id()));
                let ranges = map_ranges(4, |r| r.len());
                (inner.iter().map(|(j, _)| 10 * i + j).collect::<Vec<_>>(), inner, ranges)
            })
        });
        for (i, (values, inner, ranges)) in nested.into_iter().enumerate() {
            assert_eq!(values, (0..4).map(|j| 10 * i + j).collect::<Vec<_>>());
            assert!(inner.iter().all(|(_, id)| *id == inner[0].1));
            assert_eq!(ranges, [4]);
        }
    }
}
