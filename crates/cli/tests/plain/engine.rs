//! The engine's side of the comparisons with the plain transport: run
//! `stokes spectra` and `stokes trace`, turn batches into observables, and
//! compare them with the plain transport's batches.

use std::path::Path;

use spectra::color::Colorimetry;
use tally::read_tally_file;
use tally::BatchSummary;
use testkit::Comparison;

use super::PlainBatch;
use crate::common::stokes;

pub fn check_ok(o: &std::process::Output, what: &str) {
    assert!(
        o.status.success(),
        "{what} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// `stokes spectra` then `stokes trace` of `mode`: the optical data and
/// the tally's batch summaries.
pub fn engine_run(
    dir: &Path,
    scene_text: &str,
    mode: &str,
    batches: u64,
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
    let photons = (batches * per_batch).to_string();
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
    assert_eq!(tally.batches.len() as u64, batches);
    (optics, tally.batches)
}

/// One batch's observables, per launched photon: 6 buckets, top and side
/// spectra in 5-bin bands, central-zone X, Y, Z.
pub fn observables(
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

/// The engine's and the plain transport's batches compared observable by
/// observable (one family; the caller asserts or inspects it).
pub fn compare(
    what: &str,
    engine: &[BatchSummary],
    plain: &[PlainBatch],
    cmf: &Colorimetry,
) -> Comparison {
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
    cmp
}
