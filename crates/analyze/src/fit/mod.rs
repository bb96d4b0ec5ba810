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
    /// The parameter (e.g. volume fraction).
    pub x: f64,
    /// The objective's value at `x`.
    pub y: f64,
    /// Standard error of `y`; non-finite or ≤ 0 makes the fit unweighted.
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
    /// 16th percentile of the bootstrap x*.
    pub x_opt_p16: f64,
    /// 84th percentile of the bootstrap x*.
    pub x_opt_p84: f64,
    /// The fitted minimum value y(x*) and its standard error.
    pub y_opt: f64,
    /// Standard error of `y_opt`.
    pub y_opt_stderr: f64,
    /// Coefficients a, b, c of y = a + b x + c x².
    pub coefficients: [f64; 3],
    /// The points used (x values).
    pub fit_x: Vec<f64>,
    /// χ² of the fit and its degrees of freedom.
    pub chi2: f64,
    /// Degrees of freedom: points − 3 (summed over the channels for channel fits).
    pub dof: usize,
    /// The best sampled point.
    pub best_grid_x: f64,
    /// Its value.
    pub best_grid_y: f64,
    /// False when the vertex lies outside the fitted points' range (the
    /// minimum is at or beyond the end of the sweep).
    pub inside: bool,
    /// Number of bootstrap refits.
    pub bootstrap_samples: usize,
    /// Seed of the bootstrap's normal draws.
    pub bootstrap_seed: u64,
    /// How x* was found: `"objective_of_channel_fits"` ([`fit_channels_minimum`]:
    /// smooth channels such as R, G, B fitted against x, the objective of the
    /// fits minimised) or `"parabola_through_objective"` ([`fit_minimum`]).
    pub method: &'static str,
    /// The channel fits (empty for the parabola through the objective).
    pub channels: Vec<ChannelFit>,
    /// The fitted objective over the fitted points' range, (x, y) pairs.
    pub curve: Vec<[f64; 2]>,
}

/// One smooth channel's weighted parabola c(x) = a + b x + c x².
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ChannelFit {
    /// The channel's name (its metrics.json key, e.g. `center.R`).
    pub name: String,
    /// Coefficients a, b, c.
    pub coefficients: [f64; 3],
    /// χ² of the channel's fit.
    pub chi2: f64,
    /// Its degrees of freedom (points − 3).
    pub dof: usize,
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
            cov[a][b] = (0..3)
                .map(|k| (0..3).map(|l| j[a][k] * inv[k][l] * j[b][l]).sum::<f64>())
                .sum::<f64>()
                / wmax;
        }
    }
    let chi2 = pts
        .iter()
        .zip(weights)
        .map(|(p, &w)| w * (p.y - c[0] - c[1] * p.x - c[2] * p.x * p.x).powi(2))
        .sum();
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
    let weights: Vec<f64> = win
        .iter()
        .map(|p| {
            if weighted {
                1.0 / sigma_of(p).powi(2)
            } else {
                1.0
            }
        })
        .collect();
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
        method: "parabola_through_objective",
        channels: Vec::new(),
        curve: (0..=CURVE_POINTS)
            .map(|i| win[0].x + (win[win.len() - 1].x - win[0].x) * i as f64 / CURVE_POINTS as f64)
            .map(|x| [x, c[0] + c[1] * x + c[2] * x * x])
            .collect(),
    })
}

/// Points of [`Optimum::curve`] (plus one).
const CURVE_POINTS: usize = 40;

/// One run for [`fit_channels_minimum`]: the parameter and each smooth
/// channel's value and standard error (e.g. R, G, B of the central zone).
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelSample {
    /// The parameter's value.
    pub x: f64,
    /// Each channel's value, in the order of the channel names.
    pub values: Vec<f64>,
    /// Each channel's standard error, same order; non-finite or ≤ 0 makes that channel's fit
    /// unweighted.
    pub sigmas: Vec<f64>,
}

/// The optimum of an objective that is a non-smooth function of smooth
/// channels — d = |RGB − W|/W is a norm, V-shaped near its minimum — found
/// without fitting the objective itself.
///
/// Each channel is fitted against x by a weighted parabola through the
/// lowest-objective sample and its `half_window` neighbours on each side (at
/// least 3 samples; shifted inward at the ends), and x* is the minimum of
/// `objective(fitted channels)` over the fitted samples' range (a dense scan
/// refined by golden section; it never leaves the data). A parabola through
/// the objective would be the wrong model there: its vertex is pulled
/// toward the side with the steeper branch.
///
/// Errors: the delta method by numerical differentiation of the whole
/// estimator with respect to every fitted value (independent channels
/// assumed; each channel's σ scaled by its Birge ratio √(χ²/dof) when that
/// exceeds [`BIRGE_THRESHOLD`]), and a parametric bootstrap (fixed seed).
/// `inside` is false when x* lands on an end of the fitted range: the true
/// minimum may then lie beyond it.
pub fn fit_channels_minimum(
    samples: &[ChannelSample],
    names: &[&str],
    objective: &dyn Fn(&[f64]) -> f64,
    half_window: usize,
    bootstrap: usize,
    seed: u64,
) -> Result<Optimum, AnalyzeError> {
    let k = names.len();
    let mut pts: Vec<(ChannelSample, f64)> = samples
        .iter()
        .filter(|s| {
            s.x.is_finite()
                && s.values.len() == k
                && s.sigmas.len() == k
                && s.values.iter().all(|v| v.is_finite())
        })
        .map(|s| (s.clone(), objective(&s.values)))
        .filter(|(_, y)| y.is_finite())
        .collect();
    pts.sort_by(|a, b| a.0.x.total_cmp(&b.0.x));
    pts.dedup_by(|a, b| a.0.x == b.0.x);
    if pts.len() < 3 {
        return Err(AnalyzeError::Insufficient(format!(
            "an optimum needs at least 3 runs at different parameter values with a finite objective, got {}",
            pts.len()
        )));
    }
    let imin = (0..pts.len())
        .min_by(|&a, &b| pts[a].1.total_cmp(&pts[b].1))
        .unwrap();
    let width = (2 * half_window.max(1) + 1).min(pts.len());
    let start = imin.saturating_sub(width / 2).min(pts.len() - width);
    let win = &pts[start..start + width];
    let (lo, hi) = (win[0].0.x, win[width - 1].0.x);

    // Per channel: weights (σ floored at 10⁻³ of the channel's largest in the
    // window; unweighted when a σ is missing), the fit, the Birge factor.
    let mut weights = vec![vec![1.0; width]; k];
    let mut sig = vec![vec![0.0; width]; k];
    let mut fits = Vec::with_capacity(k);
    for c in 0..k {
        let weighted = win
            .iter()
            .all(|(s, _)| s.sigmas[c].is_finite() && s.sigmas[c] > 0.0);
        let floor = 1e-3 * win.iter().map(|(s, _)| s.sigmas[c]).fold(0.0, f64::max);
        let p: Vec<Point> = win
            .iter()
            .map(|(s, _)| Point {
                x: s.x,
                y: s.values[c],
                sigma: s.sigmas[c].max(floor),
            })
            .collect();
        if weighted {
            weights[c] = p.iter().map(|q| 1.0 / (q.sigma * q.sigma)).collect();
        }
        let (coef, _, chi2) = wls_parabola(&p, &weights[c]).ok_or_else(|| {
            AnalyzeError::Insufficient(
                "the runs around the minimum do not determine a parabola per channel".into(),
            )
        })?;
        let dof = width - 3;
        let birge = birge_factor(weighted, chi2, dof);
        for (j, q) in p.iter().enumerate() {
            sig[c][j] = if weighted { q.sigma * birge } else { birge };
        }
        fits.push(ChannelFit {
            name: names[c].to_string(),
            coefficients: coef,
            chi2,
            dof,
        });
    }
    // The estimator as a function of the window's channel values y[c][j].
    let xs: Vec<f64> = win.iter().map(|(s, _)| s.x).collect();
    let estimate = |y: &[Vec<f64>]| -> Option<(f64, f64, Vec<[f64; 3]>)> {
        let mut coefs = Vec::with_capacity(k);
        for c in 0..k {
            let p: Vec<Point> = xs
                .iter()
                .zip(&y[c])
                .map(|(&x, &v)| Point {
                    x,
                    y: v,
                    sigma: 1.0,
                })
                .collect();
            coefs.push(wls_parabola(&p, &weights[c])?.0);
        }
        let f = |x: f64| {
            let v: Vec<f64> = coefs
                .iter()
                .map(|q| q[0] + q[1] * x + q[2] * x * x)
                .collect();
            objective(&v)
        };
        let (x, y) = minimise_on(&f, lo, hi)?;
        Some((x, y, coefs))
    };
    let y0: Vec<Vec<f64>> = (0..k)
        .map(|c| win.iter().map(|(s, _)| s.values[c]).collect())
        .collect();
    let (x_opt, y_opt, coefs) = estimate(&y0).ok_or_else(|| {
        AnalyzeError::Insufficient(
            "the objective of the channel fits has no finite minimum over the runs".into(),
        )
    })?;

    let spread = propagate(
        &y0,
        &sig,
        &|y| estimate(y).map(|(x, y, _)| (vec![x], y)),
        bootstrap,
        seed,
    );
    let (bsd, p16, p84) = spread.bootstrap[0];
    let (var_x, var_y) = (spread.var_x[0], spread.var_y);
    let edge = 1e-6 * (hi - lo);
    let curve = (0..=CURVE_POINTS)
        .map(|i| lo + (hi - lo) * i as f64 / CURVE_POINTS as f64)
        .map(|x| {
            let v: Vec<f64> = coefs
                .iter()
                .map(|q| q[0] + q[1] * x + q[2] * x * x)
                .collect();
            [x, objective(&v)]
        })
        .collect();
    Ok(Optimum {
        x_opt,
        x_opt_stderr: var_x.sqrt(),
        x_opt_bootstrap_sd: bsd,
        x_opt_p16: p16,
        x_opt_p84: p84,
        y_opt,
        y_opt_stderr: var_y.sqrt(),
        coefficients: [f64::NAN; 3],
        fit_x: xs.clone(),
        chi2: fits.iter().map(|f| f.chi2).sum(),
        dof: fits.iter().map(|f| f.dof).sum(),
        best_grid_x: pts[imin].0.x,
        best_grid_y: pts[imin].1,
        inside: x_opt > lo + edge && x_opt < hi - edge,
        bootstrap_samples: bootstrap,
        bootstrap_seed: seed,
        method: "objective_of_channel_fits",
        channels: fits,
        curve,
    })
}

/// The smallest value of `f` on [lo, hi]: a scan of 400 steps, then golden
/// section inside the best step's neighbours. None when f is nowhere finite.
fn minimise_on(f: &dyn Fn(f64) -> f64, lo: f64, hi: f64) -> Option<(f64, f64)> {
    let n = 400;
    let at = |i: usize| lo + (hi - lo) * i as f64 / n as f64;
    let (mut ib, mut fb) = (0usize, f64::INFINITY);
    for i in 0..=n {
        let v = f(at(i));
        if v < fb {
            (ib, fb) = (i, v);
        }
    }
    if !fb.is_finite() {
        return None;
    }
    let (mut a, mut b) = (at(ib.saturating_sub(1)), at((ib + 1).min(n)));
    let mut c = b - INV_PHI_FIT * (b - a);
    let mut d = a + INV_PHI_FIT * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..80 {
        if fc < fd {
            (b, d, fd) = (d, c, fc);
            c = b - INV_PHI_FIT * (b - a);
            fc = f(c);
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + INV_PHI_FIT * (b - a);
            fd = f(d);
        }
    }
    let x = 0.5 * (a + b);
    let v = f(x);
    // The ends of the range are candidates too (the scan may have been
    // refined away from an end minimum by a hair).
    [(x, v), (lo, f(lo)), (hi, f(hi)), (at(ib), fb)]
        .into_iter()
        .filter(|p| p.1.is_finite())
        .min_by(|p, q| p.1.total_cmp(&q.1))
}

/// The inverse golden ratio, (√5 − 1)/2.
const INV_PHI_FIT: f64 = 0.618_033_988_749_894_8;

/// The spread of an estimator of the fitted channel values `y0[c][j]`
/// (channel c, run j) with standard errors `sig[c][j]`: the delta method by
/// central differences of ±h·σ in every value (independent values assumed),
/// and a parametric bootstrap (fixed seed). Shared by
/// [`fit_channels_minimum`] and [`fit_channels_minimum_grid`].
struct Spread {
    /// Variance of each coordinate of x* (NaN when a σ is unknown).
    var_x: Vec<f64>,
    /// Variance of the objective at x*.
    var_y: f64,
    /// Per coordinate of x*: bootstrap standard deviation, 16th and 84th
    /// percentiles (NaN with fewer than 10 bootstrap estimates).
    bootstrap: Vec<(f64, f64, f64)>,
}

type Estimator<'a> = dyn Fn(&[Vec<f64>]) -> Option<(Vec<f64>, f64)> + 'a;

fn propagate(
    y0: &[Vec<f64>],
    sig: &[Vec<f64>],
    estimate: &Estimator,
    bootstrap: usize,
    seed: u64,
) -> Spread {
    let dims = estimate(y0).map_or(1, |e| e.0.len());
    let (mut var_x, mut var_y) = (vec![0.0; dims], 0.0);
    let h = 0.05;
    for c in 0..y0.len() {
        for j in 0..y0[c].len() {
            let s = sig[c][j];
            if !s.is_finite() {
                var_x.iter_mut().for_each(|v| *v = f64::NAN);
                var_y = f64::NAN;
                continue;
            }
            let mut yp = y0.to_vec();
            yp[c][j] += h * s;
            let mut ym = y0.to_vec();
            ym[c][j] -= h * s;
            if let (Some(p), Some(m)) = (estimate(&yp), estimate(&ym)) {
                for (v, (a, b)) in var_x.iter_mut().zip(p.0.iter().zip(&m.0)) {
                    *v += ((a - b) / (2.0 * h)).powi(2);
                }
                var_y += ((p.1 - m.1) / (2.0 * h)).powi(2);
            }
        }
    }
    let mut rng = Normal(seed);
    let mut boot = vec![Vec::with_capacity(bootstrap); dims];
    if sig.iter().flatten().all(|s| s.is_finite()) {
        for _ in 0..bootstrap {
            let y: Vec<Vec<f64>> = (0..y0.len())
                .map(|c| {
                    (0..y0[c].len())
                        .map(|j| y0[c][j] + sig[c][j] * rng.z())
                        .collect()
                })
                .collect();
            if let Some((x, _)) = estimate(&y) {
                boot.iter_mut().zip(x).for_each(|(b, x)| b.push(x));
            }
        }
    }
    let bootstrap = boot
        .into_iter()
        .map(|mut b| {
            b.sort_by(f64::total_cmp);
            if b.len() >= 10 {
                let m = b.iter().sum::<f64>() / b.len() as f64;
                let sd =
                    (b.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (b.len() - 1) as f64).sqrt();
                let q = |f: f64| b[((b.len() - 1) as f64 * f).round() as usize];
                (sd, q(0.16), q(0.84))
            } else {
                (f64::NAN, f64::NAN, f64::NAN)
            }
        })
        .collect();
    Spread {
        var_x,
        var_y,
        bootstrap,
    }
}

/// The factor on a channel's σ: √(χ²/dof) when unweighted (NaN without
/// degrees of freedom) or when χ²/dof exceeds [`BIRGE_THRESHOLD`], else 1.
fn birge_factor(weighted: bool, chi2: f64, dof: usize) -> f64 {
    if !weighted {
        if dof > 0 {
            (chi2 / dof as f64).sqrt()
        } else {
            f64::NAN
        }
    } else if dof > 0 && chi2 / dof as f64 > BIRGE_THRESHOLD {
        (chi2 / dof as f64).sqrt()
    } else {
        1.0
    }
}

mod surface;
pub use surface::*;

#[cfg(test)]
mod tests;
