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

use common::stokes;
use plain::{PlainBatch, PlainGeometry, PlainScene};
use spectra::color::Colorimetry;
use testkit::{Comparison, SplitMix64};
use tally::BatchSummary;
use tally::read_tally_file;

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

fn check_ok(o: &std::process::Output, what: &str) {
    assert!(
        o.status.success(),
        "{what} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// `stokes spectra` then `stokes trace` of `mode`: the optical data and
/// the tally's batch summaries.
fn engine_run(
    dir: &Path,
    scene_text: &str,
    mode: &str,
    per_batch: u64,
    seed: u64,
) -> (medium::OpticalData, Vec<BatchSummary>) {
    let scene_path = dir.join("scene.toml");
    std::fs::write(&scene_path, scene_text).unwrap();
    let spectra_path = dir.join("scene.spectra");
    if !spectra_path.exists() {
        let o = stokes([
            "spectra".as_ref(),
            scene_path.as_os_str(),
            "-o".as_ref(),
            spectra_path.as_os_str(),
        ]);
        check_ok(&o, "stokes spectra");
    }
    let tally_path = dir.join(format!("{mode}.tally"));
    let photons = (BATCHES * per_batch).to_string();
    let batch = per_batch.to_string();
    let seed = seed.to_string();
    let o = stokes([
        "trace".as_ref(),
        scene_path.as_os_str(),
        "--spectra".as_ref(),
        spectra_path.as_os_str(),
        "--geometry".as_ref(),
        "analytic".as_ref(),
        "--mode".as_ref(),
        mode.as_ref(),
        "--photons".as_ref(),
        photons.as_ref(),
        "--batch-photons".as_ref(),
        batch.as_ref(),
        "--seed".as_ref(),
        seed.as_ref(),
        "--threads".as_ref(),
        "1".as_ref(),
        "-q".as_ref(),
        "-o".as_ref(),
        tally_path.as_os_str(),
    ]);
    check_ok(&o, "stokes trace");
    let tally = read_tally_file(&tally_path).unwrap();
    let optics = medium::optics::decode_optics(&std::fs::read(&spectra_path).unwrap()).unwrap();
    assert_eq!(tally.batches.len() as u64, BATCHES);
    (optics, tally.batches)
}

/// One batch's observables, per launched photon: 6 buckets, top and side
/// spectra in 5-bin bands, central-zone X, Y, Z.
fn observables(
    photons: u64,
    buckets: &[u64],
    faces: &[Vec<f64>; 3],
    center: &[f64],
    cmf: &Colorimetry,
) -> Vec<(String, f64)> {
    let np = photons as f64;
    let names = [
        "exit.top",
        "exit.side",
        "exit.bottom",
        "absorbed.die",
        "absorbed.substrate",
        "absorbed.medium",
    ];
    let mut v: Vec<(String, f64)> = names
        .iter()
        .zip(buckets)
        .map(|(n, b)| (n.to_string(), *b as f64 / np))
        .collect();
    for (f, name) in [(0, "top"), (1, "side")] {
        for (i, band) in faces[f].chunks(5).enumerate() {
            v.push((format!("{name} band {i}"), band.iter().sum::<f64>() / np));
        }
    }
    let lam = cmf.grid().centers_nm();
    let power: Vec<f64> = center
        .iter()
        .zip(lam)
        .map(|(p, l)| p * 500.0 / l / np)
        .collect();
    let xyz = cmf.xyz(&power);
    v.push(("center X".into(), xyz.x));
    v.push(("center Y".into(), xyz.y));
    v.push(("center Z".into(), xyz.z));
    v
}

fn compare(what: &str, engine: &[BatchSummary], plain: &[PlainBatch], cmf: &Colorimetry) {
    let oe: Vec<_> = engine
        .iter()
        .map(|b| {
            observables(
                b.photons,
                &b.buckets,
                &b.face_spectra,
                &b.center_spectrum,
                cmf,
            )
        })
        .collect();
    let op: Vec<_> = plain
        .iter()
        .map(|b| {
            observables(
                b.photons,
                &b.buckets,
                &b.face_spectra,
                &b.center_spectrum,
                cmf,
            )
        })
        .collect();
    let ne: u64 = engine.iter().map(|b| b.photons).sum();
    let npl: u64 = plain.iter().map(|b| b.photons).sum();
    let mut cmp = Comparison::new(what);
    for j in 0..oe[0].len() {
        let a: Vec<f64> = oe.iter().map(|o| o[j].1).collect();
        let b: Vec<f64> = op.iter().map(|o| o[j].1).collect();
        let total_a: f64 = a.iter().sum::<f64>();
        let total_b: f64 = b.iter().sum::<f64>();
        if total_a == 0.0 && total_b == 0.0 {
            continue; // a band no photon reaches in either
        }
        // One photon's worth of the whole run (per batch mean) as the floor.
        cmp.add(&oe[0][j].0, &a, &b, 1.0 / ne as f64, 1.0 / npl as f64);
    }
    for b in engine {
        assert_eq!(b.buckets[6], 0, "{what}: truncated photons in the engine");
    }
    cmp.assert_all(FAMILY_ALPHA);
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
    let (optics, mono) = engine_run(dir.path(), &text, "mono", 10_000, seed);
    check_optics(&optics, qy);
    let cmf = Colorimetry::new(&optics.grid);
    let plain = plain_batches(&optics, 10_000, seed ^ 0xA5A5);
    compare(&format!("{name}, mono"), &mono, &plain, &cmf);
    let (_, poly) = engine_run(dir.path(), &text, "poly", 1_500, seed + 1);
    compare(&format!("{name}, poly"), &poly, &plain, &cmf);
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
