//! Bounded resources and clean errors: sizes are checked before anything
//! is allocated, threads are capped to what is useful, and stdout errors
//! end the program like a Unix tool's, never with a panic.

use std::path::Path;
use std::process::{Command, Output, Stdio};

mod common;
use common::{ok, refused, stderr, stokes_in as stokes, tiny_dir_with_spectra as tiny_dir, TINY};

const TRACE: [&str; 6] = [
    "trace",
    "tiny.toml",
    "--geometry",
    "analytic",
    "--spectra",
    "tiny.spectra",
];

fn trace(d: &Path, extra: &[&str]) -> Output {
    let mut a = TRACE.to_vec();
    a.extend_from_slice(extra);
    stokes(&a, d)
}

#[test]
fn photon_and_batch_counts_beyond_a_tally_are_refused_before_allocation() {
    let dir = tiny_dir();
    let d = dir.path();
    let max = tally::MAX_PHOTONS.to_string();
    refused(
        &trace(d, &["-o", "a.tally", "--photons", "1000000000000000"]),
        &["--photons", &max],
    );
    // The scene's run.photons is checked the same way, naming the key.
    refused(
        &trace(
            d,
            &["-o", "a.tally", "--set", "run.photons=1000000000000000"],
        ),
        &["run.photons", &max],
    );
    let need = tally::n_batches(4_000_000, tally::MAX_BATCHES).to_string();
    refused(
        &trace(
            d,
            &[
                "-o",
                "a.tally",
                "--photons",
                "4000000",
                "--batch-photons",
                "1",
            ],
        ),
        &["--batch-photons", &need],
    );
    refused(
        &stokes(
            &[
                "run",
                "tiny.toml",
                "-o",
                "r",
                "--photons",
                "1000000000000000",
            ],
            d,
        ),
        &["nothing was written"],
    );
    assert!(!d.join("a.tally").exists() && !d.join("r").exists());
}

#[test]
fn grids_of_petabytes_are_refused_with_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("tiny.toml"), TINY).unwrap();
    let max = spectra::grid::MAX_BINS.to_string();
    for set in ["grid.max_nm=1e15", "grid.step_nm=1e-9"] {
        refused(
            &stokes(
                &["spectra", "tiny.toml", "--set", set, "-o", "x.spectra"],
                d,
            ),
            &["step_nm", &max],
        );
    }
    assert!(!d.join("x.spectra").exists());
}

#[test]
fn threads_beyond_the_cores_are_capped_and_the_tally_is_unchanged() {
    let dir = tiny_dir();
    let d = dir.path();
    let o = ok(trace(
        d,
        &[
            "-o",
            "many.tally",
            "--photons",
            "3200",
            "--threads",
            "100000",
        ],
    ));
    assert!(
        stderr(&o).contains("--threads 100000 capped"),
        "{}",
        stderr(&o)
    );
    ok(trace(
        d,
        &["-o", "one.tally", "--photons", "3200", "--threads", "1"],
    ));
    assert!(
        std::fs::read(d.join("many.tally")).unwrap() == std::fs::read(d.join("one.tally")).unwrap()
    );
}

/// `stokes analyze` of a synthetic tally with stdout set to `out`.
fn analyze_to(d: &Path, out: Stdio) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args(["analyze", "syn.tally", "-o", "out"])
        .current_dir(d)
        .stdout(out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn a_closed_pipe_or_a_full_disk_on_stdout_is_no_panic() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(stokes(
        &["analyze", "--write-synthetic-tally", "syn.tally"],
        d,
    ));
    std::fs::create_dir(d.join("out")).unwrap();
    // `stokes analyze … | true`: the reader is gone before anything is written.
    let mut child = analyze_to(d, Stdio::piped());
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    assert_eq!(
        o.status.code(),
        Some(141),
        "quiet exit on a closed pipe, as a tool killed by SIGPIPE: {}",
        stderr(&o)
    );
    assert!(
        d.join("out/metrics.json").exists(),
        "the files are written before the summary"
    );
    // `stokes analyze … > /dev/full`.
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let o = analyze_to(d, Stdio::from(full)).wait_with_output().unwrap();
    refused(&o, &["stdout", "No space left"]);
}
