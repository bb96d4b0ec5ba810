//! The search behind `stokes optimize` on synthetic objectives with a known
//! minimum: a parabola d(x) = 0.1 + 20 (x − x*)² plus independent Gaussian
//! noise of known σ = 2e-3 at every evaluation (the worst case: no common
//! random numbers), x* drawn anew for each of 200 searches over [0, 0.2].
//! What is checked is what a user relies on: the final bracket holds x*, or
//! x*'s true value is within 3σ of the nearer end's (indistinguishable), in
//! ≥ 196 of 200 searches (measured 199/200 with seed 2024), and the search
//! stops by its tolerance or its noise floor, never by the evaluation cap.
//! The answer `stokes optimize` reports is not the bracket but the minimum
//! of d of quadratic fits of R, G, B through every evaluation
//! (`analyze::fit`, with its own synthetic tests).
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
                min_evals: 0,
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
fn golden_section_brackets_a_known_minimum() {
    let runs = searches();
    let mut bracketed = 0;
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
    }
    eprintln!("{} searches: bracket holds x* in {bracketed}", runs.len());
    assert!(
        bracketed >= 196,
        "the bracket missed x* in {} of 200",
        200 - bracketed
    );
}
