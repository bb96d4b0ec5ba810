//! Two equations in two unknowns for a noisy Monte Carlo model: Newton's
//! method with a finite-difference start and Broyden's rank-one updates
//! (Broyden 1965; Press et al., *Numerical Recipes*, 3rd ed., §9.7) — what
//! `stokes optimize` uses to put a package at a target chromaticity with
//! two concentrations.
//!
//! F(p) = (F₁, F₂) with standard errors; every evaluation is meant to use
//! **common random numbers** (the same seed), so F is a smooth function of
//! p and its finite differences measure the slope, not the noise.
//!
//! 1. F at the start p₀ and at p₀ + h₁e₁, p₀ + h₂e₂: the Jacobian J by
//!    forward differences (3 evaluations).
//! 2. Newton step Δp = −J⁻¹ F(p_k) from the best point so far, each
//!    coordinate clamped to its bounds (projected Newton); F(p_k + Δp);
//!    Broyden update
//!    J ← J + (ΔF − J Δp) Δpᵀ / (Δpᵀ Δp), only from steps at least
//!    [`MIN_UPDATE_REACH`] of the first differences long (a shorter step's
//!    ΔF is mostly noise, and learning the slope from it sends the next
//!    step astray).
//! 3. Stop when |F_i| ≤ tol_i for both i (`Converged`), when the step is
//!    within the noise (|F_i| ≤ noise_k σ_i for both, `NoiseFloor`), or
//!    after `max_evals`.
//!
//! The answer is the best evaluation (smallest Σ (F_i / tol_i)²), with the
//! covariance of the root from the noise of F there by the delta method,
//! Cov p = J⁻¹ diag(σ²) J⁻ᵀ, and the one-step Newton estimate of the root
//! from it, p − J⁻¹ F.

use serde::Serialize;

/// Broyden updates only from steps at least this long in units of the
/// first differences' steps.
pub const MIN_UPDATE_REACH: f64 = 0.5;

/// The setup of [`solve`]: start, first steps, bounds and stopping rules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Root2Options {
    /// The starting parameters p₀.
    pub start: [f64; 2],
    /// Finite-difference steps of the first Jacobian.
    pub step: [f64; 2],
    /// Lower bounds of the parameters (steps are shortened to stay inside).
    pub lo: [f64; 2],
    /// Upper bounds of the parameters.
    pub hi: [f64; 2],
    /// Stop when |F_i| ≤ tol_i for both.
    pub tol: [f64; 2],
    /// Stop when |F_i| ≤ noise_k σ_i for both.
    pub noise_k: f64,
    /// Most evaluations of F before stopping (`MaxEvaluations`).
    pub max_evals: usize,
}

/// One evaluation of F: the parameters, F there and its standard errors.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Root2Evaluation {
    /// The parameters p.
    pub p: [f64; 2],
    /// F(p).
    pub f: [f64; 2],
    /// Standard errors σ of F(p).
    pub f_stderr: [f64; 2],
}

/// Why the solver stopped.
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Root2Stop {
    /// |F_i| ≤ tol_i for both.
    Converged,
    /// |F_i| ≤ noise_k σ_i for both: the step is within the noise.
    NoiseFloor,
    /// `max_evals` evaluations were used.
    MaxEvaluations,
    /// No step is possible: the Jacobian is singular (the two parameters
    /// move F the same way), or the Newton step leaves the bounds in the
    /// only direction it could move (the root lies outside the ranges).
    Singular,
}

/// The solver's answer: the best evaluation, its uncertainty, and the history.
#[derive(Debug, Clone, Serialize)]
pub struct Root2Result {
    /// The best evaluation's parameters.
    pub p: [f64; 2],
    /// Their standard errors from the noise of F there (delta method).
    pub p_stderr: [f64; 2],
    /// Correlation of the two errors.
    pub p_correlation: f64,
    /// One Newton step from the best evaluation: p − J⁻¹ F(p).
    pub p_newton: [f64; 2],
    /// Index of the best evaluation.
    pub best: usize,
    /// The last Jacobian, row i = ∂F_i/∂p.
    pub jacobian: [[f64; 2]; 2],
    /// Every evaluation, in the order made.
    pub evaluations: Vec<Root2Evaluation>,
    /// Why it stopped.
    pub stop: Root2Stop,
}

fn inverse(j: &[[f64; 2]; 2]) -> Option<[[f64; 2]; 2]> {
    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
    let scale = j.iter().flatten().map(|v| v.abs()).fold(0.0, f64::max);
    if !(det.is_finite() && det.abs() > 1e-12 * scale * scale) {
        return None;
    }
    Some([
        [j[1][1] / det, -j[0][1] / det],
        [-j[1][0] / det, j[0][0] / det],
    ])
}

fn mul(a: &[[f64; 2]; 2], v: [f64; 2]) -> [f64; 2] {
    [
        a[0][0] * v[0] + a[0][1] * v[1],
        a[1][0] * v[0] + a[1][1] * v[1],
    ]
}

/// Solves F(p) = 0 (see the module doc); `eval` returns (F, σ_F).
pub fn solve<E>(
    opts: Root2Options,
    mut eval: impl FnMut([f64; 2]) -> Result<([f64; 2], [f64; 2]), E>,
) -> Result<Root2Result, E> {
    let mut evals: Vec<Root2Evaluation> = Vec::new();
    let mut run = |p: [f64; 2], evals: &mut Vec<Root2Evaluation>| -> Result<[f64; 2], E> {
        let (f, f_stderr) = eval(p)?;
        evals.push(Root2Evaluation { p, f, f_stderr });
        Ok(f)
    };
    let score =
        |e: &Root2Evaluation| (e.f[0] / opts.tol[0]).powi(2) + (e.f[1] / opts.tol[1]).powi(2);
    let done = |e: &Root2Evaluation| -> Option<Root2Stop> {
        if e.f[0].abs() <= opts.tol[0] && e.f[1].abs() <= opts.tol[1] {
            Some(Root2Stop::Converged)
        } else if e.f[0].abs() <= opts.noise_k * e.f_stderr[0]
            && e.f[1].abs() <= opts.noise_k * e.f_stderr[1]
        {
            Some(Root2Stop::NoiseFloor)
        } else {
            None
        }
    };
    let clamp = |p: [f64; 2]| {
        [
            p[0].clamp(opts.lo[0], opts.hi[0]),
            p[1].clamp(opts.lo[1], opts.hi[1]),
        ]
    };

    let p0 = clamp(opts.start);
    let f0 = run(p0, &mut evals)?;
    let mut stop = done(&evals[0]);
    let mut jac = [[0.0; 2]; 2];
    if stop.is_none() {
        for i in 0..2 {
            let mut p = p0;
            // Step inward when the start is at the upper bound.
            p[i] = if p0[i] + opts.step[i] <= opts.hi[i] {
                p0[i] + opts.step[i]
            } else {
                p0[i] - opts.step[i]
            };
            let f = run(p, &mut evals)?;
            for r in 0..2 {
                jac[r][i] = (f[r] - f0[r]) / (p[i] - p0[i]);
            }
        }
        stop = evals[1..].iter().find_map(done);
    }
    while stop.is_none() {
        if evals.len() >= opts.max_evals {
            stop = Some(Root2Stop::MaxEvaluations);
            break;
        }
        let best = evals
            .iter()
            .min_by(|a, b| score(a).total_cmp(&score(b)))
            .copied()
            .expect("evaluated");
        let Some(inv) = inverse(&jac) else {
            stop = Some(Root2Stop::Singular);
            break;
        };
        let d = mul(&inv, best.f);
        let step = [-d[0], -d[1]];
        // Projected Newton: a coordinate that would leave its range stops
        // at the bound, the other still moves.
        let p = clamp([best.p[0] + step[0], best.p[1] + step[1]]);
        let dp = [p[0] - best.p[0], p[1] - best.p[1]];
        let dp2 = dp[0] * dp[0] + dp[1] * dp[1];
        if !(dp2 > 0.0) {
            stop = Some(Root2Stop::Singular);
            break;
        }
        let f = run(p, &mut evals)?;
        // A step much shorter than the first differences measures mostly
        // noise: keep the Jacobian (a chord step) rather than learn it.
        let reach = (dp[0] / opts.step[0]).hypot(dp[1] / opts.step[1]);
        if reach >= MIN_UPDATE_REACH {
            let jdp = mul(&jac, dp);
            for r in 0..2 {
                let resid = f[r] - best.f[r] - jdp[r];
                for c in 0..2 {
                    jac[r][c] += resid * dp[c] / dp2;
                }
            }
        }
        stop = done(evals.last().expect("evaluated"));
    }
    let best = (0..evals.len())
        .min_by(|&a, &b| score(&evals[a]).total_cmp(&score(&evals[b])))
        .expect("evaluated");
    let e = evals[best];
    let (p_stderr, p_correlation, p_newton) = match inverse(&jac) {
        Some(inv) => {
            // Cov = J⁻¹ diag(σ²) J⁻ᵀ
            let s2 = [e.f_stderr[0].powi(2), e.f_stderr[1].powi(2)];
            let cov =
                |a: usize, b: usize| inv[a][0] * inv[b][0] * s2[0] + inv[a][1] * inv[b][1] * s2[1];
            let (v0, v1, c01) = (cov(0, 0), cov(1, 1), cov(0, 1));
            let d = mul(&inv, e.f);
            (
                [v0.sqrt(), v1.sqrt()],
                c01 / (v0 * v1).sqrt(),
                [e.p[0] - d[0], e.p[1] - d[1]],
            )
        }
        None => ([f64::NAN; 2], f64::NAN, e.p),
    };
    Ok(Root2Result {
        p: e.p,
        p_stderr,
        p_correlation,
        p_newton,
        best,
        jacobian: jac,
        evaluations: evals,
        stop: stop.expect("set when the loop ends"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts() -> Root2Options {
        Root2Options {
            start: [0.1, 0.02],
            step: [0.01, 0.005],
            lo: [0.0, 0.0],
            hi: [0.3, 0.1],
            tol: [1e-5, 1e-5],
            noise_k: 0.0,
            max_evals: 30,
        }
    }

    /// A smooth nonlinear map with a known root converges in a few steps,
    /// and the delta-method error matches J⁻¹ σ for a linear map.
    #[test]
    fn finds_a_known_root_of_a_smooth_map() {
        let root = [0.17, 0.031];
        let f = |p: [f64; 2]| {
            let (a, b) = (p[0] - root[0], p[1] - root[1]);
            [
                0.8 * a - 0.3 * b + 2.0 * a * a,
                0.2 * a + 1.1 * b + 3.0 * a * b,
            ]
        };
        let r = solve::<()>(opts(), |p| Ok((f(p), [1e-6, 1e-6]))).unwrap();
        assert_eq!(r.stop, Root2Stop::Converged);
        assert!(r.evaluations.len() <= 12, "{}", r.evaluations.len());
        assert!(
            (r.p[0] - root[0]).abs() < 1e-4 && (r.p[1] - root[1]).abs() < 1e-4,
            "{:?}",
            r.p
        );
        // linear map: exact Newton from the difference Jacobian
        let lin = |p: [f64; 2]| [p[0] - 0.2 + 0.5 * (p[1] - 0.05), 2.0 * (p[1] - 0.05)];
        let r = solve::<()>(opts(), |p| Ok((lin(p), [1e-3, 2e-3]))).unwrap();
        assert_eq!(r.evaluations.len(), 4);
        // J = [[1, .5], [0, 2]], J⁻¹ = [[1, -.25], [0, .5]]: σ_p1 = 1e-3 · 0.5 · 2 = 1e-3
        assert!((r.p_stderr[1] - 1e-3).abs() < 1e-9, "{:?}", r.p_stderr);
        let s0 = (1e-6f64 + (0.25f64 * 2e-3).powi(2)).sqrt();
        assert!((r.p_stderr[0] - s0).abs() < 1e-9, "{:?}", r.p_stderr);
    }

    #[test]
    fn stops_at_the_noise_and_at_max_evals_and_stays_in_bounds() {
        let f = |p: [f64; 2]| [p[0] - 0.25, p[1] - 0.08];
        let mut o = opts();
        o.noise_k = 2.0;
        let r = solve::<()>(o, |p| Ok((f(p), [0.1, 0.1]))).unwrap();
        assert_eq!(r.stop, Root2Stop::NoiseFloor);
        assert_eq!(r.evaluations.len(), 1);
        // a root outside the bounds: every evaluation inside them
        let g = |p: [f64; 2]| [p[0] - 0.5, p[1] - 0.05];
        let mut o = opts();
        o.max_evals = 8;
        let r = solve::<()>(o, |p| Ok((g(p), [1e-6, 1e-6]))).unwrap();
        assert!(r
            .evaluations
            .iter()
            .all(|e| e.p[0] <= 0.3 && e.p[0] >= 0.0 && e.p[1] <= 0.1 && e.p[1] >= 0.0));
        assert!(matches!(
            r.stop,
            Root2Stop::MaxEvaluations | Root2Stop::Singular
        ));
    }
}
