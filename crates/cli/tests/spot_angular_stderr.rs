//! The standard errors of the spot figures and of angular.csv (the
//! `SPOTBLKS` section, `--spot-blocks`) end to end:
//! - calibration: over 24 independent seeds of the tiny scene, the spread
//!   of each spot figure and of one angular bin's x and y around their mean
//!   matches the reported standard errors (Σ z² against χ² with n − 1
//!   degrees of freedom, two-sided at α = 1e-3);
//! - shards of a run merged = the single run's bytes;
//! - the section's decode refuses a truncated or foreign payload, naming
//!   the section and what is wrong;
//! - without the section nothing changes: no `_stderr` key or column, and
//!   the summary says how to get them.

mod common;

use std::path::Path;

use common::{csv_rows, ok, stokes_in};
use tally::section::decode_section;
use tally::{SpotBlocks, TallySection};

/// Traces the tiny scene in `d` into `out` with `extra` flags.
fn trace(d: &Path, out: &str, extra: &[&str]) {
    let mut args = vec![
        "trace",
        "tiny.toml",
        "--spectra",
        "tiny.spectra",
        "--geometry",
        "analytic",
        "-o",
        out,
        "-q",
    ];
    args.extend_from_slice(extra);
    ok(stokes_in(&args, d));
}

/// Analyses `tally` in `d` into directory `out`; the stdout summary.
fn analyze(d: &Path, tally: &str, out: &str) -> String {
    let o = ok(stokes_in(&["analyze", tally, "-o", out], d));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn metrics(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Two-sided test at α = 1e-3 that Σ z² of n estimates around their mean
/// (n − 1 degrees of freedom) is a χ² draw: the z use each run's own
/// standard error.
fn assert_calibrated(name: &str, values: &[(f64, f64)]) {
    let n = values.len();
    let mean = values.iter().map(|v| v.0).sum::<f64>() / n as f64;
    assert!(
        values.iter().all(|v| v.1.is_finite() && v.1 > 0.0),
        "{name}: a standard error is not a positive number: {values:?}"
    );
    let s: f64 = values.iter().map(|(v, e)| ((v - mean) / e).powi(2)).sum();
    let sf = testkit::chi2_sf(s, n - 1);
    eprintln!(
        "{name}: Σ z² = {s:.2} over {n} seeds, P(χ²_{} > Σ z²) = {sf:.3}",
        n - 1
    );
    assert!(
        (5e-4..=1.0 - 5e-4).contains(&sf),
        "{name}: Σ z² = {s:.2} over {n} seeds (P(χ²_{} > it) = {sf:.2e}): the standard \
         errors do not match the spread (mean {mean}, runs {values:?})",
        n - 1
    );
}

#[test]
fn spot_and_angular_errors_match_the_spread_over_seeds() {
    let dir = common::tiny_dir_with_spectra();
    let d = dir.path();
    const SEEDS: u64 = 24;
    let spot_keys = [
        "squareness",
        "half_max_area_mm2",
        "rms_radius_mm",
        "centroid_x_mm",
        "kurtosis_ratio",
        "peak_to_mean",
    ];
    let mut spot: Vec<Vec<(f64, f64)>> = vec![Vec::new(); spot_keys.len()];
    let (mut bin_x, mut bin_y) = (Vec::new(), Vec::new());
    for seed in 0..SEEDS {
        let t = format!("s{seed}.tally");
        let seed_text = (1000 + seed).to_string();
        trace(
            d,
            &t,
            &[
                "--seed",
                &seed_text,
                "--photons",
                "16000",
                "--batch-photons",
                "250",
                "--spot-blocks",
                "16",
                "--set",
                "tally.pixels=32",
                "--threads",
                "1",
            ],
        );
        let out = format!("a{seed}");
        analyze(d, &t, &out);
        let m = metrics(&d.join(&out).join("metrics.json"));
        for (i, k) in spot_keys.iter().enumerate() {
            let v = m["spot"][k].as_f64().unwrap();
            let e = m["spot"][format!("{k}_stderr")]
                .as_f64()
                .unwrap_or(f64::NAN);
            spot[i].push((v, e));
        }
        // Bin 2 of 9 (40°–60°): well lit.
        let rows = csv_rows(&d.join(&out).join("angular.csv"));
        let f = |k: &str| rows[2][k];
        bin_x.push((f("x"), f("x_stderr")));
        bin_y.push((f("y"), f("y_stderr")));
    }
    for (k, v) in spot_keys.iter().zip(&spot) {
        assert_calibrated(&format!("spot.{k}"), v);
    }
    assert_calibrated("angular bin 2 x", &bin_x);
    assert_calibrated("angular bin 2 y", &bin_y);
}

#[test]
fn spot_block_shards_merge_byte_for_byte_into_one_run() {
    let dir = common::tiny_dir_with_spectra();
    let d = dir.path();
    let flags = ["--photons", "4000", "--batch-photons", "250"];
    // The scene key and the flag make the same tally.
    trace(
        d,
        "one.tally",
        &[
            &flags[..],
            &["--set", "tally.spot_blocks=4", "--threads", "2"],
        ]
        .concat(),
    );
    let one = std::fs::read(d.join("one.tally")).unwrap();
    let t = tally::read_tally(&one).unwrap();
    let sb = t
        .sections
        .spot_blocks
        .as_ref()
        .expect("a spot-blocks section");
    assert_eq!(sb.blocks, 4);
    assert_eq!(sb.batches, vec![4, 4, 4, 4]);
    assert_eq!(sb.photons.iter().sum::<u64>(), t.totals.photons);
    for i in 0..3 {
        trace(
            d,
            &format!("s{i}.tally"),
            &[
                &flags[..],
                &["--spot-blocks", "4", "--shard", &format!("{i}/3")],
            ]
            .concat(),
        );
    }
    ok(stokes_in(
        &["merge", "s2.tally", "s0.tally", "s1.tally", "-o", "m.tally"],
        d,
    ));
    assert!(
        std::fs::read(d.join("m.tally")).unwrap() == one,
        "merged spot-block shards differ from one run"
    );
    // Continuing with other blocks is refused, naming the fix.
    let o = stokes_in(
        &[
            "trace",
            "tiny.toml",
            "--spectra",
            "tiny.spectra",
            "--geometry",
            "analytic",
            "-o",
            "one.tally",
            "--photons",
            "8000",
            "--batch-photons",
            "250",
            "--spot-blocks",
            "8",
        ],
        d,
    );
    common::refused(&o, &["--spot-blocks 4", "asks 8", "same --spot-blocks"]);
}

#[test]
fn the_section_decode_refuses_a_truncated_or_foreign_payload() {
    let dir = common::tiny_dir_with_spectra();
    let d = dir.path();
    trace(
        d,
        "t.tally",
        &[
            "--photons",
            "2000",
            "--batch-photons",
            "250",
            "--spot-blocks",
            "4",
        ],
    );
    let t = tally::read_tally(&std::fs::read(d.join("t.tally")).unwrap()).unwrap();
    let sb = t.sections.spot_blocks.clone().unwrap();
    let mut words = Vec::new();
    sb.encode(&mut words);
    assert_eq!(decode_section::<SpotBlocks>(&words, &t.header).unwrap(), sb);
    let err = |w: &[u64]| {
        decode_section::<SpotBlocks>(w, &t.header)
            .unwrap_err()
            .to_string()
    };
    // Truncated: the last word missing.
    let e = err(&words[..words.len() - 1]);
    assert!(
        e.contains("section SPOTBLKS") && e.contains("shorter than its content"),
        "{e}"
    );
    // One word too many.
    let e = err(&[words.clone(), vec![0]].concat());
    assert!(e.contains("SPOTBLKS") && e.contains("1 words left"), "{e}");
    // Another tally's layout (pixels of another image).
    let mut foreign = words.clone();
    foreign[1] = 64;
    let e = err(&foreign);
    assert!(
        e.contains("SPOTBLKS") && e.contains("not the layout's"),
        "{e}"
    );
    // A block count out of range, and a payload of another section.
    let mut one_block = words.clone();
    one_block[0] = 1;
    assert!(err(&one_block).contains("1 blocks"), "{}", err(&one_block));
    let e = err(&[7u64; 40]);
    assert!(e.contains("SPOTBLKS"), "{e}");
    // The file as a whole: cut short, it is refused by the reader, naming the file.
    let bytes = std::fs::read(d.join("t.tally")).unwrap();
    std::fs::write(d.join("cut.tally"), &bytes[..bytes.len() - 40]).unwrap();
    let o = stokes_in(&["analyze", "cut.tally", "-o", "cut"], d);
    assert!(!o.status.success());
    let e = common::stderr(&o);
    assert!(e.contains("cut.tally") && !e.contains("panicked"), "{e}");
}

#[test]
fn without_the_section_there_are_no_errors_and_the_summary_says_so() {
    let dir = common::tiny_dir_with_spectra();
    let d = dir.path();
    trace(d, "t.tally", &["--photons", "2000"]);
    let out = analyze(d, "t.tally", "a");
    assert!(
        out.contains("no standard errors: trace with --spot-blocks"),
        "{out}"
    );
    let m = metrics(&d.join("a/metrics.json"));
    let spot = m["spot"].as_object().unwrap();
    assert!(spot.keys().all(|k| !k.ends_with("_stderr")), "{spot:?}");
    let head = std::fs::read_to_string(d.join("a/angular.csv")).unwrap();
    assert!(!head.lines().next().unwrap().contains("stderr"), "{head}");
    // With it: the summary shows ± on the spot figures.
    trace(d, "s.tally", &["--photons", "4000", "--spot-blocks", "8"]);
    let out = analyze(d, "s.tally", "b");
    let line = out.lines().find(|l| l.contains("spot")).unwrap();
    assert_eq!(line.matches('±').count(), 3, "{line}");
    // The report's angular plot has an error bar (a path) per lit bin below
    // 90° only with the standard errors.
    let bars = |analysis: &str, report: &str| {
        ok(stokes_in(
            &["report", analysis, "-o", report, "--param", "photons"],
            d,
        ));
        let svg = std::fs::read_to_string(d.join(report).join("angular.svg")).unwrap();
        svg.matches("<path").count()
    };
    let (without, with) = (bars("a", "ra"), bars("b", "rb"));
    let lit_forward = csv_rows(&d.join("b/angular.csv"))
        .iter()
        .filter(|r| r["theta_max_deg"] <= 90.0 && r["power_w"] > 0.0 && r["cct_k"].is_finite())
        .count();
    assert_eq!(with - without, lit_forward, "{with} vs {without} paths");
}
