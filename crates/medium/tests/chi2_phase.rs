//! Chi-square tests of every phase-function sampler (Mitsuba style, see
//! `testkit::chi2_direction_test`): tabulated Mie at x = 1, 30, 160 and
//! Henyey–Greenstein at g = 0, 0.5, 0.95. Fixed seeds: deterministic.
//!
//! Significance: 1 % for the whole family of 6 tests, Šidák-corrected,
//! α = 1 − 0.99^{1/6} ≈ 1.67e-3 per test. Each test draws 2·10⁶ samples
//! into 60 θ bins (edges π(j/60)², resolving the forward peak) × 8 φ bins.
//! The medium's samplers return cos θ only; the azimuth is drawn here
//! uniformly (the transport's own azimuths are tested in
//! `crates/trace/tests/samplers_chi2.rs`). Seeds shift with
//! `STOKES_TEST_SEED_OFFSET` (`make test-seeds`).

use medium::complex::C64;
use medium::mie::mie;
use medium::phase::{PhaseFunction, TabulatedPhase};
use testkit::{chi2_direction_test, forward_biased_edges, SplitMix64};

const N_TESTS: f64 = 6.0;
const SAMPLES: usize = 2_000_000;

fn alpha() -> f64 {
    1.0 - 0.99f64.powf(1.0 / N_TESTS)
}

/// A unit vector about +z from cos θ and a uniform azimuth.
fn direction(mu: f64, rng: &mut SplitMix64) -> [f64; 3] {
    let phi = 2.0 * std::f64::consts::PI * rng.next_f64();
    let s = (1.0 - mu * mu).max(0.0).sqrt();
    [s * phi.cos(), s * phi.sin(), mu]
}

fn check(phase: &PhaseFunction, seed: u64, what: &str) {
    let edges = forward_biased_edges(60);
    let mut rng = SplitMix64(testkit::seed(seed));
    let out = chi2_direction_test(
        || {
            let mu = phase.sample_cos_theta(rng.next_f64());
            direction(mu, &mut rng)
        },
        [0.0, 0.0, 1.0],
        |mu| phase.pdf(mu),
        &edges,
        8,
        SAMPLES,
    );
    eprintln!(
        "{what}: chi2 = {:.1}, dof = {}, p = {:.4}, pooled cells = {}",
        out.statistic, out.dof, out.p_value, out.pooled_cells
    );
    assert!(
        out.p_value >= alpha(),
        "{what}: rejected, {out:?} (alpha {:.2e})",
        alpha()
    );
}

fn mie_table(x: f64) -> PhaseFunction {
    // m = 2.0/1.5 with weak absorption, as the reference phosphor.
    let c = mie(x, C64::new(2.0 / 1.5, 1e-4)).unwrap();
    PhaseFunction::Tabulated(TabulatedPhase::adaptive(|mu| c.intensity(mu), x).unwrap())
}

#[test]
fn chi2_tabulated_mie_x1() {
    check(&mie_table(1.0), 11, "Mie x = 1");
}

#[test]
fn chi2_tabulated_mie_x30() {
    check(&mie_table(30.0), 12, "Mie x = 30");
}

#[test]
fn chi2_tabulated_mie_x160() {
    check(&mie_table(160.0), 13, "Mie x = 160");
}

#[test]
fn chi2_hg_g0() {
    check(&PhaseFunction::HenyeyGreenstein { g: 0.0 }, 21, "HG g = 0");
}

#[test]
fn chi2_hg_g05() {
    check(
        &PhaseFunction::HenyeyGreenstein { g: 0.5 },
        22,
        "HG g = 0.5",
    );
}

#[test]
fn chi2_hg_g095() {
    check(
        &PhaseFunction::HenyeyGreenstein { g: 0.95 },
        23,
        "HG g = 0.95",
    );
}

/// The test can fail: a sampler with a wrong density (HG sampled at g = 0.9
/// against the pdf of g = 0.95) is rejected.
#[test]
fn chi2_rejects_a_wrong_sampler() {
    let wrong = PhaseFunction::HenyeyGreenstein { g: 0.9 };
    let claimed = PhaseFunction::HenyeyGreenstein { g: 0.95 };
    let mut rng = SplitMix64(5);
    let out = chi2_direction_test(
        || {
            let mu = wrong.sample_cos_theta(rng.next_f64());
            direction(mu, &mut rng)
        },
        [0.0, 0.0, 1.0],
        |mu| claimed.pdf(mu),
        &forward_biased_edges(60),
        8,
        200_000,
    );
    assert!(out.p_value < 1e-6, "{out:?}");
}
