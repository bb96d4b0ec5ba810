//! Replays every committed fuzz input under stable `cargo test`: the corpora
//! (`fuzz/corpus/<target>/`) and the inputs that once crashed a reader
//! (`fuzz/regressions/<target>/`), through the same entry functions the
//! cargo-fuzz targets call (`stokes::fuzz_entry`). A panic fails the test.
//!
//! A regression input `NAME` comes with `NAME.expected`: a piece of the error
//! message the reader must give now (or `ok` when the input is valid), so a
//! fix that turns a panic into a vague error, or the wrong one, is caught.

use std::path::{Path, PathBuf};

use stokes::fuzz_entry;

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz")
}

/// The input files of `dir` (not the `.expected` notes), sorted.
fn inputs(dir: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<PathBuf> = rd
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && p.extension().is_none_or(|x| x != "expected"))
        .collect();
    v.sort();
    v
}

fn replay_corpus(target: &str) {
    let work = tempfile::tempdir().unwrap();
    let files = inputs(&fuzz_dir().join("corpus").join(target));
    assert!(!files.is_empty(), "fuzz/corpus/{target} holds no inputs");
    let mut ok = 0;
    for f in &files {
        let data = std::fs::read(f).unwrap();
        match fuzz_entry::run(target, &data, work.path()) {
            Ok(()) => ok += 1,
            Err(e) => assert!(
                !format!("{e:#}").trim().is_empty(),
                "{}: an error without a message",
                f.display()
            ),
        }
    }
    // The seeds are valid files: a reader that refuses everything would pass
    // the loop above, so some corpus inputs must still be read.
    assert!(
        ok > 0,
        "fuzz/corpus/{target}: no input was accepted (of {})",
        files.len()
    );
}

fn replay_regressions(target: &str) {
    let work = tempfile::tempdir().unwrap();
    for f in inputs(&fuzz_dir().join("regressions").join(target)) {
        let data = std::fs::read(&f).unwrap();
        let mut note = f.clone().into_os_string();
        note.push(".expected");
        let expected = std::fs::read_to_string(&note).unwrap_or_else(|_| {
            panic!(
                "{}: no {} note",
                f.display(),
                PathBuf::from(&note).display()
            )
        });
        let expected = expected.trim();
        match fuzz_entry::run(target, &data, work.path()) {
            Ok(()) => assert_eq!(
                expected,
                "ok",
                "{}: accepted, but should be refused with `{expected}`",
                f.display()
            ),
            Err(e) => {
                let msg = format!("{e:#}");
                assert!(
                    msg.contains(expected),
                    "{}: refused with\n  {msg}\nexpected a message containing\n  {expected}",
                    f.display()
                );
            }
        }
    }
}

#[test]
fn every_target_has_a_replay() {
    // One test pair below per fuzz target; a new target must be added here.
    assert_eq!(
        fuzz_entry::TARGETS,
        [
            "scene",
            "spectrum_csv",
            "eem_csv",
            "ply",
            "spectra_file",
            "tally",
            "report_metrics"
        ]
    );
    for t in fuzz_entry::TARGETS {
        assert!(
            fuzz_dir()
                .join("fuzz_targets")
                .join(format!("{t}.rs"))
                .is_file(),
            "no fuzz/fuzz_targets/{t}.rs"
        );
    }
}

macro_rules! replay {
    ($($target:ident),*) => {
        $(
            mod $target {
                #[test]
                fn corpus() {
                    super::replay_corpus(stringify!($target));
                }
                #[test]
                fn regressions() {
                    super::replay_regressions(stringify!($target));
                }
            }
        )*
    };
}

replay!(
    scene,
    spectrum_csv,
    eem_csv,
    ply,
    spectra_file,
    tally,
    report_metrics
);
