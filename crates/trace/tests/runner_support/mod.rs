//! Shared test support for the runner tests: a small layout, a header, and a
//! fake batch function that fills a `BatchTally` from the RNG alone (so the
//! runner is tested without the transport).

#![allow(dead_code)]

use std::sync::atomic::AtomicBool;
use std::time::Duration;

use trace::rng::Rng;
use trace::runner::{self, RunObserver, RunOptions, Shard};
use trace::tally::{BatchTally, Tally};

// The fake layout and header are the tally tests' own.
#[path = "../../../tally/tests/support/mod.rs"]
mod tally_support;
#[allow(unused_imports)]
pub use tally_support::{header, layout};

/// A deterministic stand-in for `Transport::trace_batch`: the tally tests'
/// fake photons, drawn from the run's own random stream.
pub fn fake_batch(rng: &mut Rng, photons: u64, out: &mut BatchTally) {
    tally_support::fake_batch(&mut || rng.uniform(), photons, out);
}

pub fn opts(threads: usize) -> RunOptions {
    RunOptions {
        threads,
        checkpoint_interval: Duration::from_secs(3600),
    }
}

/// Traces the batches of `photons` photons of `shard` into `tally`
/// (continuing it), without interruption.
pub fn run(tally: Tally, photons: u64, shard: Shard, threads: usize) -> Tally {
    let nb = runner::n_batches(photons, tally.header.batch_photons);
    let todo = runner::missing_batches(&tally, nb, shard);
    let stop = AtomicBool::new(false);
    let out = runner::run_batches(
        tally,
        &todo,
        fake_batch,
        &opts(threads),
        &stop,
        &mut runner::Silent,
    )
    .unwrap();
    assert!(!out.interrupted);
    assert_eq!(out.batches_traced as usize, todo.len());
    out.tally
}

/// Sets a stop flag once `after` batches have finished.
pub struct StopAfter<'a> {
    pub after: u64,
    pub stop: &'a AtomicBool,
}

impl RunObserver for StopAfter<'_> {
    fn progress(&mut self, p: &runner::Progress) {
        if p.batches_done >= self.after {
            self.stop.store(true, std::sync::atomic::Ordering::SeqCst);
        }
    }
}
