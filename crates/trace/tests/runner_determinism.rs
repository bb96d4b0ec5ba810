//! The same seed and photon count give the same tally bytes whatever the
//! thread count, sharding, interruptions or growth of the run (docs/reference.md) —
//! tested with a fake batch function.

mod runner_support;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use runner_support::*;
use trace::rng::Rng;
use trace::runner::{self, RunError, RunObserver, RunOptions, Shard};
use trace::tally::{read_tally, write_tally_bytes, BatchTally, Tally};

const PHOTONS: u64 = 12_000;
const BATCH: u64 = 300; // 40 batches

fn single_run_bytes() -> Vec<u8> {
    write_tally_bytes(&run(Tally::new(header(42, BATCH)), PHOTONS, Shard::ALL, 1))
}

#[test]
fn one_and_two_and_three_threads_give_identical_bytes() {
    let one = single_run_bytes();
    for threads in [2, 3] {
        let t = write_tally_bytes(&run(
            Tally::new(header(42, BATCH)),
            PHOTONS,
            Shard::ALL,
            threads,
        ));
        assert!(t == one, "{threads} threads differ from 1 thread");
    }
    // And a different seed gives a different tally (the test can fail).
    let other = write_tally_bytes(&run(Tally::new(header(43, BATCH)), PHOTONS, Shard::ALL, 2));
    assert!(other != one);
    let t = read_tally(&one).unwrap();
    assert_eq!(t.photons(), PHOTONS);
    assert_eq!(t.batch_indices(), (0..40).collect::<Vec<_>>());
}

#[test]
fn three_shards_merged_in_any_order_equal_one_run() {
    let one = single_run_bytes();
    let shards: Vec<Tally> = (0..3)
        .map(|i| {
            let t = run(
                Tally::new(header(42, BATCH)),
                PHOTONS,
                Shard { index: i, count: 3 },
                2,
            );
            assert!(t.batch_indices().iter().all(|b| b % 3 == i));
            // Through the file, as `stokes merge` does.
            read_tally(&write_tally_bytes(&t)).unwrap()
        })
        .collect();
    for order in [[0, 1, 2], [2, 0, 1], [1, 2, 0]] {
        let mut m = shards[order[0]].clone();
        m.merge(&shards[order[1]]).unwrap();
        m.merge(&shards[order[2]]).unwrap();
        assert!(
            write_tally_bytes(&m) == one,
            "merge order {order:?} differs from one run"
        );
    }
    // Two shards only: not the whole run.
    let mut m = shards[0].clone();
    m.merge(&shards[1]).unwrap();
    assert!(write_tally_bytes(&m) != one);
}

#[test]
fn interrupted_and_resumed_equals_uninterrupted() {
    let one = single_run_bytes();
    for (threads, stop_after) in [(1, 5), (2, 7), (2, 1)] {
        let stop = AtomicBool::new(false);
        let nb = runner::n_batches(PHOTONS, BATCH);
        let tally = Tally::new(header(42, BATCH));
        let todo = runner::missing_batches(&tally, nb, Shard::ALL);
        // The "Ctrl-C" comes while batch `stop_after` is being traced.
        let calls = AtomicU64::new(0);
        let interrupting = |rng: &mut Rng, n: u64, out: &mut BatchTally| {
            if calls.fetch_add(1, Ordering::SeqCst) + 1 == stop_after {
                stop.store(true, Ordering::SeqCst);
            }
            fake_batch(rng, n, out);
        };
        let out = runner::run_batches(
            tally,
            &todo,
            interrupting,
            &opts(threads),
            &stop,
            &mut runner::Silent,
        )
        .unwrap();
        assert!(out.interrupted);
        assert!(
            out.batches_traced >= stop_after && out.batches_traced < nb,
            "{}",
            out.batches_traced
        );
        // Batches in flight were kept: the tally holds exactly what was traced.
        assert_eq!(out.tally.batches.len() as u64, out.batches_traced);
        // The interrupted tally goes through the file and is continued.
        let saved = read_tally(&write_tally_bytes(&out.tally)).unwrap();
        let resumed = run(saved, PHOTONS, Shard::ALL, threads);
        assert!(
            write_tally_bytes(&resumed) == one,
            "threads {threads}, stop after {stop_after}"
        );
    }
}

#[test]
fn growing_a_run_equals_starting_with_more_photons() {
    let one = single_run_bytes();
    // 4 000 photons first (rounded to whole batches: 4 200), then 12 000.
    let small = run(Tally::new(header(42, BATCH)), 4_000, Shard::ALL, 2);
    assert_eq!(small.photons(), 4_200);
    let grown = run(
        read_tally(&write_tally_bytes(&small)).unwrap(),
        PHOTONS,
        Shard::ALL,
        1,
    );
    assert!(write_tally_bytes(&grown) == one);
    // Asking for fewer photons than the tally has traces nothing.
    let nb = runner::n_batches(1_000, BATCH);
    assert!(runner::missing_batches(&grown, nb, Shard::ALL).is_empty());
}

struct Recorder {
    snapshots: Vec<Vec<u8>>,
}
impl RunObserver for Recorder {
    fn checkpoint(&mut self, tally: &Tally) -> Result<(), String> {
        self.snapshots.push(write_tally_bytes(tally));
        Ok(())
    }
}

#[test]
fn checkpoints_are_valid_tallies_that_resume_to_the_same_bytes() {
    let one = single_run_bytes();
    let stop = AtomicBool::new(false);
    let mut rec = Recorder {
        snapshots: Vec::new(),
    };
    let o = RunOptions {
        threads: 2,
        checkpoint_interval: Duration::ZERO,
    };
    let nb = runner::n_batches(PHOTONS, BATCH);
    let todo: Vec<u64> = (0..nb).collect();
    // Slow batches, so checkpoints fall in the middle of the run.
    let slow = |rng: &mut Rng, n: u64, out: &mut BatchTally| {
        std::thread::sleep(Duration::from_millis(3));
        fake_batch(rng, n, out);
    };
    let out = runner::run_batches(
        Tally::new(header(42, BATCH)),
        &todo,
        slow,
        &o,
        &stop,
        &mut rec,
    )
    .unwrap();
    assert!(!out.interrupted);
    assert!(
        rec.snapshots.len() >= 2,
        "{} checkpoints",
        rec.snapshots.len()
    );
    // A kill -9 after any checkpoint leaves that file; resuming it gives the same bytes.
    for snap in [&rec.snapshots[0], &rec.snapshots[rec.snapshots.len() / 2]] {
        let t = read_tally(snap).unwrap();
        assert!(t.photons() < PHOTONS);
        assert!(write_tally_bytes(&run(t, PHOTONS, Shard::ALL, 2)) == one);
    }
}

#[test]
fn a_failing_batch_is_an_error_not_a_panic() {
    let stop = AtomicBool::new(false);
    let todo: Vec<u64> = (0..10).collect();
    let calls = AtomicU64::new(0);
    let panicky = |rng: &mut Rng, n: u64, out: &mut BatchTally| {
        fake_batch(rng, n, out);
        if calls.fetch_add(1, Ordering::SeqCst) == 3 {
            panic!("planted failure");
        }
    };
    let e = runner::run_batches(
        Tally::new(header(1, 100)),
        &todo,
        panicky,
        &opts(2),
        &stop,
        &mut runner::Silent,
    )
    .unwrap_err();
    assert!(
        matches!(&e, RunError::Panicked { message, .. } if message.contains("planted")),
        "{e}"
    );

    // A photon that ends in no bucket breaks conservation: refused.
    let leaky = |rng: &mut Rng, n: u64, out: &mut BatchTally| {
        fake_batch(rng, n, out);
        out.buckets[0] -= 1;
    };
    let e = runner::run_batches(
        Tally::new(header(1, 100)),
        &todo,
        leaky,
        &opts(1),
        &stop,
        &mut runner::Silent,
    )
    .unwrap_err();
    assert!(e.to_string().contains("counted in the buckets"), "{e}");

    // A NaN in a spectrum is refused with its array and index.
    let nan = |rng: &mut Rng, n: u64, out: &mut BatchTally| {
        fake_batch(rng, n, out);
        out.image_row_mut(0)[5] = f64::NAN;
    };
    let e = runner::run_batches(
        Tally::new(header(1, 100)),
        &todo,
        nan,
        &opts(1),
        &stop,
        &mut runner::Silent,
    )
    .unwrap_err();
    assert!(e.to_string().contains("image[5]"), "{e}");
    assert!(!stop.load(Ordering::SeqCst));
}

#[test]
fn shard_syntax() {
    assert_eq!(
        "1/3".parse::<Shard>().unwrap(),
        Shard { index: 1, count: 3 }
    );
    for bad in ["3/3", "1", "a/b", "0/0", "-1/2"] {
        let e = bad.parse::<Shard>().unwrap_err();
        assert!(e.contains("I/N"), "{e}");
    }
    assert_eq!(runner::default_batch_photons(1_000_000), 10_000);
    assert_eq!(runner::default_batch_photons(2_000), 63);
    assert_eq!(runner::n_batches(2_001, 200), 11);
}

/// On demand (`cargo test --release -p trace --test runner_determinism --
/// --ignored --nocapture overhead`): the runner's own cost per batch (clear,
/// checks, fixed-point fold, summary) on the reference layout (81 bins,
/// 128 × 128 pixels, 18 angle bins), with an empty batch function.
#[test]
#[ignore]
fn overhead_per_batch_reference_layout() {
    let mut h = header(1, 1);
    h.layout.n_bins = 81;
    h.layout.pixels = 128;
    h.layout.angle_bins = 18;
    h.grid_nm = (0..81).map(|k| 380.0 + 5.0 * k as f64).collect();
    h.source_photon_pdf = vec![1.0 / 81.0; 81];
    let empty = |_: &mut Rng, n: u64, out: &mut BatchTally| {
        out.buckets[0] += n;
        out.photons += n;
    };
    for threads in [1, 2] {
        let todo: Vec<u64> = (0..200).collect();
        let stop = AtomicBool::new(false);
        let out = runner::run_batches(
            Tally::new(h.clone()),
            &todo,
            empty,
            &opts(threads),
            &stop,
            &mut runner::Silent,
        )
        .unwrap();
        let per = out.elapsed.as_secs_f64() / 200.0 * 1e3;
        println!("{threads} thread(s): {per:.2} ms per batch (wall) of runner overhead");
    }
    let t0 = std::time::Instant::now();
    let t = Tally::new(h);
    let bytes = write_tally_bytes(&t);
    let enc = t0.elapsed();
    let t1 = std::time::Instant::now();
    read_tally(&bytes).unwrap();
    println!(
        "encode {:.1} ms, decode {:.1} ms for {} bytes",
        enc.as_secs_f64() * 1e3,
        t1.elapsed().as_secs_f64() * 1e3,
        bytes.len()
    );
}

/// Batches really run side by side, shown without a clock: each batch of
/// the two-thread run waits (on a condition variable) until it has seen
/// another batch running at the same time. Serialising the workers (e.g.
/// holding the tally lock while tracing) would leave every batch alone: it
/// gives up after 20 s (a deadlock guard, not a speed limit) and the test
/// fails. Speed itself belongs in `stokes bench`.
#[test]
fn two_threads_trace_two_batches_at_once() {
    use std::sync::{Condvar, Mutex};
    // (batches running now, most running at once so far)
    let state = (Mutex::new((0usize, 0usize)), Condvar::new());
    let alone = AtomicU64::new(0);
    let waiting = |rng: &mut Rng, n: u64, out: &mut BatchTally| {
        let (lock, cv) = &state;
        let mut g = lock.lock().unwrap();
        g.0 += 1;
        g.1 = g.1.max(g.0);
        cv.notify_all();
        let (mut g, timeout) = cv
            .wait_timeout_while(g, Duration::from_secs(20), |g| g.1 < 2)
            .unwrap();
        if timeout.timed_out() {
            alone.fetch_add(1, Ordering::SeqCst);
        }
        g.0 -= 1;
        drop(g);
        fake_batch(rng, n, out);
    };
    let todo: Vec<u64> = (0..16).collect();
    let stop = AtomicBool::new(false);
    let out = runner::run_batches(
        Tally::new(header(3, 10)),
        &todo,
        waiting,
        &opts(2),
        &stop,
        &mut runner::Silent,
    )
    .unwrap();
    assert_eq!(out.threads, 2);
    assert_eq!(
        alone.load(Ordering::SeqCst),
        0,
        "a batch never saw another one running beside it"
    );
    assert_eq!(state.0.lock().unwrap().1, 2, "two batches ran at once");
}
