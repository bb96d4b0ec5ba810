//! The search behind `stokes optimize` on synthetic objectives with a known
//! minimum: a parabola d(x) = 0.1 + 20 (x − x*)² plus independent Gaussian
//! noise of known σ = 2e-3 at every evaluation (the worst case: no common
//! random numbers), x* drawn anew for each of 200 searches over [0, 0.2].
//! What is checked is what a user relies on:
//! - the final bracket holds x*, or x*'s true value is within 3σ of the
//!   nearer end's (indistinguishable): in ≥ 196 of 200 searches;
//! - the parabola is reported in ≥ 150 of them;
//! - the reported uncertainty of x_opt is honest: x_opt lies within 2
//!   bootstrap standard deviations of x* in ≥ 85 % of the searches that
//!   report it (95 % for a calibrated error; measured 91 %; with ~200
//!   searches the binomial σ of the share is ~2 %).
//!
//! Measured with seed 2024 (`cargo test -p analyze --test search_synthetic
//! -- --nocapture --include-ignored`): bracket 199/200, parabola 196/200,
//! within 2 bootstrap sd 91 %, but within 2 *delta-method* standard errors
//! (`x_opt_stderr`, what `optimum.json` reports first) only 72 %: that
//! error is too small by ~1.5× under independent noise (the five points
//! nearest the noisy best are a selected sample). The ignored test below
//! states the calibrated requirement, for the owner of `fit.rs`.
//! Seeds shift with `STOKES_TEST_SEED_OFFSET`.

use analyze::search::{golden_section, SearchOptions, SearchResult, StopReason};
use testkit::SplitMix64;

const SIGMA: f64 = 2e-3;

fn normal(r: &mut SplitMix64) -> f64 {
    (-2.0 * (1.0 - r.next_f64()).ln()).sqrt() * (std::f64::consts::TAU * r.next_f64()).cos()
}

fn truth(x: f64, x_true: f64) -> f64 {
    0.1 + 20.0 * (x - x_true).powi(2)
}

/// 200 searches: (x*, result) each.
fn searches() -> Vec<(f64, SearchResult)> {
    let mut rng = SplitMix64(testkit::seed(2024));
    (0..200)
        .map(|_| {
            let x_true = 0.05 + 0.1 * rng.next_f64();
            let opts = SearchOptions {
                lo: 0.0,
                hi: 0.2,
                tol: 0.002,
                max_evals: 30,
                noise_k: 2.0,
            };
            let r = golden_section(opts, |x| {
                Ok::<_, ()>((truth(x, x_true) + SIGMA * normal(&mut rng), SIGMA))
            })
            .unwrap();
            (x_true, r)
        })
        .collect()
}

#[test]
fn golden_section_brackets_a_known_minimum_and_its_bootstrap_error_is_calibrated() {
    let runs = searches();
    let (mut bracketed, mut with_fit, mut covered) = (0, 0, 0);
    for (x_true, r) in &runs {
        let x_true = *x_true;
        assert!(r.bracket_lo <= r.x && r.x <= r.bracket_hi);
        assert!(
            matches!(r.stop, StopReason::Tolerance | StopReason::NoiseFloor),
            "{:?}",
            r.stop
        );
        let inside = r.bracket_lo <= x_true && x_true <= r.bracket_hi;
        let near_end = [r.bracket_lo, r.bracket_hi]
            .iter()
            .any(|&e| truth(e, x_true) - truth(x_true, x_true) < 3.0 * SIGMA);
        bracketed += usize::from(inside || near_end);
        if let Some(p) = &r.parabola {
            with_fit += 1;
            covered += usize::from((p.x_opt - x_true).abs() < 2.0 * p.x_opt_bootstrap_sd);
        }
    }
    eprintln!(
        "{} searches: bracket holds x* in {bracketed}; parabola in {with_fit}, within 2 bootstrap sd in {covered}",
        runs.len()
    );
    assert!(
        bracketed >= 196,
        "the bracket missed x* in {} of 200",
        200 - bracketed
    );
    assert!(
        with_fit >= 150,
        "the parabola was reported in only {with_fit} of 200"
    );
    assert!(
        covered as f64 >= 0.85 * with_fit as f64,
        "x_opt within 2 bootstrap sd of x* in only {covered} of {with_fit}"
    );
}

/// Known issue (see the module docs): the delta-method `x_opt_stderr` is
/// too small under independent noise; a calibrated error would put x_opt
/// within 2 of them of x* in ≥ 88 % of searches (95 % expected). Fails
/// today (72 %).
#[test]
#[ignore = "known issue: x_opt_stderr under-covers (72 % at 2σ); for the owner of analyze::fit"]
fn delta_method_error_of_x_opt_is_calibrated() {
    let runs = searches();
    let fits: Vec<f64> = runs
        .iter()
        .filter_map(|(x, r)| {
            r.parabola
                .as_ref()
                .map(|p| (p.x_opt - x).abs() / p.x_opt_stderr)
        })
        .collect();
    let covered = fits.iter().filter(|&&z| z < 2.0).count();
    eprintln!("within 2 x_opt_stderr: {covered} of {}", fits.len());
    assert!(
        covered as f64 >= 0.88 * fits.len() as f64,
        "{covered} of {}",
        fits.len()
    );
}
