//! The runner: photons in batches, batches on threads, checkpoints, shards,
//! resume and interruption — with a result that does not depend on any of
//! them.
//!
//! - A run of `photons` photons is `ceil(photons / batch_photons)` batches of
//!   exactly `batch_photons` photons each ([`n_batches`]): the photon count is
//!   rounded **up** to whole batches, so every batch of a tally is full and a
//!   run grown to more photons is the same as a run started with them.
//!   `batch_photons` is fixed per tally (in its header); by default it is
//!   [`default_batch_photons`].
//! - Batch b draws its random numbers from `Rng::for_batch(seed, b)` only.
//! - Each worker traces one batch at a time into its own reused
//!   [`BatchTally`]; the batch is then folded into the shared [`Tally`]
//!   ([`Tally::add_batch`]): integer fixed-point totals (order-independent)
//!   and a per-batch summary kept sorted by batch index. So a tally's bytes
//!   depend only on the header and the *set* of batches it holds, never on
//!   the thread count, the order batches finished in, shards or restarts.
//! - A shard `I/N` holds the batches b with b mod N = I ([`Shard`]); merging
//!   shards that together hold batches 0..B gives the single run's tally.
//! - Resume: [`missing_batches`] lists what a tally still lacks; the runner
//!   traces only those.
//! - Interruption: when `stop` is set, workers take no new batch, the batches
//!   in flight finish and are kept, and [`run_batches`] returns with
//!   `interrupted = true`.
//! - Checkpoints: every `checkpoint_interval` the runner hands a snapshot of
//!   the tally to [`RunObserver::checkpoint`] (the CLI writes it atomically);
//!   the caller writes the final tally.
//!
//! The runner does no I/O: it reports through [`RunObserver`], and the batch
//! function is a parameter, so it can be tested without the transport.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{mpsc, Mutex};
use std::time::{Duration, Instant};

use crate::rng::Rng;
use crate::tally::{BatchTally, Tally, TallyError};

/// Photons per batch when a new tally does not say: a 32nd of the run
/// rounded up, at most 10 000 — 32 groups is what `analyze` pools batches
/// into for standard errors by batch means. Up to 320 000 photons that gives
/// at most 32 batches: 31 or 32 from 1 000 photons, fewer for tiny runs
/// (the rounding up: 100 photons are 25 batches of 4); above, more.
pub fn default_batch_photons(photons: u64) -> u64 {
    photons.div_ceil(32).clamp(1, 10_000)
}

pub use tally::{n_batches, MAX_BATCHES, MAX_PHOTONS};

/// Checks a run's size before anything is allocated: at most
/// [`MAX_PHOTONS`] photons in at most [`MAX_BATCHES`] batches. The error
/// names the flag and the fix.
pub fn check_run_size(photons: u64, batch_photons: u64) -> Result<(), String> {
    if photons == 0 {
        return Err("--photons must be ≥ 1".into());
    }
    if batch_photons == 0 {
        return Err("--batch-photons must be ≥ 1".into());
    }
    if photons > MAX_PHOTONS {
        return Err(format!(
            "--photons {photons} is more than a tally can hold ({MAX_PHOTONS}: its fixed-point totals hold 2^32 \
             photons per bin); trace at most {MAX_PHOTONS} photons per tally, e.g. several seeds analysed separately"
        ));
    }
    let nb = n_batches(photons, batch_photons);
    if nb > MAX_BATCHES {
        return Err(format!(
            "{photons} photons in batches of {batch_photons} make {nb} batches, more than a tally keeps \
             ({MAX_BATCHES}); use --batch-photons {} or more",
            photons.div_ceil(MAX_BATCHES)
        ));
    }
    Ok(())
}

/// Worker threads worth starting for `batches` batches when `requested`
/// are asked for (0 = all cores): never more than the cores, nor than the
/// batches — more threads only cost memory (an image per thread).
pub fn useful_threads(requested: usize, batches: usize) -> usize {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let t = if requested == 0 {
        cores
    } else {
        requested.min(cores)
    };
    t.min(batches).max(1)
}

/// A shard `index/count`: the batches b with b mod count = index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard's number I, 0 ≤ I < N.
    pub index: u64,
    /// Number of shards N, ≥ 1.
    pub count: u64,
}

impl Shard {
    /// The whole run.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Whether batch `batch` belongs to this shard (batch mod N = I).
    pub fn holds(&self, batch: u64) -> bool {
        batch % self.count == self.index
    }
}

impl std::str::FromStr for Shard {
    type Err = String;
    /// `I/N` with 0 ≤ I < N, e.g. `0/3`, `1/3`, `2/3`.
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("`{s}` is not a shard: write I/N with 0 ≤ I < N, e.g. --shard 0/3");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: u64 = i.trim().parse().map_err(|_| bad())?;
        let count: u64 = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The batches among 0..n_batches of `shard` that `tally` does not hold yet,
/// increasing.
pub fn missing_batches(tally: &Tally, n_batches: u64, shard: Shard) -> Vec<u64> {
    (0..n_batches)
        .filter(|&b| shard.holds(b) && !tally.has_batch(b))
        .collect()
}

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Worker threads (0 = all cores); capped by [`useful_threads`].
    pub threads: usize,
    /// Time between checkpoints.
    pub checkpoint_interval: Duration,
}

/// Where a run stands (this invocation only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Batches finished so far.
    pub batches_done: u64,
    /// Batches this invocation traces in all.
    pub batches_todo: u64,
    /// Photons of the finished batches (batches × batch size).
    pub photons_done: u64,
    /// Photons this invocation traces in all (batches × batch size).
    pub photons_todo: u64,
    /// Wall-clock time since the run started.
    pub elapsed: Duration,
}

/// What the runner reports to its caller (progress bar, checkpoint writer).
pub trait RunObserver {
    /// After each finished batch (on the coordinating thread).
    fn progress(&mut self, _p: &Progress) {}
    /// A snapshot to save; an error stops the run.
    fn checkpoint(&mut self, _tally: &Tally) -> Result<(), String> {
        Ok(())
    }
}

/// An observer that ignores everything.
pub struct Silent;
impl RunObserver for Silent {}

/// The result of [`run_batches`].
#[derive(Debug)]
pub struct RunOutcome {
    /// The tally with every batch traced so far added.
    pub tally: Tally,
    /// Batches traced by this invocation.
    pub batches_traced: u64,
    /// Photons of those batches (batches × batch size).
    pub photons_traced: u64,
    /// The stop flag ended the run before every batch was traced.
    pub interrupted: bool,
    /// Wall-clock time of the run.
    pub elapsed: Duration,
    /// Worker threads used.
    pub threads: usize,
}

/// Why [`run_batches`] stopped without finishing.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A traced batch could not be added to the tally.
    #[error(transparent)]
    Batch(#[from] TallyError),
    /// A batch function panicked; the run stops.
    #[error("batch {batch} failed: {message}")]
    Panicked {
        /// The batch index.
        batch: u64,
        /// The panic's message.
        message: String,
    },
    /// The batch function recorded a photon count other than the batch's.
    #[error(
        "batch {batch}: the batch function recorded {recorded} photons for a batch of {expected}"
    )]
    PhotonCount {
        /// The batch index.
        batch: u64,
        /// Photons the batch function put in `out.photons`.
        recorded: u64,
        /// Photons the batch should hold.
        expected: u64,
    },
    /// The observer's checkpoint failed (its message).
    #[error("checkpoint failed: {0}")]
    Checkpoint(String),
    /// The worker thread pool could not be started.
    #[error("cannot start {threads} worker threads: {message}")]
    ThreadPool {
        /// Worker threads asked for.
        threads: usize,
        /// The thread pool's error.
        message: String,
    },
}

fn panic_message(p: Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "panicked".into()
    }
}

/// Traces the batches `todo` into `tally` with `batch_fn(rng, photons, out)`
/// (`out` is cleared; it must add `photons` to `out.photons`, as
/// `Transport::trace_batch` does). Returns when every batch is done, when
/// `stop` is set (batches in flight are finished and kept), or on the first
/// error (then nothing after the last checkpoint is kept).
pub fn run_batches<F>(
    tally: Tally,
    todo: &[u64],
    batch_fn: F,
    opts: &RunOptions,
    stop: &AtomicBool,
    observer: &mut dyn RunObserver,
) -> Result<RunOutcome, RunError>
where
    F: Fn(&mut Rng, u64, &mut BatchTally) + Sync,
{
    let start = Instant::now();
    let threads = useful_threads(opts.threads, todo.len());
    let seed = tally.header.seed;
    let batch_photons = tally.header.batch_photons;
    let template = BatchTally::for_tally(&tally);
    let state = Mutex::new(tally);
    let next = AtomicUsize::new(0);
    let abort = AtomicBool::new(false);
    let first_error: Mutex<Option<RunError>> = Mutex::new(None);
    let fail = |e: RunError| {
        abort.store(true, Ordering::SeqCst);
        first_error.lock().unwrap().get_or_insert(e);
    };

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("stokes-trace-{i}"))
        .build()
        .map_err(|e| RunError::ThreadPool {
            threads,
            message: e.to_string(),
        })?;

    let (tx, rx) = mpsc::channel::<u64>();
    let mut batches_done = 0u64;
    pool.in_place_scope(|scope| {
        for _ in 0..threads.min(todo.len()) {
            let tx = tx.clone();
            let (state, next, abort, fail, batch_fn, template) =
                (&state, &next, &abort, &fail, &batch_fn, &template);
            scope.spawn(move |_| {
                let mut out = template.clone();
                loop {
                    if stop.load(Ordering::SeqCst) || abort.load(Ordering::SeqCst) {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&b) = todo.get(i) else { break };
                    out.clear();
                    let mut rng = Rng::for_batch(seed, b);
                    if let Err(p) = catch_unwind(AssertUnwindSafe(|| {
                        batch_fn(&mut rng, batch_photons, &mut out)
                    })) {
                        fail(RunError::Panicked {
                            batch: b,
                            message: panic_message(p),
                        });
                        break;
                    }
                    if out.photons != batch_photons {
                        fail(RunError::PhotonCount {
                            batch: b,
                            recorded: out.photons,
                            expected: batch_photons,
                        });
                        break;
                    }
                    let added = state.lock().unwrap().add_batch(b, &out);
                    if let Err(e) = added {
                        fail(e.into());
                        break;
                    }
                    if tx.send(b).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);

        // Coordinate: progress, checkpoints; ends when every worker has left.
        let mut last_checkpoint = Instant::now();
        let mut dirty = false;
        loop {
            let wait = opts
                .checkpoint_interval
                .saturating_sub(last_checkpoint.elapsed())
                .clamp(Duration::from_millis(1), Duration::from_millis(250));
            match rx.recv_timeout(wait) {
                Ok(_) => {
                    batches_done += 1;
                    dirty = true;
                    observer.progress(&Progress {
                        batches_done,
                        batches_todo: todo.len() as u64,
                        photons_done: batches_done * batch_photons,
                        photons_todo: todo.len() as u64 * batch_photons,
                        elapsed: start.elapsed(),
                    });
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
            if dirty
                && last_checkpoint.elapsed() >= opts.checkpoint_interval
                && !abort.load(Ordering::SeqCst)
            {
                let snapshot = state.lock().unwrap().clone();
                if let Err(e) = observer.checkpoint(&snapshot) {
                    fail(RunError::Checkpoint(e));
                }
                last_checkpoint = Instant::now();
                dirty = false;
            }
        }
    });

    if let Some(e) = first_error.into_inner().unwrap() {
        return Err(e);
    }
    let tally = state.into_inner().unwrap();
    Ok(RunOutcome {
        tally,
        batches_traced: batches_done,
        photons_traced: batches_done * batch_photons,
        interrupted: (batches_done as usize) < todo.len(),
        elapsed: start.elapsed(),
        threads,
    })
}
