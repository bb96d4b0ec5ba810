//! The help says what the code does: one definition per trace flag shared
//! by `trace`, `run` and `optimize`, and the defaults the help states are
//! the code's (checked against the code's own functions and a real trace).

use std::path::Path;
use std::process::Command;

mod common;
use common::TINY;

fn help(sub: &str) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args([sub, "--help"])
        .output()
        .unwrap();
    assert!(o.status.success());
    String::from_utf8(o.stdout).unwrap()
}

/// The help block of `flag` (its line up to the next option's line).
fn block(help: &str, flag: &str) -> String {
    let mut lines = help
        .lines()
        .skip_while(|l| !l.trim_start().starts_with(&format!("{flag} ")));
    let first = lines
        .next()
        .unwrap_or_else(|| panic!("{flag} is not in the help:\n{help}"));
    let rest = lines.take_while(|l| !(l.starts_with("  -") || l.starts_with("      --")));
    std::iter::once(first)
        .chain(rest)
        .collect::<Vec<_>>()
        .join("\n")
        .trim_end()
        .to_string()
}

const SHARED: [&str; 6] = [
    "--photons",
    "--seed",
    "--mode",
    "--threads",
    "--batch-photons",
    "--geometry",
];

#[test]
fn trace_run_and_optimize_share_one_definition_of_every_trace_flag() {
    let trace = help("trace");
    for sub in ["run", "optimize"] {
        let other = help(sub);
        for flag in SHARED {
            assert_eq!(
                block(&trace, flag),
                block(&other, flag),
                "`{sub} {flag}` differs from `trace {flag}`"
            );
        }
    }
    let run = help("run");
    let mode = block(&run, "--mode");
    assert!(mode.contains("[possible values: poly, mono]"), "{mode}");
    let geometry = block(&run, "--geometry");
    for v in ["auto:", "mesh:", "analytic:"] {
        assert!(geometry.contains(v), "{geometry}");
    }
    // Every directory-writing command defaults its output the same way.
    for sub in ["run", "report", "optimize"] {
        let o = block(&help(sub), "-o,");
        assert!(o.contains("[default: "), "`{sub} -o` has no default: {o}");
    }
}

#[test]
fn the_defaults_in_the_help_are_the_codes() {
    let trace_help = help("trace");
    let photons = block(&trace_help, "--photons");
    assert!(
        photons.contains(&format!("at most {}", tally::MAX_PHOTONS)),
        "{photons}"
    );
    let mode = block(&trace_help, "--mode");
    assert!(
        mode.contains(&format!("else {}", tally::Mode::DEFAULT.as_str())),
        "{mode}"
    );
    let threads = block(&trace_help, "--threads");
    assert!(
        threads.contains("0 = all cores") && threads.contains("[default: 0]"),
        "{threads}"
    );
    let cores = std::thread::available_parallelism().unwrap().get();
    assert_eq!(trace::runner::useful_threads(0, 10_000), cores);

    // "photons/32 rounded up, at most 10000": the code's rule ...
    let batch = block(&trace_help, "--batch-photons");
    assert!(
        batch.contains("photons/32 rounded up, at most 10000"),
        "{batch}"
    );
    for photons in [1u64, 31, 640, 641, 320_000, 1_000_000_000] {
        assert_eq!(
            trace::runner::default_batch_photons(photons),
            photons.div_ceil(32).min(10_000),
            "{photons}"
        );
    }
    // ... and the batch counts the help promises.
    let batches = |p: u64| tally::n_batches(p, trace::runner::default_batch_photons(p));
    assert_eq!(batches(100), 25);
    for p in [1_000u64, 1_001, 4_097, 99_999, 320_000] {
        assert!(
            (31..=32).contains(&batches(p)),
            "{p} photons: {} batches",
            batches(p)
        );
    }
    assert!(batches(320_001) > 32);
    // ... and what a trace without --batch-photons writes.
    let dir = tempfile::tempdir().unwrap();
    let d: &Path = dir.path();
    std::fs::write(d.join("tiny.toml"), TINY).unwrap();
    let run = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_stokes"))
            .args(args)
            .current_dir(d)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run(&["spectra", "tiny.toml", "-o", "tiny.spectra"]);
    run(&[
        "trace",
        "tiny.toml",
        "--geometry",
        "analytic",
        "--photons",
        "640",
        "-o",
        "tiny.tally",
        "-q",
    ]);
    let t = tally::read_tally_file(&d.join("tiny.tally")).unwrap();
    assert_eq!((t.header.batch_photons, t.batches.len()), (20, 32));
}
