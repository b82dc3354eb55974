//! The CPU worker pools the fused kernels split their work over, one per [`Lane`].
//!
//! Why not candle's pool: `candle_core::utils::barrier_pool()` is one per process and serves one
//! caller at a time, so in the workbench (a training job and rollouts in one process, on two
//! cores) every `act` queued behind the training step's kernels: 6 ms idle, 17 ms beside
//! training. Here training and inference have pools of their own, and the training pool's workers
//! run at a lower priority (nice +10, `AUGUR_TRAIN_NICE`), so an `act` preempts them and a
//! training step only takes the CPU that rollouts leave.
//!
//! - A thread picks its lane with [`with_lane`]; [`crate::CandleModel`]'s `train_step` runs in
//!   [`Lane::Train`], everything else in [`Lane::Act`].
//! - [`execute_chunked`] runs `f` over `0..n` in chunks on the caller and the lane's workers
//!   (a shared cursor: whoever is free takes the next chunk, so a preempted worker costs no more
//!   than its current chunk). A caller that finds its lane's pool busy (a second thread in the
//!   same lane) or that is itself a worker runs the whole range inline instead of waiting.
//! - Idle workers spin briefly (kernels come in quick succession during a step), then park.

pub use augur_plugin::priority::{lower_thread_priority, train_nice};
use std::cell::Cell;
use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};
use std::thread::Thread;

/// Which pool a thread's kernels use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lane {
    /// Interactive work: `act`, `predict`, evaluation. Normal priority.
    Act,
    /// Training steps. Lower priority, so interactive work preempts them.
    Train,
}

thread_local! {
    static LANE: Cell<Lane> = const { Cell::new(Lane::Act) };
    static IS_WORKER: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f` with this thread's kernels on `lane`'s pool (restored afterwards, also on panic).
pub fn with_lane<R>(lane: Lane, f: impl FnOnce() -> R) -> R {
    struct Restore(Lane);
    impl Drop for Restore {
        fn drop(&mut self) {
            LANE.with(|l| l.set(self.0));
        }
    }
    let _restore = Restore(LANE.with(|l| l.replace(lane)));
    f()
}

/// The lane this thread's kernels use now.
pub fn current_lane() -> Lane {
    LANE.with(Cell::get)
}

/// Threads a kernel may use (the caller included): `RAYON_NUM_THREADS`, else the physical cores,
/// as candle counts them.
pub fn threads() -> usize {
    candle_core::utils::get_num_threads().max(1)
}

/// Runs `f` over `0..n_items` in chunks, on the current lane's pool when it has workers and is
/// free, else inline. Returns after every chunk ran; a panic in `f` is re-raised here.
pub fn execute_chunked<F: Fn(Range<usize>) + Sync>(n_items: usize, f: F) {
    if n_items == 0 {
        return;
    }
    let pool = match current_lane() {
        Lane::Act => &pools().act,
        Lane::Train => &pools().train,
    };
    if pool.workers.is_empty() || n_items == 1 || IS_WORKER.with(Cell::get) {
        return f(0..n_items);
    }
    // A second caller in the same lane runs inline rather than queueing behind the first.
    let Ok(_busy) = pool.call.try_lock() else { return f(0..n_items) };
    pool.run(n_items, &f);
}

struct Pools {
    act: Pool,
    train: Pool,
}

static POOLS: OnceLock<Pools> = OnceLock::new();

fn pools() -> &'static Pools {
    POOLS.get_or_init(|| {
        let workers = threads() - 1;
        let nice = train_nice();
        let spin = std::env::var("AUGUR_POOL_SPIN").ok().and_then(|v| v.parse().ok()).unwrap_or(20_000);
        Pools {
            act: Pool::new("augur-act", workers, 0, spin, |p| &p.act),
            train: Pool::new("augur-train", workers, nice, spin, |p| &p.train),
        }
    })
}

/// The closure of the open job, type-erased: `call(data, chunk)` runs `f` on one range.
#[derive(Clone, Copy)]
struct Work {
    call: unsafe fn(*const (), Range<usize>),
    data: *const (),
    n_items: usize,
    chunk: usize,
}

unsafe fn call_closure<F: Fn(Range<usize>)>(data: *const (), range: Range<usize>) {
    // SAFETY: `data` is the `&F` the caller of `Pool::run` stored, alive until the job closes.
    unsafe { (*(data as *const F))(range) }
}

/// One pool: the caller plus `workers.len()` threads share each job.
struct Pool {
    /// The open job's generation (odd while open, even when closed), bumped by each `run`.
    generation: AtomicUsize,
    /// Workers that joined the open job and have not left it.
    inflight: AtomicUsize,
    /// The next unclaimed item of the open job.
    cursor: AtomicUsize,
    /// The open job; written only while the generation is even (no worker reads it then).
    work: Mutex<Option<Work>>,
    /// A panic payload from a worker, re-raised by the caller.
    panicked: Mutex<Option<Box<dyn std::any::Any + Send>>>,
    /// Held by the one caller the pool serves at a time.
    call: Mutex<()>,
    workers: Vec<Thread>,
    spin: u32,
}

// SAFETY: `Work` holds a pointer to the running caller's closure; it is only dereferenced by
// workers that joined the job before it closed, and the caller waits for them (see `run`).
unsafe impl Send for Work {}

impl Pool {
    /// `select` finds this pool in the stored [`Pools`] (the workers start before it is stored).
    fn new(name: &str, workers: usize, nice: i32, spin: u32, select: fn(&'static Pools) -> &'static Pool) -> Self {
        let (tx, rx) = std::sync::mpsc::channel::<Thread>();
        for i in 0..workers {
            let tx = tx.clone();
            // Detached: the workers serve their pool for the life of the process.
            std::thread::Builder::new()
                .name(format!("{name}-{i}"))
                .spawn(move || {
                    IS_WORKER.with(|w| w.set(true));
                    lower_thread_priority(nice);
                    tx.send(std::thread::current()).ok();
                    drop(tx);
                    // The first job's unpark comes after the pools are stored.
                    let pools = loop {
                        match POOLS.get() {
                            Some(p) => break p,
                            None => std::thread::park(),
                        }
                    };
                    select(pools).serve();
                })
                .expect("spawn a kernel worker thread");
        }
        drop(tx);
        Pool {
            generation: AtomicUsize::new(0),
            inflight: AtomicUsize::new(0),
            cursor: AtomicUsize::new(0),
            work: Mutex::new(None),
            panicked: Mutex::new(None),
            call: Mutex::new(()),
            workers: rx.iter().take(workers).collect(),
            spin,
        }
    }

    /// A worker's loop: wait for an open job, join it, take chunks until none are left.
    fn serve(&self) {
        let mut seen = 0usize;
        loop {
            let mut spins = 0u32;
            let generation = loop {
                let g = self.generation.load(Ordering::SeqCst);
                if g % 2 == 1 && g != seen {
                    break g;
                }
                spins += 1;
                if spins < self.spin {
                    std::hint::spin_loop();
                } else {
                    std::thread::park();
                    spins = 0;
                }
            };
            seen = generation;
            self.inflight.fetch_add(1, Ordering::SeqCst);
            // Joined only if the job is still the open one; else it closed before we arrived.
            if self.generation.load(Ordering::SeqCst) == generation {
                let work = *self.work.lock().unwrap_or_else(|p| p.into_inner());
                if let Some(work) = work
                    && let Err(payload) = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.take(&work)))
                {
                    self.panicked.lock().unwrap_or_else(|p| p.into_inner()).get_or_insert(payload);
                }
            }
            self.inflight.fetch_sub(1, Ordering::SeqCst);
        }
    }

    /// Takes chunks of `work` until none are left.
    fn take(&self, work: &Work) {
        loop {
            let start = self.cursor.fetch_add(work.chunk, Ordering::Relaxed);
            if start >= work.n_items {
                return;
            }
            // SAFETY: the job is open (its caller is inside `run`, which keeps `data` alive until
            // every joined worker left), and `call`/`data` were stored together for it.
            unsafe { (work.call)(work.data, start..work.n_items.min(start + work.chunk)) };
        }
    }

    /// Opens a job for `f`, takes chunks on this thread, closes it and waits for the workers
    /// that joined. The caller holds `self.call`.
    fn run<F: Fn(Range<usize>) + Sync>(&self, n_items: usize, f: &F) {
        let parts = self.workers.len() + 1;
        // ~4 chunks per thread: small enough to balance around a preempted worker.
        let chunk = n_items.div_ceil(parts * 4).max(1);
        let work = Work { call: call_closure::<F>, data: f as *const F as *const (), n_items, chunk };
        *self.work.lock().unwrap_or_else(|p| p.into_inner()) = Some(work);
        self.cursor.store(0, Ordering::Relaxed);
        let open = self.generation.fetch_add(1, Ordering::SeqCst) + 1;
        debug_assert!(open % 2 == 1);
        for w in &self.workers {
            w.unpark();
        }
        let own = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.take(&work)));
        // Close: workers that have not joined yet will not touch `f`; wait for those that did.
        self.generation.fetch_add(1, Ordering::SeqCst);
        let mut spins = 0u32;
        while self.inflight.load(Ordering::SeqCst) != 0 {
            spins += 1;
            if spins < 1_000 { std::hint::spin_loop() } else { std::thread::yield_now() }
        }
        *self.work.lock().unwrap_or_else(|p| p.into_inner()) = None;
        if let Err(payload) = own {
            std::panic::resume_unwind(payload);
        }
        if let Some(payload) = self.panicked.lock().unwrap_or_else(|p| p.into_inner()).take() {
            std::panic::resume_unwind(payload);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU64;

    #[test]
    fn every_item_runs_once_in_both_lanes() {
        for lane in [Lane::Act, Lane::Train] {
            with_lane(lane, || {
                for n in [1usize, 2, 7, 1000] {
                    let hits: Vec<AtomicU64> = (0..n).map(|_| AtomicU64::new(0)).collect();
                    execute_chunked(n, |r| {
                        for i in r {
                            hits[i].fetch_add(1, Ordering::Relaxed);
                        }
                    });
                    assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 1), "lane {lane:?}, n {n}");
                }
            });
        }
        assert_eq!(current_lane(), Lane::Act);
    }

    #[test]
    fn two_lanes_run_at_once_and_nested_calls_run_inline() {
        let total = &AtomicU64::new(0);
        std::thread::scope(|s| {
            for lane in [Lane::Act, Lane::Train, Lane::Train] {
                s.spawn(move || {
                    with_lane(lane, || {
                        for _ in 0..200 {
                            execute_chunked(64, |r| {
                                // A kernel inside a kernel (a worker or the caller) must not deadlock.
                                execute_chunked(r.len(), |inner| {
                                    total.fetch_add(inner.len() as u64, Ordering::Relaxed);
                                });
                            });
                        }
                    })
                });
            }
        });
        assert_eq!(total.load(Ordering::Relaxed), 3 * 200 * 64);
    }

    #[test]
    fn a_panic_in_a_chunk_reaches_the_caller_and_the_pool_goes_on() {
        let r = std::panic::catch_unwind(|| {
            execute_chunked(100, |r| {
                if r.contains(&57) {
                    panic!("chunk with 57");
                }
            })
        });
        assert!(r.is_err());
        let sum = AtomicU64::new(0);
        execute_chunked(100, |r| {
            sum.fetch_add(r.map(|i| i as u64).sum::<u64>(), Ordering::Relaxed);
        });
        assert_eq!(sum.load(Ordering::Relaxed), 4950);
    }
}
