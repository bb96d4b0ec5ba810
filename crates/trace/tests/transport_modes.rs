//! poly against mono (issue 5, "done" item 3): the two transport modes trace
//! the same physics, so on a white-LED-like scene (cylindrical cap over a
//! reflecting die, a Gaussian absorption band, the physics §3 Gaussian-shift
//! EEM with re-absorption) they must agree on the buckets, the top- and
//! side-face spectra in 8 bands and the central-zone XYZ, at weak, medium
//! and strong conversion: Welch's t on batch means (40 batches each, so
//! the t distribution is near normal), each of the 24 comparisons of a
//! scene against the Student-t quantile at the Šidák rate for a family
//! false-alarm rate of 1e-3 per scene (α ≈ 4.2e-5 per comparison,
//! |t| ≲ 4.4; `testkit::Comparison`). With four scenes the file raises a
//! false alarm with probability ≈ 4e-3 under any random stream; seeds shift
//! with `STOKES_TEST_SEED_OFFSET` (`make test-seeds`). The four scenes also exercise the phase paths of a
//! poly collision: one shared HG, HG with g per bin, two components, and
//! per-bin tables on different nodes (poly resamples them onto one common
//! node set, mono samples them as they are).
//!
//! This is the test that catches the subtle poly bugs (found in a prototype of both estimators: a missed
//! real-collision reweight, a phase density per unit cos θ instead of per
//! steradian): they keep the packet weight at 1 and show only here.

mod transport_support;

use medium::phase::TabulatedPhase;
use medium::{OpticalData, PhaseFunction};
use spectra::color::Colorimetry;
use testkit::Comparison;
use trace::cap::CapGeometry;
use trace::setup::{DieModel, Emission, SourceShape};
use trace::tally::{BatchTally, Bucket};
use trace::transport::Transport;
use trace::Mode;
use transport_support::*;

const BATCHES: u64 = 40;
/// Family false-alarm rate of one scene's comparisons.
const FAMILY_ALPHA: f64 = 1e-3;

#[derive(Clone, Copy)]
enum Phases {
    SharedHg,
    HgPerBin,
    TwoComponents,
    /// Rippled, forward-peaked tables on different nodes per bin (as per-bin
    /// Mie tables are): poly resamples them onto one common node set.
    TabulatedPerBin,
}

/// The white-LED-like optics at volume fraction `f` (12 % = the reference):
/// μ_s = 25/mm · f/0.12, absorption band peak 3/mm · f/0.12.
fn led_optics(f: f64, phases: Phases) -> OpticalData {
    let mut o = grey_optics(1.5, 0.0, 0.0, 0.0, 0.6);
    let g = o.grid.clone();
    let n = g.len();
    let scale = f / 0.12;
    let mu_a = absorption_band(&g, 3.0 * scale);
    let fl = spec_eem(&g, &mu_a);
    let hg_per_bin: Vec<PhaseFunction> = g
        .centers_nm()
        .iter()
        .map(|l| PhaseFunction::HenyeyGreenstein {
            g: 0.85 + 0.06 * (l - 580.0) / 200.0,
        })
        .collect();
    let tabulated_per_bin: Vec<PhaseFunction> = g
        .centers_nm()
        .iter()
        .map(|l| {
            let hg = PhaseFunction::HenyeyGreenstein {
                g: 0.85 + 0.06 * (l - 580.0) / 200.0,
            };
            let x = 20_000.0 / l;
            PhaseFunction::Tabulated(
                TabulatedPhase::adaptive(
                    |mu| hg.pdf(mu) * (1.0 + 0.3 * (x * mu.clamp(-1.0, 1.0).acos()).cos()),
                    x,
                )
                .unwrap(),
            )
        })
        .collect();
    o.components = match phases {
        Phases::TabulatedPerBin => vec![bulk(
            n,
            vec![25.0 * scale; n],
            mu_a,
            tabulated_per_bin,
            Some(fl),
        )],
        Phases::SharedHg => vec![bulk(
            n,
            vec![25.0 * scale; n],
            mu_a,
            vec![PhaseFunction::HenyeyGreenstein { g: 0.85 }; n],
            Some(fl),
        )],
        Phases::HgPerBin => vec![bulk(n, vec![25.0 * scale; n], mu_a, hg_per_bin, Some(fl))],
        Phases::TwoComponents => vec![
            // A clear forward scatterer plus a weakly, isotropically scattering phosphor.
            bulk(n, vec![20.0 * scale; n], vec![0.0; n], hg_per_bin, None),
            bulk(
                n,
                vec![5.0 * scale; n],
                mu_a,
                vec![PhaseFunction::Isotropic; n],
                Some(fl),
            ),
        ],
    };
    // A little binder absorption in the red, so `absorbed.medium` has a non-fluorescent part.
    o.cap_absorption_per_mm = g
        .centers_nm()
        .iter()
        .map(|l| if *l > 650.0 { 0.2 } else { 0.0 })
        .collect();
    o
}

fn led_transport(f: f64, phases: Phases) -> Transport {
    Transport::from_setup(setup(
        led_optics(f, phases),
        source(
            SourceShape::Square {
                width_mm: 1.0,
                depth_mm: 1.0,
            },
            Emission::Lambertian,
        ),
        CapGeometry::Cylinder {
            radius_mm: 1.25,
            z_bottom_mm: GAP_MM,
            z_top_mm: GAP_MM + 0.25,
        },
        Some(DieModel {
            size_mm: [1.0, 1.0],
            thickness_mm: 0.0,
        }),
        1.25,
    ))
    .unwrap()
}

/// Per-batch observables: 5 buckets, 8 top bands, 8 side bands, center X, Y, Z.
fn observables(b: &BatchTally, cmf: &Colorimetry) -> Vec<(String, f64)> {
    let np = b.photons as f64;
    let mut v = Vec::new();
    for bk in [
        Bucket::ExitTop,
        Bucket::ExitSide,
        Bucket::ExitBottom,
        Bucket::AbsorbedDie,
        Bucket::AbsorbedMedium,
    ] {
        v.push((bk.key().to_string(), b.buckets[bk as usize] as f64 / np));
    }
    for (face, name) in [(0, "top"), (1, "side")] {
        for (i, x) in bands(&b.face_spectra[face][..80], 10).iter().enumerate() {
            v.push((format!("{name} band {i}"), x / np));
        }
    }
    // Photon numbers → power (∝ 1/λ) → XYZ.
    let lam = cmf.grid().centers_nm();
    let power: Vec<f64> = b
        .center_spectrum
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

fn compare_modes(f: f64, phases: Phases, mono_per_batch: u64, poly_per_batch: u64) {
    compare_modes_seeded(f, phases, mono_per_batch, poly_per_batch, 10)
}

fn compare_modes_seeded(
    f: f64,
    phases: Phases,
    mono_per_batch: u64,
    poly_per_batch: u64,
    seed: u64,
) {
    let t = led_transport(f, phases);
    let cmf = Colorimetry::new(&t.optics().grid);
    // The same photons as 20 batches of the given size, in 40 batches.
    let (mono_per_batch, poly_per_batch) = (mono_per_batch / 2, poly_per_batch / 2);
    let mono = run_batches(&t, Mode::Mono, seed, BATCHES, mono_per_batch);
    let poly = run_batches(&t, Mode::Poly, seed + 1, BATCHES, poly_per_batch);
    let om: Vec<Vec<(String, f64)>> = mono.iter().map(|b| observables(b, &cmf)).collect();
    let op: Vec<Vec<(String, f64)>> = poly.iter().map(|b| observables(b, &cmf)).collect();
    let mut cmp = Comparison::new(&format!("f = {f}"));
    // Floor each error at one photon's worth of the total, for bands so
    // sparse that a mode may see none.
    let floor_m = 1.0 / (BATCHES * mono_per_batch) as f64;
    let floor_p = 1.0 / (BATCHES * poly_per_batch) as f64;
    for j in 0..om[0].len() {
        let a: Vec<f64> = om.iter().map(|o| o[j].1).collect();
        let b: Vec<f64> = op.iter().map(|o| o[j].1).collect();
        if a.iter().chain(&b).all(|x| *x == 0.0) {
            continue;
        }
        cmp.add(&om[0][j].0, &a, &b, floor_m, floor_p);
    }
    cmp.assert_all(FAMILY_ALPHA);
    // Conversion really happened, and the books balance exactly (run_batches).
    let fl: u64 = mono.iter().map(|b| b.events[1]).sum();
    assert!(fl > 0, "no fluorescence events in mono");
}

#[test]
#[ignore]
fn high_statistics_reference() {
    compare_modes_seeded(0.12, Phases::SharedHg, 500_000, 500_000, 100);
}

#[test]
fn poly_agrees_with_mono_weak_conversion_hg_per_bin() {
    compare_modes(0.03, Phases::HgPerBin, 40_000, 40_000);
}

#[test]
fn poly_agrees_with_mono_reference_conversion_shared_hg() {
    compare_modes(0.12, Phases::SharedHg, 20_000, 20_000);
}

#[test]
fn poly_agrees_with_mono_strong_conversion_two_components() {
    compare_modes(0.20, Phases::TwoComponents, 20_000, 20_000);
}

#[test]
fn poly_agrees_with_mono_reference_conversion_tabulated_per_bin() {
    compare_modes(0.12, Phases::TabulatedPerBin, 20_000, 20_000);
}
