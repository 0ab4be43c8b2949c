//! A crew of threads for many small independent jobs a tick: the in-process engine's agent
//! steps (64 robots take about 150 µs a tick on one core, each step a few microseconds).
//!
//! A general pool puts its idle threads to sleep and wakes them for the next batch; on this
//! project's virtual machine a wake-up across cores takes some 25 µs (the iceoryx2 ping-pong
//! across cores in `robowire bench`), and an idle thread sleeps within microseconds, so every
//! tick paid a wake-up: with a rayon pool two threads stepped 64 robots no faster than one.
//! The crew's threads instead stay awake between batches (a few rounds spinning, then
//! yielding the processor between looks, for up to [`AWAKE`]; then they sleep until the next
//! batch wakes them), and the calling thread takes jobs too. Jobs are handed out a few at a time ([`chunk_of`]) from a shared counter, results go back
//! to their job's place: the output does not depend on which thread ran what.

use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// Rounds an idle thread spins on the processor before it yields between rounds.
pub const SPINS: u32 = 256;

/// How long an idle thread waits awake (spinning, then yielding) before it sleeps.
pub const AWAKE: std::time::Duration = std::time::Duration::from_millis(2);

/// Waits until `ready` holds: a few rounds on the processor, then yielding it between looks
/// (a thread that spun without yielding kept a crew thread that shared its core from the
/// work it waited for: every batch took as long as the spinning), for at most `budget`.
/// Whether `ready` held.
fn await_awake(ready: impl Fn() -> bool, budget: Option<std::time::Duration>) -> bool {
    for _ in 0..SPINS {
        if ready() {
            return true;
        }
        std::hint::spin_loop();
    }
    let since = std::time::Instant::now();
    loop {
        if ready() {
            return true;
        }
        if budget.is_some_and(|b| since.elapsed() > b) {
            return false;
        }
        std::thread::yield_now();
    }
}

/// Jobs a thread draws at a time from a batch of `len` over `threads`: about eight draws per
/// thread, so that the threads' counter and their results' neighbouring slots change hands
/// across cores a few times a batch rather than at every job, while the last draws still even
/// out the threads' loads.
fn chunk_of(len: usize, threads: usize) -> usize {
    (len / (8 * threads.max(1))).max(1)
}

/// What a batch asks of each thread: run job `i` for every `i` it draws.
type Task<'a> = dyn Fn(usize) + Sync + 'a;

/// What the threads share.
struct Shared {
    /// Bumped for every batch handed out.
    batch: AtomicU64,
    /// The batch's task while one is out (see [`Crew::map`] for why a borrowed task is safe).
    task: Mutex<Option<&'static Task<'static>>>,
    /// Jobs of the batch, and the next one to draw.
    len: AtomicUsize,
    next: AtomicUsize,
    /// Jobs drawn at a time ([`chunk_of`]).
    chunk: AtomicUsize,
    /// Threads of the crew done with the batch.
    done: AtomicUsize,
    /// A job panicked in a crew thread.
    panicked: AtomicBool,
    stop: AtomicBool,
    /// Per thread: asleep, to be woken for the next batch.
    asleep: Vec<AtomicBool>,
}

impl Shared {
    /// Draws and runs jobs of the batch until none is left.
    fn work(&self, task: &Task<'_>) {
        let len = self.len.load(Ordering::Acquire);
        let chunk = self.chunk.load(Ordering::Acquire).max(1);
        loop {
            let i = self.next.fetch_add(chunk, Ordering::AcqRel);
            if i >= len {
                return;
            }
            for j in i..len.min(i + chunk) {
                task(j);
            }
        }
    }

    /// Crew thread `me`: waits for a batch, works on it, says so; until stopped.
    fn serve(&self, me: usize) {
        let mut seen = 0;
        loop {
            let Some(batch) = self.wait(me, seen) else {
                return;
            };
            seen = batch;
            let task = *self.task.lock().expect("no thread panics holding it");
            if let Some(task) = task {
                if catch_unwind(AssertUnwindSafe(|| self.work(task))).is_err() {
                    self.panicked.store(true, Ordering::Release);
                }
            }
            self.done.fetch_add(1, Ordering::AcqRel);
        }
    }

    /// The next batch after `seen` (`None`: stop), spinning first and then sleeping.
    fn wait(&self, me: usize, seen: u64) -> Option<u64> {
        let news =
            || self.stop.load(Ordering::Acquire) || self.batch.load(Ordering::Acquire) != seen;
        let mut awake = true;
        loop {
            if awake && !await_awake(news, Some(AWAKE)) {
                awake = false;
            }
            if self.stop.load(Ordering::Acquire) {
                return None;
            }
            let b = self.batch.load(Ordering::Acquire);
            if b != seen {
                return Some(b);
            }
            // Sequentially consistent, with the caller's bump and look in `Crew::batch`: either
            // the caller sees the flag and wakes this thread, or this thread sees the batch.
            self.asleep[me].store(true, Ordering::SeqCst);
            if self.batch.load(Ordering::SeqCst) == seen && !self.stop.load(Ordering::Acquire) {
                std::thread::park_timeout(std::time::Duration::from_millis(5));
            }
            self.asleep[me].store(false, Ordering::Release);
        }
    }
}

/// Threads that run batches of jobs with the calling thread.
pub struct Crew {
    shared: Arc<Shared>,
    threads: Vec<JoinHandle<()>>,
}

impl std::fmt::Debug for Crew {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Crew({} threads)", self.count())
    }
}

impl Crew {
    /// A crew of `n` threads in all: the calling thread and `n - 1` of its own.
    pub fn new(n: usize) -> std::io::Result<Crew> {
        let helpers = n.max(1) - 1;
        let shared = Arc::new(Shared {
            batch: AtomicU64::new(0),
            task: Mutex::new(None),
            len: AtomicUsize::new(0),
            next: AtomicUsize::new(0),
            chunk: AtomicUsize::new(1),
            done: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            asleep: (0..helpers).map(|_| AtomicBool::new(false)).collect(),
        });
        let threads = (0..helpers)
            .map(|i| {
                let s = Arc::clone(&shared);
                std::thread::Builder::new()
                    .name(format!("engine-{}", i + 1))
                    .spawn(move || s.serve(i))
            })
            .collect::<std::io::Result<Vec<_>>>()?;
        Ok(Crew { shared, threads })
    }

    /// The threads in all, the caller's included.
    pub fn count(&self) -> usize {
        self.threads.len() + 1
    }

    /// `f` of every item, in the items' order, the jobs shared out over the crew.
    ///
    /// The crew's threads see `f` only through the batch's task, which is taken back before
    /// this returns (or unwinds): every thread has said it is done with the batch by then,
    /// and none reads the task again until the next batch. So `f` and the items may borrow
    /// from the caller's stack, as with scoped threads.
    pub fn map<T: Send, R: Send>(&self, items: Vec<T>, f: impl Fn(T) -> R + Sync) -> Vec<R> {
        let len = items.len();
        let jobs: Vec<Mutex<Option<T>>> = items.into_iter().map(|t| Mutex::new(Some(t))).collect();
        let out: Vec<Mutex<Option<R>>> = (0..len).map(|_| Mutex::new(None)).collect();
        let run = |i: usize| {
            let item = jobs[i]
                .lock()
                .expect("one job each")
                .take()
                .expect("drawn once");
            let r = f(item);
            *out[i].lock().expect("one job each") = Some(r);
        };
        self.batch(len, &run);
        out.into_iter()
            .map(|r| {
                r.into_inner()
                    .expect("one job each")
                    .expect("every job ran")
            })
            .collect()
    }

    /// Runs `task(i)` for `i` in `0..len` over the crew and waits for all of it.
    fn batch(&self, len: usize, task: &Task<'_>) {
        let s = &*self.shared;
        // SAFETY: the task is taken back below before this function returns or unwinds, after
        // every crew thread has finished the batch (see `map`).
        let forever = unsafe { std::mem::transmute::<&Task<'_>, &'static Task<'static>>(task) };
        *s.task.lock().expect("no thread panics holding it") = Some(forever);
        s.len.store(len, Ordering::Release);
        s.chunk
            .store(chunk_of(len, self.count()), Ordering::Release);
        s.next.store(0, Ordering::Release);
        s.done.store(0, Ordering::Release);
        s.batch.fetch_add(1, Ordering::SeqCst);
        for (t, asleep) in self.threads.iter().zip(&s.asleep) {
            if asleep.load(Ordering::SeqCst) {
                t.thread().unpark();
            }
        }
        let mine = catch_unwind(AssertUnwindSafe(|| s.work(task)));
        await_awake(
            || s.done.load(Ordering::Acquire) >= self.threads.len(),
            None,
        );
        *s.task.lock().expect("no thread panics holding it") = None;
        if let Err(e) = mine {
            resume_unwind(e);
        }
        if s.panicked.swap(false, Ordering::AcqRel) {
            panic!("a job panicked in a crew thread");
        }
    }
}

impl Drop for Crew {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        for t in &self.threads {
            t.thread().unpark();
        }
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_the_items_order_whoever_ran_them() {
        let crew = Crew::new(3).unwrap();
        assert_eq!(crew.count(), 3);
        for round in 0..200u64 {
            let items: Vec<u64> = (0..37).collect();
            let got = crew.map(items, |x| x * x + round);
            let want: Vec<u64> = (0..37).map(|x| x * x + round).collect();
            assert_eq!(got, want);
        }
        assert!(crew.map(Vec::<u8>::new(), |x| x).is_empty());
    }

    #[test]
    fn jobs_may_borrow_and_change_the_callers_data() {
        let crew = Crew::new(2).unwrap();
        let mut counts = vec![0u32; 10];
        let offset = 5u32;
        for _ in 0..3 {
            let slots: Vec<&mut u32> = counts.iter_mut().collect();
            let seen = crew.map(slots, |c| {
                *c += offset;
                *c
            });
            assert_eq!(seen.len(), 10);
        }
        assert_eq!(counts, vec![15; 10]);
    }

    #[test]
    fn a_crew_that_slept_wakes_for_the_next_batch() {
        let crew = Crew::new(2).unwrap();
        assert_eq!(crew.map(vec![1, 2], |x| x + 1), vec![2, 3]);
        // Past the spinning (polled: on a busy machine the thread may get its core late).
        let asleep = || crew.shared.asleep[0].load(Ordering::Acquire);
        for _ in 0..500 {
            if asleep() {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        assert!(asleep());
        assert_eq!(crew.map(vec![1, 2, 3], |x| x * 2), vec![2, 4, 6]);
    }

    #[test]
    fn a_thread_draws_about_an_eighth_of_its_share_at_a_time() {
        assert_eq!(chunk_of(64, 2), 4);
        assert_eq!(chunk_of(256, 2), 16);
        assert_eq!(chunk_of(15, 2), 1, "at least one");
        assert_eq!(chunk_of(0, 2), 1);
        assert_eq!(chunk_of(80, 0), 10, "no thread counts as one");
    }

    #[test]
    fn a_panicking_job_panics_the_caller_and_the_crew_carries_on() {
        let crew = Crew::new(2).unwrap();
        let r = catch_unwind(AssertUnwindSafe(|| {
            crew.map((0..50).collect(), |x: i32| {
                assert!(x != 17, "job 17");
                x
            })
        }));
        assert!(r.is_err());
        assert_eq!(crew.map(vec![4, 5], |x| x - 1), vec![3, 4]);
    }
}
