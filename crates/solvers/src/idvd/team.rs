//! A team of persistent helper threads that run one closure together with the calling
//! thread ([`run`]), for the planner's parallel maps.
//!
//! Why not a general pool: a solve lasts a few milliseconds, about as long as a sleeping
//! thread can take to run again after it is woken on a small virtual machine, so a pool whose
//! workers sleep as soon as they run out of work leaves one thread to run most starts. Here
//! the calling thread is itself a participant (no hand-off), and an idle helper spins for
//! [`SPIN`] before it sleeps, like the OpenMP runtimes do (`OMP_WAIT_POLICY`,
//! `KMP_BLOCKTIME`): a solve that follows another within that time finds it awake. The cost
//! is up to [`SPIN`] of one core per helper after each parallel stage (docs/performance.md
//! gives the measurements behind the design).
//!
//! One closure runs at a time per team; a second caller (another thread, or a parallel map
//! nested inside a participant) runs its closure alone, on its own thread. Helpers that have
//! not joined when the caller's participation ends are not waited for: the caller closes the
//! job and waits only for those already running it.
use std::any::Any;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicPtr, AtomicU64, AtomicUsize, Ordering::*};
use std::sync::{Condvar, Mutex, TryLockError};
use std::time::{Duration, Instant};

/// How long an idle helper spins (checking for a new job) before it sleeps.
pub(super) const SPIN: Duration = Duration::from_millis(2);

/// The `state` bit that says the current job accepts helpers (the other bits count the
/// helpers running it).
const OPEN: usize = 1 << (usize::BITS - 1);

/// A closure shared with the helpers, and the first panic of a helper running it.
struct Job<'a> {
    work: &'a (dyn Fn() + Sync),
    panic: Mutex<Option<Box<dyn Any + Send>>>,
}

/// The helpers' shared state.
struct Team {
    /// Held by the caller whose job the team runs.
    busy: Mutex<()>,
    /// [`OPEN`] and the number of helpers running the job.
    state: AtomicUsize,
    /// Incremented for every job (a helper joins each job at most once).
    epoch: AtomicU64,
    /// The job; valid while `state` is not 0 (its owner waits for that before returning).
    job: AtomicPtr<Job<'static>>,
    /// Helpers asleep (or about to be) on `wake`.
    sleepers: AtomicUsize,
    lock: Mutex<()>,
    wake: Condvar,
}

/// Teams by size (participants, caller included), created on first use and kept for the
/// life of the process.
static TEAMS: Mutex<Vec<(usize, &'static Team)>> = Mutex::new(Vec::new());

/// The team of `threads` participants (`None` for one, or if its threads cannot start).
fn team(threads: usize) -> Option<&'static Team> {
    if threads <= 1 {
        return None;
    }
    let mut teams = TEAMS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(&(_, t)) = teams.iter().find(|(n, _)| *n == threads) {
        return Some(t);
    }
    let t: &'static Team = Box::leak(Box::new(Team {
        busy: Mutex::new(()),
        state: AtomicUsize::new(0),
        epoch: AtomicU64::new(0),
        job: AtomicPtr::new(std::ptr::null_mut()),
        sleepers: AtomicUsize::new(0),
        lock: Mutex::new(()),
        wake: Condvar::new(),
    }));
    // (a team with fewer helpers than asked for is still correct, only slower)
    let started = (1..threads)
        .take_while(|i| {
            std::thread::Builder::new()
                .name(format!("idvd-plan-{threads}-{i}"))
                // exact Hessians of the larger models keep hyper-dual numbers of a few
                // thousand components on the stack (reserved, not committed, memory)
                .stack_size(HELPER_STACK)
                .spawn(move || t.helper())
                .is_ok()
        })
        .count();
    if started == 0 {
        return None;
    }
    teams.push((threads, t));
    Some(t)
}

/// Stack of a helper thread, bytes.
const HELPER_STACK: usize = 256 << 20;

/// The sizes of the teams created so far.
#[cfg(test)]
pub(super) fn sizes() -> Vec<usize> {
    TEAMS.lock().unwrap().iter().map(|t| t.0).collect()
}

/// Run `work` on the calling thread and, at the same time, on the helpers of the team of
/// `threads` participants that join before the caller's `work` returns; returns when every
/// participant has returned. `work` must therefore be a loop that takes its items from
/// shared state and returns when none are left. A panic of any participant reaches the
/// caller (after the others have returned).
pub(super) fn run(threads: usize, work: &(dyn Fn() + Sync)) {
    let Some(t) = team(threads) else {
        return work();
    };
    let _busy = match t.busy.try_lock() {
        Ok(g) => g,
        Err(TryLockError::Poisoned(g)) => g.into_inner(),
        // another caller's job (or ours, from inside a participant): run alone
        Err(TryLockError::WouldBlock) => return work(),
    };
    let job = Job {
        work,
        panic: Mutex::new(None),
    };
    // SAFETY: the pointer is read by helpers only between a successful `join` and their
    // decrement of `state`, and this function does not return (or unwind) before `state`
    // is 0 after the job was closed, so `job` outlives every use.
    let erased = &job as *const Job<'_> as *mut Job<'static>;
    t.job.store(erased, Release);
    t.epoch.fetch_add(1, SeqCst);
    t.state.store(OPEN, SeqCst);
    if t.sleepers.load(SeqCst) > 0 {
        let _l = t.lock.lock().unwrap_or_else(|e| e.into_inner());
        t.wake.notify_all();
    }
    let mine = catch_unwind(AssertUnwindSafe(work));
    // close the job and wait for the helpers that joined it
    t.state.fetch_and(!OPEN, SeqCst);
    let mut wait = Backoff::new();
    while t.state.load(Acquire) != 0 {
        wait.pause();
    }
    t.job.store(std::ptr::null_mut(), Release);
    if let Err(p) = mine {
        resume_unwind(p);
    }
    let helper_panic = job.panic.lock().unwrap_or_else(|e| e.into_inner()).take();
    if let Some(p) = helper_panic {
        resume_unwind(p);
    }
}

/// The steps of a busy wait: spin hints, and yields to other threads once it has lasted
/// [`SPIN`] (yielding earlier lets a woken helper join late).
pub(super) struct Backoff {
    spins: u32,
    since: Instant,
    long: bool,
}

impl Backoff {
    /// A wait starting now.
    pub(super) fn new() -> Self {
        Self {
            spins: 0,
            since: Instant::now(),
            long: false,
        }
    }

    /// One step; `true` once the wait has lasted [`SPIN`].
    pub(super) fn pause(&mut self) -> bool {
        if self.long {
            std::thread::yield_now();
            return true;
        }
        std::hint::spin_loop();
        self.spins = self.spins.wrapping_add(1);
        if self.spins % 64 == 0 && self.since.elapsed() > SPIN {
            self.long = true;
        }
        self.long
    }
}

impl Team {
    /// Whether a job this helper has not joined yet is open.
    fn fresh(&self, last: u64) -> bool {
        self.epoch.load(SeqCst) != last && self.state.load(SeqCst) & OPEN != 0
    }

    /// Count this helper in, if the job is still open.
    fn join(&self) -> bool {
        let mut s = self.state.load(Acquire);
        while s & OPEN != 0 {
            match self.state.compare_exchange_weak(s, s + 1, AcqRel, Acquire) {
                Ok(_) => return true,
                Err(now) => s = now,
            }
        }
        false
    }

    /// A helper's life: wait for a job (spinning for [`SPIN`], then asleep), run it, repeat.
    fn helper(&'static self) {
        // (epochs start at 0, the first job is 1: a helper that starts late still joins it)
        let mut last = 0;
        loop {
            let mut wait = Backoff::new();
            while !(self.fresh(last) && self.join()) {
                if wait.pause() {
                    let mut l = self.lock.lock().unwrap_or_else(|e| e.into_inner());
                    self.sleepers.fetch_add(1, SeqCst);
                    while !self.fresh(last) {
                        l = self.wake.wait(l).unwrap_or_else(|e| e.into_inner());
                    }
                    self.sleepers.fetch_sub(1, SeqCst);
                    wait = Backoff::new();
                }
            }
            // (joined: the job and its epoch cannot change until this helper leaves it)
            last = self.epoch.load(SeqCst);
            // SAFETY: see `run`; the pointer is the open job's while this helper is counted
            let job = unsafe { &*self.job.load(Acquire) };
            if let Err(p) = catch_unwind(AssertUnwindSafe(job.work)) {
                let mut first = job.panic.lock().unwrap_or_else(|e| e.into_inner());
                first.get_or_insert(p);
            }
            self.state.fetch_sub(1, Release);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::run;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;

    /// Items 0..n, each taken once by whichever participant gets it; returns the threads
    /// that took them.
    fn spread(threads: usize, n: usize) -> Vec<std::thread::ThreadId> {
        let next = AtomicUsize::new(0);
        let took = Mutex::new(vec![None; n]);
        run(threads, &|| loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            if i >= n {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
            took.lock().unwrap()[i] = Some(std::thread::current().id());
        });
        let took = took.into_inner().unwrap();
        took.into_iter()
            .map(|t| t.expect("every item taken"))
            .collect()
    }

    #[test]
    fn every_item_runs_once_and_helpers_take_part() {
        // (team sizes no other test uses: a busy team runs a second caller's work alone)
        for threads in [1, 5, 7] {
            let ids = spread(threads, 40);
            let me = std::thread::current().id();
            let others = ids.iter().filter(|&&t| t != me).count();
            if threads == 1 {
                assert_eq!(others, 0);
            } else {
                assert!(others > 0, "{threads}: all 40 items on the caller");
            }
        }
    }

    #[test]
    fn nested_and_concurrent_callers_run_alone_and_finish() {
        // nested: a participant's own `run` finds the team busy and runs on its thread
        let inner = AtomicUsize::new(0);
        let next = AtomicUsize::new(0);
        run(2, &|| {
            while next.fetch_add(1, Ordering::Relaxed) < 4 {
                let n = AtomicUsize::new(0);
                run(2, &|| {
                    n.fetch_add(1, Ordering::Relaxed);
                });
                inner.fetch_add(n.load(Ordering::Relaxed), Ordering::Relaxed);
            }
        });
        assert_eq!(inner.load(Ordering::Relaxed), 4);
        // concurrent callers on the same team
        let handles: Vec<_> = (0..4)
            .map(|_| std::thread::spawn(|| spread(2, 12).len()))
            .collect();
        for h in handles {
            assert_eq!(h.join().unwrap(), 12);
        }
    }

    #[test]
    fn a_helper_panic_reaches_the_caller_and_the_team_goes_on() {
        let next = AtomicUsize::new(0);
        let r = std::panic::catch_unwind(|| {
            run(2, &|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= 20 {
                    return;
                }
                std::thread::sleep(std::time::Duration::from_millis(1));
                assert!(i != 7, "item 7");
            })
        });
        assert!(r.is_err());
        assert_eq!(spread(2, 10).len(), 10);
    }

    #[test]
    fn a_sleeping_helper_is_woken() {
        // (a team size no other test uses)
        spread(9, 4);
        std::thread::sleep(super::SPIN * 3);
        let ids = spread(9, 30);
        let me = std::thread::current().id();
        assert!(ids.iter().any(|&t| t != me), "the helper never woke");
    }
}
