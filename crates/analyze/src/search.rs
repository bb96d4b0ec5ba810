//! One-dimensional minimisation of a noisy Monte Carlo objective: golden-
//! section search (Kiefer 1953; Press et al., *Numerical Recipes*, 3rd ed.,
//! §10.2) that knows when the noise stops it.
//!
//! The objective returns a value and its standard error. Each evaluation is
//! meant to use **common random numbers** (the same seed every time), so the
//! noise is a smooth function of x and comparisons between nearby points are
//! much less noisy than the individual standard errors suggest.
//!
//! Stopping, whichever comes first:
//! - `Tolerance`: the bracket [a, b] is narrower than `tol`;
//! - `NoiseFloor` (not before `min_evals` evaluations, so that the fit of
//!   the answer has points to spare): the bracket is flat within the noise — the evaluated
//!   bracket end(s) lie less than `noise_k · √(σ_end² + σ_in²)` above the
//!   better interior point, so the curve no longer rises measurably across
//!   the bracket and narrowing further would follow noise; the bracket is
//!   what we know (conservative under common random numbers, where
//!   differences are less noisy than σ). (Comparing the two interior values
//!   with each other would not do: they are nearly equal whenever they
//!   straddle the minimum, noise or not.)
//! - `MaxEvaluations`.
//!
//! The search's own answer is the final bracket; the caller refines it from
//! the evaluations (`stokes optimize` fits the smooth quantities the
//! objective is made of, [`crate::fit::fit_channels_minimum`]).

use serde::Serialize;

/// The inverse golden ratio, (√5 − 1)/2.
const INV_PHI: f64 = 0.618_033_988_749_894_8;

/// Bracket and stopping rules of [`golden_section`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchOptions {
    /// Lower end of the initial bracket.
    pub lo: f64,
    /// Upper end of the initial bracket; > `lo`.
    pub hi: f64,
    /// Stop when the bracket is narrower than this.
    pub tol: f64,
    /// Stop after this many evaluations.
    pub max_evals: usize,
    /// The noise floor does not stop the search before this many evaluations.
    pub min_evals: usize,
    /// Significance (in standard errors) a comparison needs to go on.
    pub noise_k: f64,
}

/// One evaluation of the objective.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Evaluation {
    /// Where the objective was evaluated.
    pub x: f64,
    /// The objective's value.
    pub value: f64,
    /// Its standard error.
    pub stderr: f64,
    /// Bracket after this evaluation.
    pub bracket_lo: f64,
    /// Upper end of that bracket.
    pub bracket_hi: f64,
}

/// Why the search stopped (module docs).
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The bracket is narrower than `tol`.
    Tolerance,
    /// The bracket is flat within the noise.
    NoiseFloor,
    /// `max_evals` evaluations were made.
    MaxEvaluations,
}

/// The outcome of [`golden_section`].
#[derive(Debug, Clone, Serialize)]
pub struct SearchResult {
    /// Midpoint of the final bracket.
    pub x: f64,
    /// Half the final bracket width.
    pub x_halfwidth: f64,
    /// Lower end of the final bracket.
    pub bracket_lo: f64,
    /// Upper end of the final bracket.
    pub bracket_hi: f64,
    /// The evaluated point with the smallest value.
    pub best_x: f64,
    /// Its value.
    pub best_value: f64,
    /// Its standard error.
    pub best_stderr: f64,
    /// Why the search stopped.
    pub stop: StopReason,
    /// Every evaluation, in order.
    pub evaluations: Vec<Evaluation>,
}

/// Golden-section search (module docs). `f(x)` returns (value, stderr).
pub fn golden_section<E>(
    opts: SearchOptions,
    mut f: impl FnMut(f64) -> Result<(f64, f64), E>,
) -> Result<SearchResult, E> {
    let (mut a, mut b) = (opts.lo.min(opts.hi), opts.lo.max(opts.hi));
    let mut evals: Vec<Evaluation> = Vec::new();
    let mut eval =
        |x: f64, lo: f64, hi: f64, evals: &mut Vec<Evaluation>| -> Result<(f64, f64), E> {
            let (v, s) = f(x)?;
            evals.push(Evaluation {
                x,
                value: v,
                stderr: s,
                bracket_lo: lo,
                bracket_hi: hi,
            });
            Ok((v, s))
        };
    let mut c = b - INV_PHI * (b - a);
    let mut d = a + INV_PHI * (b - a);
    let mut fc = eval(c, a, b, &mut evals)?;
    let mut fd = eval(d, a, b, &mut evals)?;
    // Values at the bracket ends, once they are evaluated points.
    let (mut fa, mut fb): (Option<(f64, f64)>, Option<(f64, f64)>) = (None, None);
    let stop = loop {
        if b - a <= opts.tol {
            break StopReason::Tolerance;
        }
        let inner = if fc.0 < fd.0 { fc } else { fd };
        let flat = |end: Option<(f64, f64)>| {
            end.map(|e| {
                let noise = (e.1 * e.1 + inner.1 * inner.1).sqrt();
                noise.is_finite() && e.0 - inner.0 < opts.noise_k * noise
            })
        };
        let ends = [flat(fa), flat(fb)];
        if evals.len() >= opts.min_evals
            && ends.iter().any(Option::is_some)
            && ends.iter().flatten().all(|&f| f)
        {
            break StopReason::NoiseFloor;
        }
        if evals.len() >= opts.max_evals {
            break StopReason::MaxEvaluations;
        }
        if fc.0 < fd.0 {
            b = d;
            fb = Some(fd);
            d = c;
            fd = fc;
            c = b - INV_PHI * (b - a);
            fc = eval(c, a, b, &mut evals)?;
        } else {
            a = c;
            fa = Some(fc);
            c = d;
            fc = fd;
            d = a + INV_PHI * (b - a);
            fd = eval(d, a, b, &mut evals)?;
        }
    };
    let best = *evals
        .iter()
        .min_by(|p, q| p.value.total_cmp(&q.value))
        .expect("two evaluations");
    Ok(SearchResult {
        x: 0.5 * (a + b),
        x_halfwidth: 0.5 * (b - a),
        bracket_lo: a,
        bracket_hi: b,
        best_x: best.x,
        best_value: best.value,
        best_stderr: best.stderr,
        stop,
        evaluations: evals,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A parabola with common-random-number noise: the noise is a fixed
    /// smooth function of x (what the same seed gives), of amplitude σ.
    fn noisy(x: f64, sigma: f64) -> (f64, f64) {
        let truth = 0.123;
        (
            0.05 + 30.0 * (x - truth).powi(2) + sigma * (37.0 * x + 0.4).sin(),
            sigma,
        )
    }

    #[test]
    fn finds_the_minimum_of_a_noisy_parabola_within_tolerance() {
        let opts = SearchOptions {
            lo: 0.0,
            hi: 0.2,
            tol: 0.004,
            max_evals: 40,
            min_evals: 0,
            noise_k: 1.0,
        };
        let r = golden_section(opts, |x| Ok::<_, ()>(noisy(x, 1e-5))).unwrap();
        assert_eq!(r.stop, StopReason::Tolerance, "{r:?}");
        assert!(r.bracket_hi - r.bracket_lo <= 0.004);
        assert!((r.x - 0.123).abs() <= 0.004, "{r:?}");
        assert!(r.evaluations.len() < 15);
    }

    #[test]
    fn stops_at_the_noise_floor_with_the_minimum_in_its_bracket() {
        let opts = SearchOptions {
            lo: 0.0,
            hi: 0.2,
            tol: 1e-6,
            max_evals: 60,
            min_evals: 0,
            noise_k: 1.0,
        };
        let r = golden_section(opts, |x| Ok::<_, ()>(noisy(x, 2e-3))).unwrap();
        assert_eq!(r.stop, StopReason::NoiseFloor, "{r:?}");
        // The bracket contains the minimum up to the noise: 30 Δx² ~ σ.
        let slack = (2e-3f64 / 30.0).sqrt();
        assert!(
            r.bracket_lo - slack <= 0.123 && 0.123 <= r.bracket_hi + slack,
            "{r:?}"
        );
        assert!(r.x_halfwidth > 1e-4);
    }

    #[test]
    fn errors_propagate() {
        let opts = SearchOptions {
            lo: 0.0,
            hi: 1.0,
            tol: 0.1,
            max_evals: 10,
            min_evals: 0,
            noise_k: 1.0,
        };
        assert_eq!(
            golden_section(opts, |_| Err::<(f64, f64), _>("boom")).unwrap_err(),
            "boom"
        );
    }

    /// A flat objective (noise far above the curvature) stops at the noise
    /// floor, but not before `min_evals` evaluations.
    #[test]
    fn the_noise_floor_waits_for_min_evals() {
        let opts = SearchOptions {
            lo: 0.0,
            hi: 0.2,
            tol: 1e-6,
            max_evals: 60,
            min_evals: 0,
            noise_k: 1.0,
        };
        let flat = |x: f64| Ok::<_, ()>(noisy(x, 0.5));
        let r = golden_section(opts, flat).unwrap();
        assert_eq!(r.stop, StopReason::NoiseFloor);
        assert!(r.evaluations.len() < 5, "{}", r.evaluations.len());
        let r = golden_section(
            SearchOptions {
                min_evals: 5,
                ..opts
            },
            flat,
        )
        .unwrap();
        assert_eq!(r.stop, StopReason::NoiseFloor);
        assert_eq!(r.evaluations.len(), 5);
    }
}
