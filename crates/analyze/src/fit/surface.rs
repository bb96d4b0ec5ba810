//! The optimum of a design study over several parameters: weighted
//! quadratic response surfaces of the smooth channels and the minimum of
//! the objective of the surfaces ([`fit_channels_minimum_grid`]).

use serde::Serialize;

use super::*;

/// One run of a design study for [`fit_channels_minimum_grid`]: the value
/// of every parameter, and each smooth channel's value and standard error.
#[derive(Debug, Clone, PartialEq)]
pub struct GridSample {
    /// The run's parameter values, one per parameter.
    pub x: Vec<f64>,
    /// Each smooth channel's value at the run, in the channels' order.
    pub values: Vec<f64>,
    /// Standard errors of `values` (fit weights 1/σ² when all are finite and
    /// positive; unweighted otherwise).
    pub sigmas: Vec<f64>,
}

/// One channel's weighted quadratic response surface in the scaled
/// parameters tᵢ = (xᵢ − centreᵢ)/scaleᵢ ([`GridOptimum::centre`],
/// [`GridOptimum::scale`]): Σₖ coefficientsₖ · termsₖ.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SurfaceFit {
    /// The channel's name.
    pub name: String,
    /// `"1"`, `"t0"`, …, `"t0*t0"`, `"t0*t1"`, …
    pub terms: Vec<String>,
    /// The fitted coefficient of each term.
    pub coefficients: Vec<f64>,
    /// Weighted χ² of the fit.
    pub chi2: f64,
    /// Degrees of freedom of the fit (runs − terms).
    pub dof: usize,
}

/// The optimum of a design study over several parameters: the minimum of
/// the objective of the channels' quadratic response surfaces
/// ([`fit_channels_minimum_grid`]). Vectors are per parameter, in the order
/// of the samples' coordinates.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct GridOptimum {
    /// The minimiser x* of the objective over the fitted box.
    pub x_opt: Vec<f64>,
    /// Standard errors of x* by the delta method.
    pub x_opt_stderr: Vec<f64>,
    /// Bootstrap standard deviation and 16th / 84th percentiles of each coordinate of x*.
    pub x_opt_bootstrap_sd: Vec<f64>,
    /// 16th percentile of the bootstrap x*.
    pub x_opt_p16: Vec<f64>,
    /// 84th percentile of the bootstrap x*.
    pub x_opt_p84: Vec<f64>,
    /// The objective of the fitted surfaces at x* and its standard error.
    pub y_opt: f64,
    /// Standard error of `y_opt`.
    pub y_opt_stderr: f64,
    /// The box of the fitted runs (x* never leaves it).
    pub fit_lower: Vec<f64>,
    /// Upper corners of the fitted box.
    pub fit_upper: Vec<f64>,
    /// The fitted runs' parameter values.
    pub fit_x: Vec<Vec<f64>>,
    /// Sum of the channels' χ² and degrees of freedom.
    pub chi2: f64,
    /// Sum of the channels' degrees of freedom.
    pub dof: usize,
    /// The best sampled point and its objective.
    pub best_grid_x: Vec<f64>,
    /// Objective at `best_grid_x`.
    pub best_grid_y: f64,
    /// False when x* lies on a face of the fitted box (the minimum may lie
    /// beyond the study in that parameter).
    pub inside: bool,
    /// Number of bootstrap refits.
    pub bootstrap_samples: usize,
    /// Seed of the bootstrap's RNG.
    pub bootstrap_seed: u64,
    /// `"objective_of_channel_surfaces"`.
    pub method: &'static str,
    /// tᵢ = (xᵢ − centreᵢ)/scaleᵢ, the variables of the surfaces.
    pub centre: Vec<f64>,
    /// Half-widths of the fitted box per parameter (centreᵢ is its midpoint).
    pub scale: Vec<f64>,
    /// The channels' fitted surfaces.
    pub channels: Vec<SurfaceFit>,
}

/// The terms of a full quadratic in `p` variables: 1, tᵢ, tᵢtⱼ (i ≤ j).
fn quadratic_terms(t: &[f64]) -> Vec<f64> {
    let mut f = vec![1.0];
    f.extend_from_slice(t);
    for i in 0..t.len() {
        for j in i..t.len() {
            f.push(t[i] * t[j]);
        }
    }
    f
}

fn quadratic_term_names(p: usize) -> Vec<String> {
    let mut n = vec!["1".to_string()];
    n.extend((0..p).map(|i| format!("t{i}")));
    for i in 0..p {
        for j in i..p {
            n.push(format!("t{i}*t{j}"));
        }
    }
    n
}

/// Weighted least squares of `y` on the rows `f` (normal equations, Gaussian
/// elimination with partial pivoting); (coefficients, χ²) or None when the
/// rows do not determine the coefficients.
fn wls(f: &[Vec<f64>], y: &[f64], w: &[f64]) -> Option<(Vec<f64>, f64)> {
    let m = f.first()?.len();
    let wmax = w.iter().cloned().fold(0.0, f64::max);
    if !(wmax > 0.0) || f.len() < m {
        return None;
    }
    let mut a = vec![vec![0.0; m + 1]; m];
    for ((row, &yv), &wv) in f.iter().zip(y).zip(w) {
        let wv = wv / wmax;
        for i in 0..m {
            for j in 0..m {
                a[i][j] += wv * row[i] * row[j];
            }
            a[i][m] += wv * row[i] * yv;
        }
    }
    let scale = a
        .iter()
        .map(|r| r[..m].iter().fold(0.0f64, |s, v| s.max(v.abs())))
        .fold(0.0, f64::max);
    for col in 0..m {
        let piv = (col..m).max_by(|&p, &q| a[p][col].abs().total_cmp(&a[q][col].abs()))?;
        if !(a[piv][col].abs() > 1e-12 * scale) {
            return None;
        }
        a.swap(col, piv);
        for r in 0..m {
            if r != col {
                let k = a[r][col] / a[col][col];
                if k != 0.0 {
                    for c in col..=m {
                        a[r][c] -= k * a[col][c];
                    }
                }
            }
        }
    }
    let q: Vec<f64> = (0..m).map(|i| a[i][m] / a[i][i]).collect();
    let chi2 = f
        .iter()
        .zip(y)
        .zip(w)
        .map(|((row, &yv), &wv)| {
            wv * (yv - row.iter().zip(&q).map(|(a, b)| a * b).sum::<f64>()).powi(2)
        })
        .sum();
    Some((q, chi2))
}

/// The smallest value of `f` in the box [lo, hi]: a scan of a regular grid
/// (about 4000 points), then Nelder–Mead from the best scan point, clamped to
/// the box. None when f is nowhere finite on the scan.
fn minimise_in_box(f: &dyn Fn(&[f64]) -> f64, lo: &[f64], hi: &[f64]) -> Option<(Vec<f64>, f64)> {
    let p = lo.len();
    let n = ((4000f64).powf(1.0 / p as f64).floor() as usize).max(8);
    let at = |idx: &[usize]| -> Vec<f64> {
        (0..p)
            .map(|i| lo[i] + (hi[i] - lo[i]) * idx[i] as f64 / n as f64)
            .collect()
    };
    let mut idx = vec![0usize; p];
    let (mut xb, mut fb) = (at(&idx), f64::INFINITY);
    loop {
        let x = at(&idx);
        let v = f(&x);
        if v < fb {
            (xb, fb) = (x, v);
        }
        let mut i = 0;
        while i < p {
            idx[i] += 1;
            if idx[i] <= n {
                break;
            }
            idx[i] = 0;
            i += 1;
        }
        if i == p {
            break;
        }
    }
    if !fb.is_finite() {
        return None;
    }
    let clamp = |x: Vec<f64>| -> Vec<f64> { (0..p).map(|i| x[i].clamp(lo[i], hi[i])).collect() };
    let eval = |x: &[f64]| {
        let v = f(x);
        if v.is_finite() {
            v
        } else {
            f64::INFINITY
        }
    };
    let mut simplex: Vec<(Vec<f64>, f64)> = vec![(xb.clone(), fb)];
    for i in 0..p {
        let mut x = xb.clone();
        let step = (hi[i] - lo[i]) / n as f64;
        x[i] += if x[i] + step <= hi[i] { step } else { -step };
        let v = eval(&x);
        simplex.push((x, v));
    }
    let combine = |a: &[f64], b: &[f64], t: f64| -> Vec<f64> {
        clamp(a.iter().zip(b).map(|(a, b)| a + t * (b - a)).collect())
    };
    for _ in 0..200 * p {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let worst = simplex[p].clone();
        let centroid: Vec<f64> = (0..p)
            .map(|i| simplex[..p].iter().map(|s| s.0[i]).sum::<f64>() / p as f64)
            .collect();
        let xr = combine(&centroid, &worst.0, -1.0);
        let fr = eval(&xr);
        if fr < simplex[0].1 {
            let xe = combine(&centroid, &worst.0, -2.0);
            let fe = eval(&xe);
            simplex[p] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[p - 1].1 {
            simplex[p] = (xr, fr);
        } else {
            let xc = combine(&centroid, &worst.0, 0.5);
            let fc = eval(&xc);
            if fc < worst.1 {
                simplex[p] = (xc, fc);
            } else {
                let best = simplex[0].0.clone();
                for s in simplex.iter_mut().skip(1) {
                    s.0 = combine(&best, &s.0, 0.5);
                    s.1 = eval(&s.0);
                }
            }
        }
    }
    simplex.push((xb, fb));
    let (mut x, mut v) = simplex
        .into_iter()
        .filter(|s| s.1.is_finite())
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    // A minimum on a face of the box: Nelder–Mead approaches the face but
    // need not reach it; within a scan step of it, the face itself is taken
    // when it is no worse, so `inside` can tell.
    for i in 0..p {
        let step = (hi[i] - lo[i]) / n as f64;
        for bound in [lo[i], hi[i]] {
            if (x[i] - bound).abs() < step {
                let mut y = x.clone();
                y[i] = bound;
                let fy = eval(&y);
                if fy <= v {
                    (x, v) = (y, fy);
                }
            }
        }
    }
    Some((x, v))
}

/// [`fit_channels_minimum`] over several parameters: each channel is fitted
/// by a weighted full quadratic response surface in the parameters (1, xᵢ,
/// xᵢxⱼ) through the runs within `half_window` grid values of the
/// lowest-objective run in every parameter (shifted inward at the grid's
/// ends), and x* minimises `objective(fitted channels)` over the box of
/// those runs. Every parameter needs at least 3 distinct values. σ floors,
/// Birge scaling, delta method and bootstrap as in the one-parameter fit.
pub fn fit_channels_minimum_grid(
    samples: &[GridSample],
    names: &[&str],
    objective: &dyn Fn(&[f64]) -> f64,
    half_window: usize,
    bootstrap: usize,
    seed: u64,
) -> Result<GridOptimum, AnalyzeError> {
    let k = names.len();
    let p = samples.first().map_or(0, |s| s.x.len());
    let pts: Vec<(&GridSample, f64)> = samples
        .iter()
        .filter(|s| {
            s.x.len() == p
                && s.x.iter().all(|v| v.is_finite())
                && s.values.len() == k
                && s.sigmas.len() == k
                && s.values.iter().all(|v| v.is_finite())
        })
        .map(|s| (s, objective(&s.values)))
        .filter(|(_, y)| y.is_finite())
        .collect();
    if p == 0 || pts.is_empty() {
        return Err(AnalyzeError::Insufficient(
            "a response surface needs runs with parameter values and a finite objective".into(),
        ));
    }
    let (best, best_y) = pts
        .iter()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(s, y)| (*s, *y))
        .unwrap();
    // Per parameter: its distinct values and the window of them around the best run.
    let (mut lo, mut hi) = (vec![0.0; p], vec![0.0; p]);
    for i in 0..p {
        let mut v: Vec<f64> = pts.iter().map(|(s, _)| s.x[i]).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        if v.len() < 3 {
            return Err(AnalyzeError::Insufficient(format!(
                "a quadratic response surface needs at least 3 values of every parameter; parameter {} has {}",
                i + 1,
                v.len()
            )));
        }
        let at = v.iter().position(|&x| x == best.x[i]).unwrap();
        let width = (2 * half_window.max(1) + 1).min(v.len());
        let start = at.saturating_sub(width / 2).min(v.len() - width);
        (lo[i], hi[i]) = (v[start], v[start + width - 1]);
    }
    let win: Vec<&GridSample> = pts
        .iter()
        .map(|(s, _)| *s)
        .filter(|s| (0..p).all(|i| s.x[i] >= lo[i] && s.x[i] <= hi[i]))
        .collect();
    let centre: Vec<f64> = (0..p).map(|i| 0.5 * (lo[i] + hi[i])).collect();
    let scale: Vec<f64> = (0..p).map(|i| 0.5 * (hi[i] - lo[i])).collect();
    let to_t = |x: &[f64]| -> Vec<f64> { (0..p).map(|i| (x[i] - centre[i]) / scale[i]).collect() };
    let rows: Vec<Vec<f64>> = win.iter().map(|s| quadratic_terms(&to_t(&s.x))).collect();
    let terms = rows[0].len();
    let n = win.len();
    let undetermined = || {
        AnalyzeError::Insufficient(format!(
            "the {n} runs around the minimum do not determine a quadratic surface in {p} parameters ({terms} coefficients)"
        ))
    };
    let mut weights = vec![vec![1.0; n]; k];
    let mut sig = vec![vec![0.0; n]; k];
    let mut fits = Vec::with_capacity(k);
    for c in 0..k {
        let weighted = win
            .iter()
            .all(|s| s.sigmas[c].is_finite() && s.sigmas[c] > 0.0);
        let floor = 1e-3 * win.iter().map(|s| s.sigmas[c]).fold(0.0, f64::max);
        let sigma: Vec<f64> = win.iter().map(|s| s.sigmas[c].max(floor)).collect();
        if weighted {
            weights[c] = sigma.iter().map(|s| 1.0 / (s * s)).collect();
        }
        let y: Vec<f64> = win.iter().map(|s| s.values[c]).collect();
        let (coefficients, chi2) = wls(&rows, &y, &weights[c]).ok_or_else(undetermined)?;
        let dof = n - terms;
        let birge = birge_factor(weighted, chi2, dof);
        for j in 0..n {
            sig[c][j] = if weighted { sigma[j] * birge } else { birge };
        }
        fits.push(SurfaceFit {
            name: names[c].to_string(),
            terms: quadratic_term_names(p),
            coefficients,
            chi2,
            dof,
        });
    }
    let estimate = |y: &[Vec<f64>]| -> Option<(Vec<f64>, f64)> {
        let coefs: Vec<Vec<f64>> = (0..k)
            .map(|c| wls(&rows, &y[c], &weights[c]).map(|f| f.0))
            .collect::<Option<_>>()?;
        let f = |x: &[f64]| {
            let t = quadratic_terms(&to_t(x));
            let v: Vec<f64> = coefs
                .iter()
                .map(|q| q.iter().zip(&t).map(|(a, b)| a * b).sum())
                .collect();
            objective(&v)
        };
        minimise_in_box(&f, &lo, &hi)
    };
    let y0: Vec<Vec<f64>> = (0..k)
        .map(|c| win.iter().map(|s| s.values[c]).collect())
        .collect();
    let (x_opt, y_opt) = estimate(&y0).ok_or_else(|| {
        AnalyzeError::Insufficient(
            "the objective of the channel surfaces has no finite minimum over the runs".into(),
        )
    })?;
    let spread = propagate(&y0, &sig, &estimate, bootstrap, seed);
    let inside = (0..p).all(|i| {
        let edge = 1e-6 * (hi[i] - lo[i]);
        x_opt[i] > lo[i] + edge && x_opt[i] < hi[i] - edge
    });
    Ok(GridOptimum {
        x_opt_stderr: spread.var_x.iter().map(|v| v.sqrt()).collect(),
        x_opt_bootstrap_sd: spread.bootstrap.iter().map(|b| b.0).collect(),
        x_opt_p16: spread.bootstrap.iter().map(|b| b.1).collect(),
        x_opt_p84: spread.bootstrap.iter().map(|b| b.2).collect(),
        x_opt,
        y_opt,
        y_opt_stderr: spread.var_y.sqrt(),
        fit_lower: lo,
        fit_upper: hi,
        fit_x: win.iter().map(|s| s.x.clone()).collect(),
        chi2: fits.iter().map(|f| f.chi2).sum(),
        dof: fits.iter().map(|f| f.dof).sum(),
        best_grid_x: best.x.clone(),
        best_grid_y: best_y,
        inside,
        bootstrap_samples: bootstrap,
        bootstrap_seed: seed,
        method: "objective_of_channel_surfaces",
        centre,
        scale,
        channels: fits,
    })
}
