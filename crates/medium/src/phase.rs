//! Phase functions and their samplers (physics §2.5).
//!
//! A phase function p(cos θ) is a density per steradian: ∫ p dΩ = 1.
//! Sampling returns cos θ of the deflection from the incoming direction; the
//! azimuth is uniform and left to the caller.
//!
//! Henyey–Greenstein (Henyey & Greenstein, ApJ 93, 70 (1941)):
//! p(μ) = (1 − g²) / (4π (1 + g² − 2gμ)^{3/2}), sampled by the closed-form
//! inverse CDF μ = (1 + g² − ((1 − g²)/(1 − g + 2gu))²)/(2g).
//! Tables: see [`TabulatedPhase`]; every sampler here is checked by the
//! chi-square tests in `tests/chi2_phase.rs`.

use serde::{Deserialize, Serialize};

use crate::table::invert_linear_piece;

/// The closed set of phase functions, matched in the transport inner loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum PhaseFunction {
    /// p = 1/(4π).
    Isotropic,
    /// Henyey–Greenstein with asymmetry g ∈ (−1, 1).
    HenyeyGreenstein {
        /// Asymmetry g = ⟨cos θ⟩.
        g: f64,
    },
    /// A tabulated function in cos θ with an inverse-CDF sampler.
    Tabulated(TabulatedPhase),
}

/// A tabulated phase function: the piecewise-linear interpolant in cos θ of
/// its nodes, normalised over the sphere. Built by
/// [`TabulatedPhase::adaptive_batch`] (Mie tables, `medium::component`) or
/// [`TabulatedPhase::from_nodes`]; [`TabulatedPhase::pdf`] evaluates exactly
/// the density that [`TabulatedPhase::sample_cos_theta`] samples.
///
/// Its invariants hold by construction (the fields are private): at least
/// two strictly increasing nodes from −1 to 1, one finite non-negative
/// value and one cumulative probability per node, the probabilities
/// non-decreasing from 0 to 1, g finite in [−1, 1]. A deserialised table is
/// checked for the same ([`TabulatedPhaseData`], `serde(try_from)`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TabulatedPhaseData", into = "TabulatedPhaseData")]
pub struct TabulatedPhase {
    /// Strictly increasing cos θ nodes from −1 to 1.
    cos_theta: Vec<f64>,
    /// p(cos θ) per steradian at the nodes (normalised: ∫ p dΩ = 1).
    pdf: Vec<f64>,
    /// Cumulative probability at the nodes (0 … 1).
    cdf: Vec<f64>,
    /// Mean cosine g of the table.
    g: f64,
}

/// A [`TabulatedPhase`] as stored (the `.spectra` body encodes these four
/// fields in this order); [`TabulatedPhase::try_from`] checks it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TabulatedPhaseData {
    /// Strictly increasing cos θ nodes from −1 to 1.
    pub cos_theta: Vec<f64>,
    /// p(cos θ) per steradian at the nodes.
    pub pdf: Vec<f64>,
    /// Cumulative probability at the nodes, 0 … 1.
    pub cdf: Vec<f64>,
    /// Mean cosine g of the table.
    pub g: f64,
}

impl TryFrom<TabulatedPhaseData> for TabulatedPhase {
    type Error = String;

    fn try_from(d: TabulatedPhaseData) -> Result<Self, String> {
        let n = d.cos_theta.len();
        if n < 2 || d.pdf.len() != n || d.cdf.len() != n {
            return Err(format!(
                "a phase table needs ≥ 2 nodes and one value and one probability per node (got {n} nodes, {} values, {} probabilities)",
                d.pdf.len(),
                d.cdf.len()
            ));
        }
        check_nodes(&d.cos_theta)?;
        if d.pdf.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err("phase table values must be finite and non-negative".into());
        }
        let monotone = d.cdf.windows(2).all(|w| w[1] >= w[0]);
        if !(monotone && d.cdf[0] == 0.0 && d.cdf[n - 1] == 1.0) {
            return Err("phase table probabilities must rise from 0 to 1".into());
        }
        if !(d.g.is_finite() && d.g.abs() <= 1.0) {
            return Err(format!(
                "phase table mean cosine g = {} must be in [−1, 1]",
                d.g
            ));
        }
        Ok(Self {
            cos_theta: d.cos_theta,
            pdf: d.pdf,
            cdf: d.cdf,
            g: d.g,
        })
    }
}

impl From<TabulatedPhase> for TabulatedPhaseData {
    fn from(t: TabulatedPhase) -> Self {
        Self {
            cos_theta: t.cos_theta,
            pdf: t.pdf,
            cdf: t.cdf,
            g: t.g,
        }
    }
}

/// Nodes strictly increasing from cos θ = −1 to 1 (to 1e-12 at the ends).
fn check_nodes(cos_theta: &[f64]) -> Result<(), String> {
    if (cos_theta[0] + 1.0).abs() > 1e-12 || (cos_theta[cos_theta.len() - 1] - 1.0).abs() > 1e-12 {
        return Err("phase table nodes must run from cos θ = −1 to 1".into());
    }
    if cos_theta
        .windows(2)
        .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
    {
        return Err("phase table nodes must strictly increase".into());
    }
    Ok(())
}

impl PhaseFunction {
    /// Samples cos θ from one uniform number u ∈ [0, 1).
    pub fn sample_cos_theta(&self, u: f64) -> f64 {
        match self {
            PhaseFunction::Isotropic => 1.0 - 2.0 * u,
            PhaseFunction::HenyeyGreenstein { g } => {
                let g = *g;
                if g.abs() < 1e-4 {
                    return 1.0 - 2.0 * u;
                }
                let s = (1.0 - g * g) / (1.0 - g + 2.0 * g * u);
                ((1.0 + g * g - s * s) / (2.0 * g)).clamp(-1.0, 1.0)
            }
            PhaseFunction::Tabulated(t) => t.sample_cos_theta(u),
        }
    }

    /// p(cos θ) per steradian.
    pub fn pdf(&self, cos_theta: f64) -> f64 {
        const INV_4PI: f64 = 1.0 / (4.0 * std::f64::consts::PI);
        match self {
            PhaseFunction::Isotropic => INV_4PI,
            PhaseFunction::HenyeyGreenstein { g } => {
                let g = *g;
                let d = 1.0 + g * g - 2.0 * g * cos_theta;
                INV_4PI * (1.0 - g * g) / (d * d.sqrt())
            }
            PhaseFunction::Tabulated(t) => t.pdf(cos_theta),
        }
    }

    /// Mean cosine of the deflection angle.
    pub fn mean_cosine(&self) -> f64 {
        match self {
            PhaseFunction::Isotropic => 0.0,
            PhaseFunction::HenyeyGreenstein { g } => *g,
            PhaseFunction::Tabulated(t) => t.g(),
        }
    }
}

impl TabulatedPhase {
    /// A table from nodes and unnormalised values p(μ_i) ≥ 0 (per steradian).
    ///
    /// The table *is* the piecewise-linear interpolant of the nodes: it is
    /// normalised so that 2π ∫ p dμ = 1 exactly (trapezoid = exact integral of
    /// a linear pdf), its CDF is the exact integral, and g = 2π ∫ μ p dμ is the
    /// exact mean cosine of the interpolant. [`Self::sample_cos_theta`] inverts
    /// that CDF analytically, so sampling and [`Self::pdf`] are exact inverses.
    pub fn from_nodes(cos_theta: Vec<f64>, values: Vec<f64>) -> Result<Self, String> {
        if cos_theta.len() < 2 || cos_theta.len() != values.len() {
            return Err(format!(
                "a phase table needs ≥ 2 nodes and one value per node (got {} nodes, {} values)",
                cos_theta.len(),
                values.len()
            ));
        }
        check_nodes(&cos_theta)?;
        if values.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err("phase table values must be finite and non-negative".into());
        }
        let two_pi = 2.0 * std::f64::consts::PI;
        let mut cdf = Vec::with_capacity(values.len());
        cdf.push(0.0);
        let (mut total, mut first) = (0.0, 0.0);
        for i in 0..values.len() - 1 {
            let (m0, h) = (cos_theta[i], cos_theta[i + 1] - cos_theta[i]);
            let (p0, dp) = (values[i], values[i + 1] - values[i]);
            total += 0.5 * h * (values[i] + values[i + 1]);
            // ∫ μ p dμ over the interval for linear p.
            first += h * (m0 * p0 + 0.5 * m0 * dp + 0.5 * h * p0 + h * dp / 3.0);
            cdf.push(total);
        }
        if total.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return Err("phase table has zero integral".into());
        }
        let norm = 1.0 / (two_pi * total);
        let pdf: Vec<f64> = values.iter().map(|v| v * norm).collect();
        for c in cdf.iter_mut() {
            *c /= total;
        }
        *cdf.last_mut().unwrap() = 1.0;
        Ok(Self {
            cos_theta,
            pdf,
            cdf,
            g: first / total,
        })
    }

    /// Tabulates `f(μ)` (any positive multiple of a phase function) on an
    /// adaptive grid; see [`Self::adaptive_batch`].
    pub fn adaptive(f: impl Fn(f64) -> f64, x_hint: f64) -> Result<Self, String> {
        Self::adaptive_batch(|mus: &[f64]| mus.iter().map(|&m| f(m)).collect(), x_hint)
    }

    /// Tabulates `f` (evaluated on batches of μ = cos θ; any positive
    /// multiple of a phase function) on an adaptive grid that resolves a
    /// forward diffraction peak of width ~1/x and the ripples (period ~π/x
    /// in θ) of a sphere of size parameter `x_hint`.
    ///
    /// Start: uniform in θ with step min(1°, 1/(2x)) (at most 8000 steps).
    /// Refine: bisect in θ every interval whose midpoint deviates from the
    /// linear interpolant in μ by more than 0.2 % of the local value *and*
    /// whose probability error exceeds 1e-7; only the halves of refined
    /// intervals are examined again (up to 6 levels, 60 000 nodes).
    pub fn adaptive_batch(f: impl Fn(&[f64]) -> Vec<f64>, x_hint: f64) -> Result<Self, String> {
        use std::f64::consts::PI;
        let step = (PI / 180.0).min(0.5 / x_hint.max(1e-9));
        let n0 = ((PI / step).ceil() as usize).clamp(180, 8000);
        // Nodes in θ from π (μ = −1) down to 0 (μ = 1), so μ increases.
        let theta0: Vec<f64> = (0..=n0)
            .map(|i| PI * (1.0 - i as f64 / n0 as f64))
            .collect();
        let mu0: Vec<f64> = theta0.iter().map(|t| t.cos()).collect();
        let v0 = f(&mu0);
        if v0.len() != mu0.len() {
            return Err("phase evaluator returned the wrong number of values".into());
        }
        let mut total = 0.0;
        for i in 0..n0 {
            total += 0.5 * (mu0[i + 1] - mu0[i]) * (v0[i] + v0[i + 1]);
        }
        let total = (2.0 * PI * total).max(1e-300);
        // Accepted nodes (θ, value); intervals still to examine (θa, θb, fa, fb).
        let mut nodes: Vec<(f64, f64)> = theta0.iter().cloned().zip(v0.iter().cloned()).collect();
        let mut active: Vec<(f64, f64, f64, f64)> = (0..n0)
            .map(|i| (theta0[i], theta0[i + 1], v0[i], v0[i + 1]))
            .collect();
        for _level in 0..6 {
            if active.is_empty() || nodes.len() >= 60_000 {
                break;
            }
            let mids: Vec<f64> = active
                .iter()
                .map(|&(a, b, _, _)| (0.5 * (a + b)).cos())
                .collect();
            let fm = f(&mids);
            let mut next = Vec::new();
            for (j, &(ta, tb, fa, fb)) in active.iter().enumerate() {
                let (mua, mub, mum) = (ta.cos(), tb.cos(), mids[j]);
                let h = mub - mua;
                if h <= 0.0 {
                    continue;
                }
                let lin = fa + (fb - fa) * (mum - mua) / h;
                let err = (fm[j] - lin).abs();
                if err > 2e-3 * fm[j].max(lin) && 2.0 * PI * h * err / total > 1e-7 {
                    let tm = 0.5 * (ta + tb);
                    nodes.push((tm, fm[j]));
                    next.push((ta, tm, fa, fm[j]));
                    next.push((tm, tb, fm[j], fb));
                }
            }
            active = next;
        }
        // Sort by μ increasing (θ decreasing), drop ties of cos at the ends.
        nodes.sort_by(|a, b| b.0.partial_cmp(&a.0).unwrap());
        let mut keep_mu: Vec<f64> = Vec::with_capacity(nodes.len());
        let mut keep_v = Vec::with_capacity(nodes.len());
        for (t, v) in nodes {
            let m = t.cos();
            if keep_mu.last().is_some_and(|&l| m <= l) {
                continue;
            }
            keep_mu.push(m);
            keep_v.push(v);
        }
        keep_mu[0] = -1.0;
        let last = keep_mu.len() - 1;
        keep_mu[last] = 1.0;
        Self::from_nodes(keep_mu, keep_v)
    }

    /// The strictly increasing cos θ nodes, from −1 to 1.
    #[inline]
    pub fn cos_theta(&self) -> &[f64] {
        &self.cos_theta
    }

    /// p(cos θ) per steradian at the nodes (∫ p dΩ = 1).
    #[inline]
    pub fn pdf_values(&self) -> &[f64] {
        &self.pdf
    }

    /// The cumulative probability at the nodes, 0 … 1.
    #[inline]
    pub fn cdf(&self) -> &[f64] {
        &self.cdf
    }

    /// The mean cosine g of the table.
    #[inline]
    pub fn g(&self) -> f64 {
        self.g
    }

    /// Samples cos θ by inverting the exact CDF of the piecewise-linear pdf:
    /// in the interval [μ_i, μ_{i+1}] (width h, p_i → p_{i+1}) the mass up to
    /// μ_i + t h is 2π h (p_i t + Δp t²/2); solving for t with the cancellation-
    /// free root t = 2T / (p_i + √(p_i² + 2 Δp T)), T = (u − cdf_i)/(2π h).
    pub fn sample_cos_theta(&self, u: f64) -> f64 {
        let n = self.cdf.len();
        let i = self.cdf.partition_point(|&c| c <= u).clamp(1, n - 1) - 1;
        self.sample_in_interval(i, u)
    }

    /// The draw of [`Self::sample_cos_theta`] once the interval i holding u
    /// (cdf_i ≤ u < cdf_{i+1}) is known, for callers with a faster search:
    /// [`crate::table::invert_linear_piece`] of the interval's density.
    #[inline]
    pub fn sample_in_interval(&self, i: usize, u: f64) -> f64 {
        let (c0, c1) = (self.cos_theta[i], self.cos_theta[i + 1]);
        let (p0, p1) = (self.pdf[i], self.pdf[i + 1]);
        let h = c1 - c0;
        let target = ((u - self.cdf[i]) / (2.0 * std::f64::consts::PI * h)).max(0.0);
        invert_linear_piece(c0, c1, p0, p1, target).clamp(-1.0, 1.0)
    }

    /// Linear interpolation of p at cos θ (the density [`Self::sample_cos_theta`] draws from).
    pub fn pdf(&self, cos_theta: f64) -> f64 {
        let n = self.cos_theta.len();
        let i = self
            .cos_theta
            .partition_point(|&c| c <= cos_theta)
            .clamp(1, n - 1)
            - 1;
        self.pdf_in_interval(i, cos_theta)
    }

    /// [`Self::pdf`] once the node interval i holding cos θ is known.
    #[inline]
    pub fn pdf_in_interval(&self, i: usize, cos_theta: f64) -> f64 {
        let (c0, c1) = (self.cos_theta[i], self.cos_theta[i + 1]);
        let t = ((cos_theta - c0) / (c1 - c0)).clamp(0.0, 1.0);
        self.pdf[i] + t * (self.pdf[i + 1] - self.pdf[i])
    }

    /// Cumulative probability P(cos θ′ ≤ cos θ) of the table.
    pub fn cdf_at(&self, cos_theta: f64) -> f64 {
        let n = self.cos_theta.len();
        if cos_theta <= -1.0 {
            return 0.0;
        }
        if cos_theta >= 1.0 {
            return 1.0;
        }
        let i = self
            .cos_theta
            .partition_point(|&c| c <= cos_theta)
            .clamp(1, n - 1)
            - 1;
        let c0 = self.cos_theta[i];
        let h = self.cos_theta[i + 1] - c0;
        let t = ((cos_theta - c0) / h).clamp(0.0, 1.0);
        let (p0, dp) = (self.pdf[i], self.pdf[i + 1] - self.pdf[i]);
        self.cdf[i] + 2.0 * std::f64::consts::PI * h * (p0 * t + 0.5 * dp * t * t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stored table is checked like a built one: a valid table passes
    /// through its stored form unchanged, broken invariants are refused.
    #[test]
    fn stored_tables_keep_the_invariants() {
        let t = TabulatedPhase::from_nodes(vec![-1.0, 0.0, 1.0], vec![1.0, 2.0, 4.0]).unwrap();
        let data = TabulatedPhaseData::from(t.clone());
        assert_eq!(TabulatedPhase::try_from(data.clone()).unwrap(), t);
        let broken = |f: &dyn Fn(&mut TabulatedPhaseData)| {
            let mut d = data.clone();
            f(&mut d);
            TabulatedPhase::try_from(d).unwrap_err()
        };
        assert!(broken(&|d| d.cos_theta[1] = -1.0).contains("strictly increase"));
        assert!(broken(&|d| d.cos_theta[2] = 0.5).contains("from cos θ = −1 to 1"));
        assert!(broken(&|d| d.pdf[0] = f64::NAN).contains("finite and non-negative"));
        assert!(broken(&|d| d.cdf[1] = 1.5).contains("rise from 0 to 1"));
        assert!(broken(&|d| d.cdf.pop().map_or((), drop)).contains("one probability per node"));
        assert!(broken(&|d| d.g = 2.0).contains("mean cosine"));
    }

    #[test]
    fn table_sampler_inverts_its_cdf() {
        let t =
            TabulatedPhase::adaptive(|mu| 1.0 + 0.9 * mu + 3.0 * (20.0 * (mu - 1.0)).exp(), 5.0)
                .unwrap();
        for k in 0..1000 {
            let u = (k as f64 + 0.5) / 1000.0;
            let mu = t.sample_cos_theta(u);
            assert!(
                (t.cdf_at(mu) - u).abs() < 1e-12,
                "u={u} mu={mu} cdf={}",
                t.cdf_at(mu)
            );
        }
        let two_pi = 2.0 * std::f64::consts::PI;
        let s: f64 = t
            .cos_theta
            .windows(2)
            .zip(t.pdf.windows(2))
            .map(|(c, p)| (c[1] - c[0]) * (p[0] + p[1]) / 2.0)
            .sum();
        assert!((two_pi * s - 1.0).abs() < 1e-12);
    }
}
