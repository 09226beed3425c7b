//! The planner's parallel maps over independent starts ([`par_map`], and [`pipelined`] for
//! two dependent stages), on persistent worker threads.
//!
//! The workers are the calling thread and the helpers of a [`team`] (persistent threads
//! that spin for a while between jobs; see there why). The order of the results is the order
//! of the items, and every item is computed the same way on any thread, so the answer does
//! not depend on the thread count or on which threads took part.
use super::team;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};

/// The worker count `threads` stands for (0: the machine's available parallelism, looked
/// up once: on Linux the lookup reads the cgroup's CPU quota, tens of microseconds).
fn resolve(threads: usize) -> usize {
    static AVAILABLE: OnceLock<usize> = OnceLock::new();
    match threads {
        0 => *AVAILABLE.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        t => t,
    }
}

/// `f` over `items` on up to `threads` workers (0: the machine's available parallelism),
/// results in the order of `items`; one item at a time per worker (the starts differ in
/// cost).
pub(super) fn par_map<I: Sync, R: Send + Sync>(
    threads: usize,
    items: &[I],
    f: impl Fn(&I) -> R + Sync,
) -> Vec<R> {
    let threads = resolve(threads);
    if threads <= 1 || items.len() <= 1 {
        return items.iter().map(f).collect();
    }
    let results: Vec<OnceLock<R>> = items.iter().map(|_| OnceLock::new()).collect();
    let next = AtomicUsize::new(0);
    team::run(threads, &|| loop {
        let i = next.fetch_add(1, Ordering::Relaxed);
        let Some(item) = items.get(i) else {
            return;
        };
        results[i].get_or_init(|| f(item));
    });
    results
        .into_iter()
        .zip(items)
        .map(|(r, item)| r.into_inner().unwrap_or_else(|| f(item)))
        .collect()
}

/// Work of one [`pipelined`] worker.
enum Job {
    First(usize),
    Second(usize),
}

/// The shared schedule of [`pipelined`].
struct Schedule {
    /// Next item of the first stage.
    next: usize,
    /// First-stage items finished.
    done: usize,
    /// Second stage started, by item.
    started: Vec<bool>,
    /// A worker panicked: the others stop instead of waiting for it.
    failed: bool,
}

/// Marks the schedule failed if a worker unwinds (so the others do not wait forever; the
/// panic itself reaches the caller through [`team::run`]).
struct Abort<'a>(&'a Mutex<Schedule>, bool, &'a AtomicUsize);

impl Drop for Abort<'_> {
    fn drop(&mut self) {
        if self.1 {
            self.0.lock().unwrap_or_else(|e| e.into_inner()).failed = true;
            self.2.fetch_add(1, Ordering::Release);
        }
    }
}

/// Two dependent stages: `first` over `items`, then `select` on all the first results
/// (`(item, result)` in item order; returns the items to keep, in order), then `second` on
/// those. Same results as two [`par_map`]s with `select` between them, but a worker that
/// runs out of first-stage items does not wait for the others: it starts `second` on what
/// `select` keeps among the results finished so far (a guess; one that the final selection
/// drops is discarded). Returns every first result, in item order, and the final selection
/// with its second results.
pub(super) fn pipelined<I, A, B>(
    threads: usize,
    items: &[I],
    first: impl Fn(&I) -> A + Sync,
    select: impl Fn(&[(usize, &A)]) -> Vec<usize> + Sync,
    second: impl Fn(&A) -> B + Sync,
) -> (Vec<A>, Vec<(usize, B)>)
where
    I: Sync,
    A: Send + Sync,
    B: Send + Sync,
{
    let n = items.len();
    let firsts: Vec<OnceLock<A>> = (0..n).map(|_| OnceLock::new()).collect();
    let seconds: Vec<OnceLock<B>> = (0..n).map(|_| OnceLock::new()).collect();
    let finished = || -> Vec<(usize, &A)> {
        let done = firsts.iter().enumerate();
        done.filter_map(|(i, a)| a.get().map(|a| (i, a))).collect()
    };
    let schedule = Mutex::new(Schedule {
        next: 0,
        done: 0,
        started: vec![false; n],
        failed: false,
    });
    // (changes of the schedule a waiting worker watches for, without taking the lock)
    let version = AtomicUsize::new(0);
    let lock = || schedule.lock().unwrap_or_else(|e| e.into_inner());
    let worker = || {
        let mut abort = Abort(&schedule, true, &version);
        loop {
            let job = {
                let mut st = lock();
                loop {
                    if st.failed {
                        abort.1 = false;
                        return;
                    }
                    if st.next < n {
                        st.next += 1;
                        break Job::First(st.next - 1);
                    }
                    let keep = select(&finished());
                    if let Some(&j) = keep.iter().find(|&&j| j < n && !st.started[j]) {
                        st.started[j] = true;
                        break Job::Second(j);
                    }
                    if st.done == n {
                        // the selection is final and every part of it has started
                        abort.1 = false;
                        return;
                    }
                    // (another worker is still on a first-stage item: a busy wait, bounded by
                    // that item, as a sleeping thread is slow to wake; on an atomic, as a
                    // contended lock puts the other worker to sleep)
                    let seen = version.load(Ordering::Acquire);
                    drop(st);
                    let mut wait = team::Backoff::new();
                    while version.load(Ordering::Acquire) == seen {
                        wait.pause();
                    }
                    st = lock();
                }
            };
            match job {
                Job::First(i) => {
                    firsts[i].get_or_init(|| first(&items[i]));
                    lock().done += 1;
                }
                Job::Second(j) => {
                    if let Some(a) = firsts[j].get() {
                        seconds[j].get_or_init(|| second(a));
                    }
                }
            }
            version.fetch_add(1, Ordering::Release);
        }
    };
    let threads = resolve(threads);
    if threads <= 1 || n <= 1 {
        worker();
    } else {
        team::run(threads, &worker);
    }
    // (every item has its first result and every kept one its second; computed here only
    // if a worker stopped early)
    for (i, a) in firsts.iter().enumerate() {
        a.get_or_init(|| first(&items[i]));
    }
    let firsts: Vec<A> = firsts
        .into_iter()
        .filter_map(OnceLock::into_inner)
        .collect();
    let keep = select(&firsts.iter().enumerate().collect::<Vec<_>>());
    let mut seconds = seconds;
    let kept = keep
        .into_iter()
        .filter(|&j| j < n)
        .map(|j| (j, seconds[j].take().unwrap_or_else(|| second(&firsts[j]))))
        .collect();
    (firsts, kept)
}

#[cfg(test)]
mod tests {
    use super::{par_map, pipelined};

    #[test]
    fn results_keep_the_order_of_the_items_for_any_thread_count() {
        let items: Vec<u64> = (0..37).collect();
        let serial: Vec<u64> = items.iter().map(|v| v * v + 1).collect();
        for threads in [0, 1, 2, 3, 8] {
            assert_eq!(par_map(threads, &items, |v| v * v + 1), serial, "{threads}");
        }
        assert!(par_map(2, &[] as &[u64], |v| *v).is_empty());
        // nested in a parallel map of the same team and of another one
        for threads in [2, 3] {
            let inner = par_map(2, &[0, 1], |_| par_map(threads, &items, |v| v * v + 1));
            assert_eq!(
                inner,
                vec![serial.clone(), serial.clone()],
                "nested, {threads}"
            );
        }
    }

    /// Keeps the items within 2 of the smallest value, one per value, smallest first (like
    /// the planner's selection: the lead changes as results come in).
    fn select(done: &[(usize, &i64)]) -> Vec<usize> {
        let mut order: Vec<(usize, i64)> = done.iter().map(|(j, v)| (*j, **v)).collect();
        order.sort_by_key(|c| c.1);
        let Some(lead) = order.first().map(|c| c.1) else {
            return vec![];
        };
        let mut keep: Vec<(usize, i64)> = vec![];
        for (j, v) in order {
            if v <= lead + 2 && !keep.iter().any(|k| k.1 == v) {
                keep.push((j, v));
            }
        }
        keep.into_iter().map(|c| c.0).collect()
    }

    #[test]
    fn pipelined_stages_equal_the_two_maps_with_the_selection_between() {
        let items: Vec<i64> = vec![9, 4, 7, 3, 3, 12, 5, 4, 30];
        // the first stage takes longer for some items, so early guesses differ from the end
        let first = |&v: &i64| {
            std::thread::sleep(std::time::Duration::from_micros(200 * (v as u64 % 5)));
            v - 1
        };
        let second = |&v: &i64| v * 10;
        let firsts: Vec<i64> = items.iter().map(first).collect();
        let keep = select(&firsts.iter().enumerate().collect::<Vec<_>>());
        let want: Vec<(usize, i64)> = keep.iter().map(|&j| (j, second(&firsts[j]))).collect();
        assert_eq!(want.iter().map(|c| c.0).collect::<Vec<_>>(), vec![3, 1, 6]);
        for threads in [1, 2, 3, 0] {
            for _ in 0..5 {
                let (f, kept) = pipelined(threads, &items, first, select, second);
                assert_eq!(f, firsts, "{threads}");
                assert_eq!(kept, want, "{threads}");
            }
            let inner = par_map(2, &[0, 1], |_| {
                pipelined(threads, &items, first, select, second)
            });
            assert!(inner.iter().all(|r| r.1 == want), "nested, {threads}");
        }
        let (f, kept) = pipelined(2, &[] as &[i64], first, select, second);
        assert!(f.is_empty() && kept.is_empty());
        // fewer items than workers: the team asked for, not one of the item count
        // (no other test uses 11 threads or 5 items)
        let few = [4i64, 3, 9, 6, 8];
        let got = pipelined(11, &few, first, select, second);
        assert_eq!(got.1, vec![(1, 20), (0, 30)]);
        let sizes = super::team::sizes();
        assert!(sizes.contains(&11) && !sizes.contains(&5), "{sizes:?}");
    }

    #[test]
    fn a_panicking_first_stage_reaches_the_caller() {
        let items: Vec<i64> = (0..6).collect();
        for threads in [1, 2] {
            let r = std::panic::catch_unwind(|| {
                pipelined(
                    threads,
                    &items,
                    |&v| {
                        std::thread::sleep(std::time::Duration::from_millis(1));
                        assert!(v != 2, "item 2");
                        v
                    },
                    select,
                    |&v| v,
                )
            });
            assert!(r.is_err(), "{threads}");
        }
    }

    #[test]
    fn work_runs_on_more_than_one_thread_when_asked() {
        // (a team size no other test uses: a busy team runs a second caller's map alone)
        let items: Vec<usize> = (0..16).collect();
        let ids = par_map(6, &items, |_| {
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
