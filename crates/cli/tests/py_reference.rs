//! A Percus–Yevick scene traced against an independent estimate of its
//! scattering coefficient and phase function.
//!
//! The scene: 2 µm particles (n = 2.0 in a binder of n = 1.5, x ≈ 21) at
//! a volume fraction of 0.35 with `dependent_scattering = "percus-yevick"`
//! in a thin cylinder cap (0.02 mm, optical depth ≈ 7) over a reflecting
//! die and substrate. At this density the structure factor removes a large
//! part of the forward scattering, so μ_s and g differ clearly from the
//! independent-scattering values.
//!
//! The independent estimate, per bin, written here from the definitions:
//! the single-sphere Mie intensity i(μ) (`medium::mie`, itself checked
//! against published Mie references in medium's tests) times S(q) from the
//! PY *direct correlation function* transformed numerically
//! (`testkit::percus_yevick`, not the closed form of `medium::dense`), with
//! q d = 4x sin(θ/2); then σ_sca = σ_Mie ∫ i S dμ / ∫ i dμ and
//! g = ∫ μ i S dμ / ∫ i S dμ by Simpson's rule on 20 001 nodes (not the
//! engine's adaptive table and trapezoid), and N = f / (π d³/6).
//!
//! Checks:
//! 1. the `.spectra` file's σ_sca and g equal the estimate (relative 1e-3
//!    for σ_sca, 2e-3 absolute for g: the engine's table is adaptive to
//!    ≈ 1e-4);
//! 2. the engine's mono and poly traces agree with the plain transport
//!    (`plain/mod.rs`) fed with the *independent* μ_s and the tabulated
//!    i S on the fine nodes — buckets and face spectra, Welch's t on batch
//!    means at a family false-alarm rate of 1e-3;
//! 3. the same plain transport fed with the independent-scattering values
//!    (σ_Mie, i without S) is told apart from the engine (some |t| beyond
//!    its threshold), so check 2 has the power to see the structure factor.

mod common;
mod plain;

use medium::complex::C64;
use medium::mie::{mie, size_parameter};
use plain::engine::{compare, engine_run};
use plain::{PlainBatch, PlainGeometry, PlainPhase, PlainScene};
use spectra::color::Colorimetry;
use tally::BatchSummary;
use testkit::{Comparison, SplitMix64};

const BATCHES: u64 = 40;
const FAMILY_ALPHA: f64 = 1e-3;
const DIAMETER_UM: f64 = 2.0;
const N_PARTICLE: f64 = 2.0;
const N_BINDER: f64 = 1.5;
const VOLUME_FRACTION: f64 = 0.35;
const HEIGHT_MM: f64 = 0.004;

fn scene() -> String {
    format!(
        r#"
name = "py-reference"
[grid]
min_nm = 430
max_nm = 470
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
height_mm = {HEIGHT_MM}
gap_mm = 0.005
index = {N_BINDER}
absorption_per_mm = 0.0
[[cap.components]]
kind = "particles"
diameter_um = {DIAMETER_UM}
index = {N_PARTICLE}
volume_fraction = {VOLUME_FRACTION}
dependent_scattering = "percus-yevick"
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
        height_mm: HEIGHT_MM,
        central_zone_mm: [1.0, 1.0],
        volume_fraction: VOLUME_FRACTION,
    }
}

/// One bin's independent optics: μ_s (1/mm), g and the phase density on
/// the nodes, with and without the structure factor.
struct BinOptics {
    mu_s_py: f64,
    g_py: f64,
    phase_py: PlainPhase,
    mu_s_independent: f64,
    phase_independent: PlainPhase,
}

fn simpson(h: f64, f: &[f64]) -> f64 {
    let n = f.len() - 1;
    assert!(n % 2 == 0);
    let inner: f64 = (1..n)
        .map(|i| if i % 2 == 1 { 4.0 } else { 2.0 } * f[i])
        .sum();
    (f[0] + f[n] + inner) * h / 3.0
}

fn bin_optics(lambda_nm: f64) -> BinOptics {
    let x = size_parameter(DIAMETER_UM, N_BINDER, lambda_nm);
    let sphere = mie(x, C64::new(N_PARTICLE / N_BINDER, 0.0)).unwrap();
    let area_mm2 = std::f64::consts::PI * 0.25 * (DIAMETER_UM * 1e-3).powi(2);
    let sigma_mie_mm2 = sphere.efficiencies().qsca * area_mm2;
    let number_per_mm3 =
        VOLUME_FRACTION / (std::f64::consts::PI / 6.0 * (DIAMETER_UM * 1e-3).powi(3));
    let nodes = 20_000;
    let h = 2.0 / nodes as f64;
    let mu: Vec<f64> = (0..=nodes)
        .map(|i| (-1.0 + i as f64 * h).min(1.0))
        .collect();
    let i_mie = sphere.intensities(&mu);
    let s: Vec<f64> = mu
        .iter()
        .map(|&m| {
            let qd = 4.0 * x * (0.5 * (1.0 - m)).max(0.0).sqrt();
            testkit::percus_yevick::py_structure_factor(qd, VOLUME_FRACTION)
        })
        .collect();
    // The quadrature is good to 1e-5: ∫ i dμ = Q_sca x²/2 exactly.
    let qsca = sphere.efficiencies().qsca;
    let exact = qsca * x * x / 2.0;
    assert!(
        (simpson(h, &i_mie) / exact - 1.0).abs() < 1e-5,
        "{lambda_nm} nm: quadrature of i"
    );
    let i_py: Vec<f64> = i_mie.iter().zip(&s).map(|(i, s)| i * s).collect();
    let ratio = simpson(h, &i_py) / simpson(h, &i_mie);
    let first_moment: Vec<f64> = i_py.iter().zip(&mu).map(|(i, m)| i * m).collect();
    BinOptics {
        mu_s_py: number_per_mm3 * sigma_mie_mm2 * ratio,
        g_py: simpson(h, &first_moment) / simpson(h, &i_py),
        phase_py: PlainPhase::from_nodes(&mu, &i_py),
        mu_s_independent: number_per_mm3 * sigma_mie_mm2,
        phase_independent: PlainPhase::from_nodes(&mu, &i_mie),
    }
}

/// Scattering events per photon, the observable most directly ∝ μ_s (mono
/// only: a poly packet's collisions are not photon scatterings).
fn add_scatters(cmp: &mut Comparison, engine: &[BatchSummary], plain: &[PlainBatch]) {
    let a: Vec<f64> = engine
        .iter()
        .map(|b| b.events[0] as f64 / b.photons as f64)
        .collect();
    let b: Vec<f64> = plain
        .iter()
        .map(|b| b.scatters as f64 / b.photons as f64)
        .collect();
    let n = |v: &[f64]| 1.0 / v.len() as f64 / 4_000.0;
    cmp.add("scatters per photon", &a, &b, n(&a), n(&b));
}

#[test]
fn percus_yevick_scene_matches_an_independent_estimate_of_its_mu_s_and_g() {
    let dir = tempfile::tempdir().unwrap();
    let seed = testkit::seed(31);
    let (optics, mono) = engine_run(dir.path(), &scene(), "mono", BATCHES, 4_000, seed);
    let lambda = optics.grid.centers_nm().to_vec();
    let independent: Vec<BinOptics> = lambda.iter().map(|&l| bin_optics(l)).collect();

    // 1. The optical data.
    let c = &optics.components[0];
    let mu_s = c.extinction.mu_s_per_mm();
    for (k, b) in independent.iter().enumerate() {
        let g = c.phase[k].mean_cosine();
        eprintln!(
            "{} nm: μ_s {:.3} vs independent {:.3} /mm (without S: {:.3}); g {g:.4} vs {:.4}",
            lambda[k], mu_s[k], b.mu_s_py, b.mu_s_independent, b.g_py
        );
        assert!(
            (mu_s[k] / b.mu_s_py - 1.0).abs() < 1e-3,
            "{} nm: μ_s {} vs independent {}",
            lambda[k],
            mu_s[k],
            b.mu_s_py
        );
        assert!(
            (g - b.g_py).abs() < 2e-3,
            "{} nm: g {g} vs independent {}",
            lambda[k],
            b.g_py
        );
        // The structure factor matters here, so the comparison has power.
        assert!(
            b.mu_s_py < 0.9 * b.mu_s_independent,
            "{} nm: S barely acts",
            lambda[k]
        );
    }

    // 2. The engine's transport against the plain one on independent optics.
    let cmf = Colorimetry::new(&optics.grid);
    let plain_with = |py: bool, seed: u64, per_batch: u64| {
        let mut scene = PlainScene::new(&optics, &geometry());
        let (mu_s, phase) = independent
            .iter()
            .map(|b| {
                if py {
                    (b.mu_s_py, b.phase_py.clone())
                } else {
                    (b.mu_s_independent, b.phase_independent.clone())
                }
            })
            .unzip();
        scene.set_scattering(0, mu_s, phase);
        let mut rng = SplitMix64(seed);
        (0..BATCHES)
            .map(|_| scene.trace_batch(&mut rng, per_batch))
            .collect::<Vec<_>>()
    };
    let plain_py = plain_with(true, seed ^ 0x5A5A, 4_000);
    let mut mono_cmp = compare("PY scene, mono", &mono, &plain_py, &cmf);
    add_scatters(&mut mono_cmp, &mono, &plain_py);
    mono_cmp.assert_all(FAMILY_ALPHA);
    let (_, poly) = engine_run(dir.path(), &scene(), "poly", BATCHES, 1_000, seed + 1);
    compare("PY scene, poly", &poly, &plain_py, &cmf).assert_all(FAMILY_ALPHA);

    // 3. Without the structure factor the plain transport is told apart.
    let plain_independent = plain_with(false, seed ^ 0x5A5A, 4_000);
    let mut against = compare(
        "PY scene vs independent scattering",
        &mono,
        &plain_independent,
        &cmf,
    );
    add_scatters(&mut against, &mono, &plain_independent);
    let worst = against.worst(FAMILY_ALPHA);
    eprintln!("PY scene vs independent scattering: worst |t| / threshold {worst:.1}");
    assert!(
        worst > 1.0,
        "the comparison cannot tell the PY optics from independent scattering (worst |t|/threshold {worst:.2})"
    );
}
