//! Phase functions and their samplers (SPEC §2.5).
//!
//! A phase function p(cos θ) is a density per steradian: ∫ p dΩ = 1.
//! Sampling returns cos θ of the deflection from the incoming direction; the
//! azimuth is uniform and left to the caller.

use serde::{Deserialize, Serialize};

/// The closed set of phase functions, matched in the transport inner loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum PhaseFunction {
    /// p = 1/(4π).
    Isotropic,
    /// Henyey–Greenstein with asymmetry g ∈ (−1, 1).
    HenyeyGreenstein { g: f64 },
    /// A tabulated function in cos θ with an inverse-CDF sampler.
    Tabulated(TabulatedPhase),
}

/// A tabulated phase function (contents defined by the Mie module).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TabulatedPhase {
    /// Strictly increasing cos θ nodes from −1 to 1.
    pub cos_theta: Vec<f64>,
    /// p(cos θ) per steradian at the nodes (normalised: ∫ p dΩ = 1).
    pub pdf: Vec<f64>,
    /// Cumulative probability at the nodes (0 … 1).
    pub cdf: Vec<f64>,
    /// Mean cosine g of the table.
    pub g: f64,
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
            PhaseFunction::Tabulated(t) => t.g,
        }
    }
}

impl TabulatedPhase {
    /// Inverse CDF with linear interpolation of the pdf inside a node interval.
    pub fn sample_cos_theta(&self, u: f64) -> f64 {
        // The Mie module owns the table construction and may replace this
        // with a finer scheme; this is a correct piecewise-linear inversion.
        let n = self.cdf.len();
        let i = self.cdf.partition_point(|&c| c <= u).clamp(1, n - 1) - 1;
        let (c0, c1) = (self.cos_theta[i], self.cos_theta[i + 1]);
        let (p0, p1) = (self.pdf[i], self.pdf[i + 1]);
        let h = c1 - c0;
        // Mass in the interval per unit cos θ is 2π p; solve the quadratic of the
        // linear pdf for the fraction t ∈ [0,1] that holds (u − cdf_i).
        let target = (u - self.cdf[i]) / (2.0 * std::f64::consts::PI * h);
        let a = 0.5 * (p1 - p0);
        let t = if a.abs() < 1e-12 * p0.abs().max(1e-300) {
            if p0 > 0.0 { target / p0 } else { 0.5 }
        } else {
            let disc = (p0 * p0 + 4.0 * a * target).max(0.0);
            (-p0 + disc.sqrt()) / (2.0 * a)
        };
        (c0 + t.clamp(0.0, 1.0) * h).clamp(-1.0, 1.0)
    }

    /// Linear interpolation of p at cos θ.
    pub fn pdf(&self, cos_theta: f64) -> f64 {
        let n = self.cos_theta.len();
        let i = self.cos_theta.partition_point(|&c| c <= cos_theta).clamp(1, n - 1) - 1;
        let (c0, c1) = (self.cos_theta[i], self.cos_theta[i + 1]);
        let t = ((cos_theta - c0) / (c1 - c0)).clamp(0.0, 1.0);
        self.pdf[i] + t * (self.pdf[i + 1] - self.pdf[i])
    }
}
