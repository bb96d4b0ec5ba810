//! The engine against a second, deliberately plain implementation
//! (`plain/mod.rs`) in real fluorescent scenes: the white LED's cylinder
//! cap over a reflecting die **and a substrate**, 15 µm phosphor particles
//! with their **real Mie tables from `stokes spectra`**, re-emission by an
//! **EEM with quantum yield 0.75** and by **Kasha's rule with QY 0.7**.
//! `stokes trace` (mono and poly, `--geometry analytic`) writes the tally;
//! the plain transport traces the same optical data with its own geometry,
//! Fresnel, samplers and bookkeeping. The two must agree on the buckets,
//! the top and side face spectra in bands and the central-zone XYZ.
//!
//! Statistics: 40 batches on each side; each observable is compared by
//! Welch's t on batch means (`testkit::Comparison`), thresholds from the
//! Student-t quantile at the Šidák-corrected rate for a family false-alarm
//! rate of 1e-3 per scene and mode (≈ 23 comparisons: per comparison
//! α ≈ 4.3e-5, |t| ≲ 4.3). Seeds shift with `STOKES_TEST_SEED_OFFSET`.
//! What this catches that poly-against-mono cannot: any error the two
//! modes share (the optics preprocessing, EEM rows, QY, source, geometry,
//! Fresnel, die, substrate, tally bookkeeping).

mod common;
mod plain;

use std::path::Path;

use plain::engine::{compare, engine_run};
use plain::{PlainBatch, PlainGeometry, PlainScene};
use spectra::color::Colorimetry;
use testkit::SplitMix64;

const BATCHES: u64 = 40;
const FAMILY_ALPHA: f64 = 1e-3;

/// The white-LED scene on a 10 nm grid, with a substrate of reflectance
/// 0.5 and the fluorescence given.
fn scene(fluorescence: &str) -> String {
    format!(
        r#"
name = "plain-reference"
[grid]
min_nm = 380
max_nm = 780
step_nm = 10
[source]
shape = "square"
size_mm = [1.0, 1.0]
emission = "lambertian"
spectrum = {{ gaussian = {{ peak_nm = 450, fwhm_nm = 20 }} }}
power_w = 1.0
[die]
size_mm = [1.0, 1.0]
reflectance = 0.6
[substrate]
reflectance = 0.5
[cap]
shape = "cylinder"
radius_mm = 1.25
height_mm = 0.25
gap_mm = 0.005
index = 1.5
absorption_per_mm = 0.0
[[cap.components]]
kind = "particles"
diameter_um = 15.0
index = 2.0
k = {{ gaussian = {{ peak_nm = 455, fwhm_nm = 60, peak = 1.8e-3, min_nm = 380, max_nm = 540 }} }}
volume_fraction = 0.12
fluorescence = {fluorescence}
[tally]
pixels = 16
central_zone_mm = [1.0, 1.0]
angle_bins = 6
[run]
photons = 1000
seed = 1
"#
    )
}

fn geometry() -> PlainGeometry {
    PlainGeometry {
        source_size_mm: [1.0, 1.0],
        die_size_mm: [1.0, 1.0],
        radius_mm: 1.25,
        gap_mm: 0.005,
        height_mm: 0.25,
        central_zone_mm: [1.0, 1.0],
        volume_fraction: 0.12,
    }
}

/// The reference EEM with every row scaled to photon yield `qy`.
fn scaled_eem(qy: f64) -> String {
    let text = include_str!("../../../data/scenes/white-led-eem.csv");
    let mut out = String::new();
    for line in text.lines() {
        if line.starts_with('#') || line.starts_with("excitation") {
            out.push_str(line);
        } else {
            let mut cells = line.split(',');
            out.push_str(cells.next().unwrap());
            for c in cells {
                let v: f64 = c.trim().parse().unwrap();
                out.push_str(&format!(",{:.9e}", v * qy));
            }
        }
        out.push('\n');
    }
    out
}

fn plain_batches(optics: &medium::OpticalData, per_batch: u64, seed: u64) -> Vec<PlainBatch> {
    let scene = PlainScene::new(optics, &geometry());
    let mut rng = SplitMix64(seed);
    (0..BATCHES)
        .map(|_| scene.trace_batch(&mut rng, per_batch))
        .collect()
}

/// The optical data really are what the test claims: Mie tables, the yield
/// set, a substrate.
fn check_optics(o: &medium::OpticalData, qy: f64) {
    let c = &o.components[0];
    assert!(
        c.phase
            .iter()
            .all(|p| matches!(p, medium::PhaseFunction::Tabulated(_))),
        "the phase functions must be Mie tables"
    );
    let f = c.fluorescence.as_ref().expect("fluorescence");
    let mu_a = c.extinction.mu_a_per_mm();
    let max = mu_a.iter().cloned().fold(0.0, f64::max);
    for (k, q) in f.quantum_yield.iter().enumerate() {
        // The bins that carry the absorption (the EEM's rows end at 540 nm).
        if mu_a[k] > 1e-2 * max {
            assert!((q - qy).abs() < 1e-3, "QY[{k}] = {q}, want {qy}");
        }
    }
    assert!(o.substrate_reflectance.is_some());
}

fn run(name: &str, fluorescence: &str, qy: f64, extra: impl FnOnce(&Path)) {
    let dir = tempfile::tempdir().unwrap();
    extra(dir.path());
    let text = scene(fluorescence);
    let seed = testkit::seed(7);
    let (optics, mono) = engine_run(dir.path(), &text, "mono", BATCHES, 10_000, seed);
    check_optics(&optics, qy);
    let cmf = Colorimetry::new(&optics.grid);
    let plain = plain_batches(&optics, 10_000, seed ^ 0xA5A5);
    compare(&format!("{name}, mono"), &mono, &plain, &cmf).assert_all(FAMILY_ALPHA);
    let (_, poly) = engine_run(dir.path(), &text, "poly", BATCHES, 1_500, seed + 1);
    compare(&format!("{name}, poly"), &poly, &plain, &cmf).assert_all(FAMILY_ALPHA);
}

#[test]
fn engine_matches_plain_transport_eem_qy_075_with_substrate() {
    run("EEM, QY 0.75", r#"{ eem = "eem.csv" }"#, 0.75, |dir| {
        std::fs::write(dir.join("eem.csv"), scaled_eem(0.75)).unwrap()
    });
}

#[test]
fn engine_matches_plain_transport_kasha_qy_07_with_substrate() {
    run(
        "Kasha, QY 0.7",
        r#"{ emission = { gaussian = { peak_nm = 567, fwhm_nm = 120 } }, quantum_yield = 0.7 }"#,
        0.7,
        |_| {},
    );
}
