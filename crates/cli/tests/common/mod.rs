//! Helpers shared by the CLI end-to-end tests: a tiny bulk-phosphor scene
//! (a few thousand photons trace in well under a second) and a runner for the
//! built `stokes` binary.

#![allow(dead_code)]

use std::process::{Command, Output};

/// The `buckets.*` keys of metrics.json that every tally has (docs/reference.md).
pub const BUCKETS: [&str; 7] = [
    "exit.top",
    "exit.side",
    "exit.bottom",
    "absorbed.die",
    "absorbed.substrate",
    "absorbed.medium",
    "truncated",
];

/// Every bucket of a scene with a `[reflector]`: [`BUCKETS`] and `absorbed.reflector`.
pub const BUCKETS_WITH_REFLECTOR: [&str; 8] = [
    "exit.top",
    "exit.side",
    "exit.bottom",
    "absorbed.die",
    "absorbed.substrate",
    "absorbed.medium",
    "absorbed.reflector",
    "truncated",
];

/// The tiny bulk-phosphor scene.
pub const TINY: &str = r#"
name = "tiny"
[grid]
min_nm = 380
max_nm = 780
step_nm = 10
[source]
shape = "square"
size_mm = [1.0, 1.0]
emission = "lambertian"
spectrum = { gaussian = { peak_nm = 450, fwhm_nm = 20 } }
power_w = 1.0
[die]
size_mm = [1.0, 1.0]
reflectance = 0.6
[cap]
shape = "cylinder"
radius_mm = 1.25
height_mm = 0.25
gap_mm = 0.005
index = 1.5
[[cap.components]]
kind = "bulk"
scattering_per_mm = 10.0
anisotropy = 0.5
absorption_per_mm = { gaussian = { peak_nm = 455, fwhm_nm = 60, peak = 4.0 } }
fluorescence = { emission = { gaussian = { peak_nm = 567, fwhm_nm = 120 } }, quantum_yield = 0.9 }
[tally]
pixels = 16
angle_bins = 9
[run]
photons = 20000
seed = 3
"#;

/// Runs the built `stokes` binary with `args`.
pub fn stokes<I: IntoIterator<Item = S>, S: AsRef<std::ffi::OsStr>>(args: I) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args(args)
        .output()
        .expect("run stokes")
}

/// Runs the built `stokes` binary with `args` in `dir`.
pub fn stokes_in(args: &[&str], dir: &std::path::Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stokes"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run stokes")
}

/// The standard error of a run, as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The run, after asserting it succeeded (its stderr in the message if not).
pub fn ok(o: Output) -> Output {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        stderr(&o)
    );
    o
}

/// Exit 2, no panic, and every needle in the message.
pub fn refused(o: &Output, needles: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    for n in needles {
        assert!(e.contains(n), "`{n}` not in: {e}");
    }
}

/// A temp dir with `tiny.toml` (the [`TINY`] scene) and, made from it by
/// `stokes spectra`, `tiny.spectra`.
pub fn tiny_dir_with_spectra() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.toml"), TINY).unwrap();
    ok(stokes_in(
        &["spectra", "tiny.toml", "-o", "tiny.spectra"],
        dir.path(),
    ));
    dir
}

/// Rows of a CSV file as maps column → value (NaN for an empty field).
pub fn csv_rows(path: &std::path::Path) -> Vec<std::collections::HashMap<String, f64>> {
    csv_text_rows(&std::fs::read_to_string(path).unwrap())
}

/// Rows of CSV text as maps column → value (NaN for an empty field).
pub fn csv_text_rows(text: &str) -> Vec<std::collections::HashMap<String, f64>> {
    let mut lines = text.lines();
    let head: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    lines
        .map(|l| {
            head.iter()
                .cloned()
                .zip(l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)))
                .collect()
        })
        .collect()
}

/// (fraction, standard error) of bucket `b` in a metrics.json document.
pub fn bucket(m: &serde_json::Value, b: &str) -> (f64, f64) {
    (
        m["buckets"][b].as_f64().unwrap(),
        m["buckets"][format!("{b}_stderr")].as_f64().unwrap(),
    )
}

/// (θ_min, intensity, stderr) per row of a folded farfield.csv
/// (`theta_min_deg`, `intensity_w_sr`, `intensity_w_sr_stderr`; an empty
/// field is 0).
pub fn farfield_intensities(csv: &str) -> Vec<(f64, f64, f64)> {
    let z = |v: f64| if v.is_nan() { 0.0 } else { v };
    csv_text_rows(csv)
        .iter()
        .map(|r| {
            (
                r["theta_min_deg"],
                z(r["intensity_w_sr"]),
                z(r["intensity_w_sr_stderr"]),
            )
        })
        .collect()
}

/// `stokes run` of the scene text `scene` (written to `dir/name.toml`) into
/// `dir/name` with `photons` and the test seed `seed` (and `extra` flags):
/// its metrics.json, with the far-field rings' CSV text under `_farfield`
/// (empty without a far-field).
pub fn run_metrics(
    dir: &std::path::Path,
    name: &str,
    scene: &str,
    photons: u64,
    extra: &[&str],
    seed: u64,
) -> serde_json::Value {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, scene).unwrap();
    let out = dir.join(name);
    let (photons, seed) = (photons.to_string(), testkit::seed(seed).to_string());
    let mut args: Vec<&str> = vec![
        "run",
        path.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--photons",
        &photons,
        "--seed",
        &seed,
        "-q",
    ];
    args.extend_from_slice(extra);
    let o = stokes(&args);
    assert!(
        o.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(out.join("metrics.json")).unwrap();
    let mut m: serde_json::Value = serde_json::from_str(&text).unwrap();
    m["_farfield"] = serde_json::Value::String(
        std::fs::read_to_string(out.join("farfield.csv")).unwrap_or_default(),
    );
    m
}
