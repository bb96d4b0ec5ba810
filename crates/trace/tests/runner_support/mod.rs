//! Shared test support for the runner tests: a small layout, a header, and a
//! fake batch function that fills a `BatchTally` from the RNG alone (so the
//! runner is tested without the transport).

#![allow(dead_code)]

use std::sync::atomic::AtomicBool;
use std::time::Duration;

use geometry::DVec3;
use trace::rng::Rng;
use trace::runner::{self, RunObserver, RunOptions, Shard};
use trace::tally::{BatchTally, Bucket, Carried, ExitFace, Tally};

// The fake layout and header are the tally tests' own.
#[path = "../../../tally/tests/support/mod.rs"]
mod tally_support;
#[allow(unused_imports)]
pub use tally_support::{header, layout};

/// A deterministic stand-in for `Transport::trace_batch`: every photon ends in
/// one bucket; escapes carry a random poly spectrum or a mono bin with
/// fractional weight, from a random exit point and direction.
pub fn fake_batch(rng: &mut Rng, photons: u64, out: &mut BatchTally) {
    let n = out.layout.n_bins;
    let mut spectrum = vec![0.0; n];
    for _ in 0..photons {
        out.count_event(trace::tally::EventKind::Scatter);
        let u = rng.uniform();
        if u < 0.15 {
            out.record_end(Bucket::AbsorbedDie);
            continue;
        }
        if u < 0.2 {
            out.record_end(Bucket::AbsorbedMedium);
            out.count_event(trace::tally::EventKind::Fluoresce);
            continue;
        }
        let face = if u < 0.75 {
            ExitFace::Top
        } else if u < 0.95 {
            ExitFace::Side
        } else {
            ExitFace::Bottom
        };
        let p = DVec3::new(
            2.5 * rng.uniform() - 1.25,
            2.5 * rng.uniform() - 1.25,
            0.255,
        );
        let cz = 2.0 * rng.uniform() - 1.0;
        let dir = DVec3::new((1.0 - cz * cz).sqrt(), 0.0, cz);
        let weight = 0.5 + rng.uniform();
        if rng.uniform() < 0.5 {
            let mut s = 0.0;
            for x in spectrum.iter_mut() {
                *x = rng.uniform();
                s += *x;
            }
            spectrum.iter_mut().for_each(|x| *x /= s);
            out.record_escape(
                face,
                p,
                dir,
                Carried::Spectrum {
                    spectrum: &spectrum,
                    weight,
                },
            );
        } else {
            let bin = (rng.uniform() * n as f64) as usize;
            out.record_escape(face, p, dir, Carried::Bin { bin, weight });
        }
    }
    out.photons += photons;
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
