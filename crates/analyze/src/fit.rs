//! The optimum of a noisy curve sampled on a grid (d against concentration):
//! a weighted least-squares parabola through the points around the smallest
//! one, its vertex, and the vertex's uncertainty.
//!
//! Model y = a + b x + c x² fitted with weights 1/σᵢ² to the lowest point
//! and its `half_window` neighbours on each side (at least 3 points; the
//! window is shifted inward at the ends of the grid). x* = −b/(2c).
//! Uncertainty two ways:
//! - delta method on the parameter covariance (XᵀWX)⁻¹:
//!   Var x* = ∇ᵀ Cov ∇, ∇ = (0, −1/(2c), b/(2c²));
//! - parametric bootstrap: yᵢ* = yᵢ + σᵢ zᵢ (z standard normal, fixed seed),
//!   refit, the standard deviation and the 16th/84th percentiles of x*.
//!
//! The bootstrap is the one to trust when c is poorly determined (its
//! distribution is then skewed); the delta method is exact in the limit of
//! small σ. When σᵢ are missing or zero the fit is unweighted and σ is
//! estimated from the residuals (needs ≥ 4 points); σᵢ below 10⁻³ of the
//! window's largest are raised to that floor.

use serde::Serialize;

use crate::AnalyzeError;

/// One sampled point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub sigma: f64,
}

/// The fitted optimum.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Optimum {
    /// Vertex of the fitted parabola.
    pub x_opt: f64,
    /// Its standard error by the delta method.
    pub x_opt_stderr: f64,
    /// Bootstrap standard deviation and 16th / 84th percentiles of x*.
    pub x_opt_bootstrap_sd: f64,
    pub x_opt_p16: f64,
    pub x_opt_p84: f64,
    /// The fitted minimum value y(x*) and its standard error.
    pub y_opt: f64,
    pub y_opt_stderr: f64,
    /// Coefficients a, b, c of y = a + b x + c x².
    pub coefficients: [f64; 3],
    /// The points used (x values).
    pub fit_x: Vec<f64>,
    /// χ² of the fit and its degrees of freedom.
    pub chi2: f64,
    pub dof: usize,
    /// The best sampled point.
    pub best_grid_x: f64,
    pub best_grid_y: f64,
    /// False when the vertex lies outside the fitted points' range (the
    /// minimum is at or beyond the end of the sweep).
    pub inside: bool,
    pub bootstrap_samples: usize,
    pub bootstrap_seed: u64,
}

/// Weighted least squares y = a + b x + c x²; returns (coefficients,
/// covariance, χ²). Solved in the scaled variable t = (x − x̄)/s with
/// weights relative to the largest, then transformed back, so the normal
/// equations stay well conditioned whatever the units of x and σ.
fn wls_parabola(pts: &[Point], weights: &[f64]) -> Option<([f64; 3], [[f64; 3]; 3], f64)> {
    let n = pts.len() as f64;
    let xm = pts.iter().map(|p| p.x).sum::<f64>() / n;
    let sx = pts.iter().map(|p| (p.x - xm).abs()).fold(0.0, f64::max);
    let wmax = weights.iter().cloned().fold(0.0, f64::max);
    if !(sx > 0.0 && wmax > 0.0) {
        return None;
    }
    let mut m = [[0.0; 3]; 3];
    let mut v = [0.0; 3];
    for (p, &w) in pts.iter().zip(weights) {
        let t = (p.x - xm) / sx;
        let w = w / wmax;
        let f = [1.0, t, t * t];
        for i in 0..3 {
            v[i] += w * f[i] * p.y;
            for j in 0..3 {
                m[i][j] += w * f[i] * f[j];
            }
        }
    }
    let inv = invert3(m)?;
    let mut q = [0.0; 3];
    for i in 0..3 {
        q[i] = (0..3).map(|j| inv[i][j] * v[j]).sum();
    }
    // Covariance of q with the true weights: (XᵀWX)⁻¹ = inv / wmax.
    // y = q0 + q1 t + q2 t², t = (x − xm)/sx  →  a, b, c = J q.
    let j = [
        [1.0, -xm / sx, xm * xm / (sx * sx)],
        [0.0, 1.0 / sx, -2.0 * xm / (sx * sx)],
        [0.0, 0.0, 1.0 / (sx * sx)],
    ];
    let mut c = [0.0; 3];
    let mut cov = [[0.0; 3]; 3];
    for a in 0..3 {
        c[a] = (0..3).map(|k| j[a][k] * q[k]).sum();
        for b in 0..3 {
            cov[a][b] = (0..3).map(|k| (0..3).map(|l| j[a][k] * inv[k][l] * j[b][l]).sum::<f64>()).sum::<f64>() / wmax;
        }
    }
    let chi2 = pts.iter().zip(weights).map(|(p, &w)| w * (p.y - c[0] - c[1] * p.x - c[2] * p.x * p.x).powi(2)).sum();
    Some((c, cov, chi2))
}

fn invert3(m: [[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    let scale = m.iter().flatten().fold(0.0f64, |a, &b| a.max(b.abs()));
    if !(det.abs() > 1e-12 * scale.powi(3)) {
        return None;
    }
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let (a1, a2) = ((j + 1) % 3, (j + 2) % 3);
            let (b1, b2) = ((i + 1) % 3, (i + 2) % 3);
            r[i][j] = (m[a1][b1] * m[a2][b2] - m[a1][b2] * m[a2][b1]) / det;
        }
    }
    Some(r)
}

/// SplitMix64 + Box–Muller, for a reproducible bootstrap.
struct Normal(u64);

impl Normal {
    fn u(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn z(&mut self) -> f64 {
        let u1 = 1.0 - self.u();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * self.u()).cos()
    }
}

/// χ²/dof above which the fit is taken as a poor model of the points and its
/// covariance is scaled by χ²/dof. A correct parabola with 2 degrees of
/// freedom exceeds 4 with probability e⁻⁴ ≈ 2 %, so honest fits are left alone.
pub const BIRGE_THRESHOLD: f64 = 4.0;

/// Fits the optimum (module docs). `points` need not be sorted.
pub fn fit_minimum(
    points: &[Point],
    half_window: usize,
    bootstrap: usize,
    seed: u64,
) -> Result<Optimum, AnalyzeError> {
    let mut pts: Vec<Point> = points
        .iter()
        .copied()
        .filter(|p| p.x.is_finite() && p.y.is_finite())
        .collect();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x));
    if pts.len() < 3 {
        return Err(AnalyzeError::Insufficient(format!(
            "an optimum needs at least 3 runs with a finite d, got {}",
            pts.len()
        )));
    }
    let (imin, best) = pts
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.y.total_cmp(&b.1.y))
        .map(|(i, p)| (i, *p))
        .unwrap();
    let width = (2 * half_window.max(1) + 1).min(pts.len());
    let start = imin.saturating_sub(width / 2).min(pts.len() - width);
    let win = &pts[start..start + width];
    let weighted = win.iter().all(|p| p.sigma.is_finite() && p.sigma > 0.0);
    // σ floored at 10⁻³ of the window's largest: a (nearly) exact point —
    // the bare die has d_stderr ≈ 0 — must not make the others weightless.
    let sigma_floor = 1e-3 * win.iter().map(|p| p.sigma).fold(0.0, f64::max);
    let sigma_of = |p: &Point| p.sigma.max(sigma_floor);
    let weights: Vec<f64> = win.iter().map(|p| if weighted { 1.0 / sigma_of(p).powi(2) } else { 1.0 }).collect();
    let (c, mut cov, chi2) = wls_parabola(win, &weights).ok_or_else(|| {
        AnalyzeError::Insufficient(
            "the points around the minimum do not determine a parabola".into(),
        )
    })?;
    let dof = win.len() - 3;
    if !weighted {
        if dof == 0 {
            return Err(AnalyzeError::Insufficient("without standard errors the optimum fit needs at least 4 points around the minimum".into()));
        }
        let s2 = chi2 / dof as f64;
        cov.iter_mut().flatten().for_each(|v| *v *= s2);
    } else if dof > 0 && chi2 / dof as f64 > BIRGE_THRESHOLD {
        // The parabola does not describe the points within their errors (d has
        // a nearly V-shaped minimum, and a coarse grid sees it): inflate the
        // covariance by the Birge ratio χ²/dof, so the stated uncertainty
        // covers the model error too instead of quoting only the noise.
        let s2 = chi2 / dof as f64;
        cov.iter_mut().flatten().for_each(|v| *v *= s2);
    }
    if !(c[2] > 0.0) {
        return Err(AnalyzeError::Insufficient(format!(
            "the points around the smallest value (x = {}) curve downwards: no minimum to fit; sample more finely or widen the sweep",
            best.x
        )));
    }
    let x_opt = -c[1] / (2.0 * c[2]);
    let grad = [0.0, -1.0 / (2.0 * c[2]), c[1] / (2.0 * c[2] * c[2])];
    let var: f64 = (0..3)
        .map(|i| (0..3).map(|j| grad[i] * cov[i][j] * grad[j]).sum::<f64>())
        .sum();
    let y_opt = c[0] + c[1] * x_opt + c[2] * x_opt * x_opt;
    // ∂y*/∂(a, b, c) at the vertex = (1, x*, x*²) (the x* dependence vanishes there).
    let gy = [1.0, x_opt, x_opt * x_opt];
    let var_y: f64 = (0..3)
        .map(|i| (0..3).map(|j| gy[i] * cov[i][j] * gy[j]).sum::<f64>())
        .sum();

    let mut rng = Normal(seed);
    let mut xs = Vec::with_capacity(bootstrap);
    let sig: Vec<f64> = if weighted {
        win.iter().map(sigma_of).collect()
    } else {
        vec![(chi2 / dof as f64).sqrt(); win.len()]
    };
    for _ in 0..bootstrap {
        let sample: Vec<Point> = win
            .iter()
            .zip(&sig)
            .map(|(p, s)| Point {
                y: p.y + s * rng.z(),
                ..*p
            })
            .collect();
        if let Some((cb, _, _)) = wls_parabola(&sample, &weights) {
            if cb[2] > 0.0 {
                xs.push(-cb[1] / (2.0 * cb[2]));
            }
        }
    }
    xs.sort_by(f64::total_cmp);
    let (bsd, p16, p84) = if xs.len() >= 10 {
        // Robust SD: half the 16–84 % range would hide a skew; report both.
        let m = xs.iter().sum::<f64>() / xs.len() as f64;
        let sd = (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64).sqrt();
        let q = |f: f64| xs[((xs.len() - 1) as f64 * f).round() as usize];
        (sd, q(0.16), q(0.84))
    } else {
        (f64::NAN, f64::NAN, f64::NAN)
    };
    Ok(Optimum {
        x_opt,
        x_opt_stderr: var.sqrt(),
        x_opt_bootstrap_sd: bsd,
        x_opt_p16: p16,
        x_opt_p84: p84,
        y_opt,
        y_opt_stderr: var_y.max(0.0).sqrt(),
        coefficients: c,
        fit_x: win.iter().map(|p| p.x).collect(),
        chi2,
        dof,
        best_grid_x: best.x,
        best_grid_y: best.y,
        inside: x_opt >= win[0].x && x_opt <= win[win.len() - 1].x,
        bootstrap_samples: bootstrap,
        bootstrap_seed: seed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// d(f) = 0.05 + 40 (f − 0.118)² sampled at 0, 0.02 … 0.20 with noise of
    /// known σ: the fitted optimum lies within 3 of its own standard errors
    /// of 0.118, and over many noise draws the delta-method SE matches the
    /// spread of x*.
    #[test]
    fn recovers_a_known_minimum_with_honest_errors() {
        let truth = 0.118;
        let sigma = 0.004;
        let mut rng = Normal(99);
        let mut xs = Vec::new();
        let mut ses = Vec::new();
        for rep in 0..400 {
            let pts: Vec<Point> = (0..=10)
                .map(|i| {
                    let x = 0.02 * i as f64;
                    Point {
                        x,
                        y: 0.05 + 40.0 * (x - truth).powi(2) + sigma * rng.z(),
                        sigma,
                    }
                })
                .collect();
            let o = fit_minimum(&pts, 2, if rep == 0 { 500 } else { 0 }, 7).unwrap();
            if rep == 0 {
                assert!((o.x_opt - truth).abs() < 3.0 * o.x_opt_stderr, "{o:?}");
                assert!(o.inside && o.fit_x.len() == 5 && o.dof == 2);
                assert!(
                    (o.x_opt_bootstrap_sd / o.x_opt_stderr - 1.0).abs() < 0.3,
                    "{o:?}"
                );
                assert!(o.x_opt_p16 < o.x_opt && o.x_opt < o.x_opt_p84);
            }
            xs.push(o.x_opt);
            ses.push(o.x_opt_stderr);
        }
        let m = xs.iter().sum::<f64>() / xs.len() as f64;
        let sd = (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64).sqrt();
        let se = ses.iter().sum::<f64>() / ses.len() as f64;
        assert!((se / sd - 1.0).abs() < 0.15, "delta SE {se} vs spread {sd}");
        assert!((m - truth).abs() < 4.0 * sd / 20.0, "mean x* {m}");
    }

    #[test]
    fn exact_parabola_and_refusals() {
        let pts: Vec<Point> = [0.0, 1.0, 2.0, 3.0, 4.0]
            .iter()
            .map(|&x| Point {
                x,
                y: (x - 2.7f64).powi(2),
                sigma: 0.0,
            })
            .collect();
        let o = fit_minimum(&pts, 2, 0, 1).unwrap();
        assert!((o.x_opt - 2.7).abs() < 1e-9, "{o:?}");
        let down: Vec<Point> = [0.0, 1.0, 2.0, 3.0]
            .iter()
            .map(|&x| Point {
                x,
                y: -(x * x),
                sigma: 0.1,
            })
            .collect();
        assert!(fit_minimum(&down, 2, 0, 1).is_err());
        assert!(fit_minimum(&pts[..2], 2, 0, 1).is_err());
        // One nearly exact point (σ → 0, e.g. the bare die) must not break the fit.
        let mixed: Vec<Point> = [0.0, 0.1, 0.2]
            .iter()
            .zip([1e-12, 0.01, 0.01])
            .map(|(&x, s)| Point { x, y: 1.0 - 8.0 * x + 25.0 * x * x, sigma: s })
            .collect();
        let o = fit_minimum(&mixed, 2, 0, 1).unwrap();
        assert!((o.x_opt - 0.16).abs() < 1e-5, "{o:?}");
        assert!(o.inside);
    }

    /// A V-shaped minimum on a coarse grid: the parabola is the wrong model,
    /// χ²/dof is large, and the stated error must then cover the model error
    /// (the offset of the fitted vertex from the true minimum).
    #[test]
    fn a_poor_fit_states_an_error_that_covers_its_model_error() {
        let truth = 0.1247;
        let pts: Vec<Point> = (2..=10)
            .map(|i| {
                let x = 0.02 * i as f64;
                Point { x, y: 0.23 + 5.0 * (x - truth).abs(), sigma: 0.002 }
            })
            .collect();
        let o = fit_minimum(&pts, 2, 0, 1).unwrap();
        assert!(o.chi2 / o.dof as f64 > BIRGE_THRESHOLD, "{o:?}");
        assert!((o.x_opt - truth).abs() < 3.0 * o.x_opt_stderr, "{o:?}");
    }
}
