//! The planner's parallel map over independent starts, on persistent worker threads.
//!
//! Spawning scoped threads costs 60-120 us per spawn on the 2-core VM this project is
//! measured on, paid three times per solve on its critical path (exploration, polish, fine
//! solves). The rayon pools below are created once per thread count and reused; a dispatch
//! to sleeping workers is a wake-up, not a spawn. The order of the results is the order of
//! the items, and every item is computed the same way on any thread, so the answer does not
//! depend on the thread count.
use rayon::prelude::*;
use rayon::ThreadPool;
use std::sync::Mutex;

/// Pools by thread count, created on first use and kept for the life of the process.
static POOLS: Mutex<Vec<(usize, &'static ThreadPool)>> = Mutex::new(Vec::new());

/// The pool of `threads` workers (`None` if it cannot be created).
fn pool(threads: usize) -> Option<&'static ThreadPool> {
    let mut pools = POOLS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(&(_, p)) = pools.iter().find(|(n, _)| *n == threads) {
        return Some(p);
    }
    let p = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("idvd-slew-{i}"))
        .build()
        .ok()?;
    let p: &'static ThreadPool = Box::leak(Box::new(p));
    pools.push((threads, p));
    Some(p)
}

/// The worker count `threads` stands for (0: the machine's available parallelism).
fn resolve(threads: usize) -> usize {
    match threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t,
    }
}

/// Run `f` on a worker of the pool of `threads` workers, so that the parallel maps inside
/// it start on the current worker and hand off only what the others steal (a map issued
/// from outside the pool waits for a worker to wake for every dispatch).
pub(super) fn within<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    let threads = resolve(threads);
    match pool(threads).filter(|_| threads > 1) {
        Some(p) if !in_pool(p) => p.install(f),
        _ => f(),
    }
}

/// Whether the current thread is a worker of `p`.
fn in_pool(p: &ThreadPool) -> bool {
    p.current_thread_index().is_some()
}

/// `f` over `items` on up to `threads` workers (0: the machine's available parallelism),
/// results in the order of `items`; one item per task (the starts differ in cost).
pub(super) fn par_map<I: Sync, R: Send>(
    threads: usize,
    items: &[I],
    f: impl Fn(&I) -> R + Sync,
) -> Vec<R> {
    let threads = resolve(threads);
    let map = || items.par_iter().with_max_len(1).map(&f).collect();
    match pool(threads).filter(|_| threads > 1 && items.len() > 1) {
        Some(p) if in_pool(p) => map(),
        Some(p) => p.install(map),
        None => items.iter().map(f).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::{par_map, within};

    #[test]
    fn results_keep_the_order_of_the_items_for_any_thread_count() {
        let items: Vec<u64> = (0..37).collect();
        let serial: Vec<u64> = items.iter().map(|v| v * v + 1).collect();
        for threads in [0, 1, 2, 3, 8] {
            assert_eq!(par_map(threads, &items, |v| v * v + 1), serial, "{threads}");
        }
        assert!(par_map(2, &[] as &[u64], |v| *v).is_empty());
        // from a worker of the same pool (the planner's case) and of another pool
        for threads in [2, 3] {
            let inner = within(2, || par_map(threads, &items, |v| v * v + 1));
            assert_eq!(inner, serial, "within, {threads}");
        }
    }

    #[test]
    fn work_runs_on_more_than_one_thread_when_asked() {
        let items: Vec<usize> = (0..16).collect();
        let ids = par_map(2, &items, |_| {
            std::thread::sleep(std::time::Duration::from_millis(2));
            std::thread::current().id()
        });
        let first = ids[0];
        assert!(
            ids.iter().any(|&t| t != first),
            "all items ran on one thread"
        );
    }
}
