//! Particle size distributions and their quadrature.
//!
//! Ensemble quantities are number-weighted (physics §2.5): with number weights
//! w_i (Σ w_i = 1) at diameters d_i,
//! ⟨σ⟩ = Σ w_i σ(d_i), V̄ = Σ w_i π d_i³/6, and N = f / V̄;
//! the ensemble phase function is weighted by each size's scattering,
//! p(θ) = Σ w_i σ_sca,i p_i(θ) / Σ w_i σ_sca,i (not a plain average of p_i).
//!
//! Lognormal (median d_m, σ of ln d): number density ∝ exp(−(ln d − ln d_m)²/2σ²)
//! in ln d, **truncated at ±4σ** and integrated by the trapezoid rule on 33
//! nodes (spectrally accurate for this smooth integrand). The truncation
//! drops 6e-5 of the particles; since V̄ and every cross-section use the same
//! nodes, the model is a consistent truncated lognormal (its V̄ is 0.16 %
//! below the untruncated one at σ = 0.35). The truncation keeps the largest
//! Mie size parameter, and so the cost, bounded.
//!
//! Histogram: a CSV `diameter_um,weight` (header required, diameters
//! strictly increasing, weights ≥ 0 = relative numbers of particles).

use crate::MediumError;

/// Particle diameters of a `particles` component (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub enum SizeDistribution {
    /// Every particle of one diameter.
    Monodisperse {
        /// Diameter, µm.
        diameter_um: f64,
    },
    /// A lognormal number distribution, truncated at ±4σ.
    Lognormal {
        /// Median diameter d_m, µm.
        median_um: f64,
        /// Standard deviation σ of ln d (dimensionless).
        sigma: f64,
    },
    /// A histogram read from a CSV.
    Histogram {
        /// Diameters, µm, strictly increasing.
        diameter_um: Vec<f64>,
        /// Relative numbers of particles at each diameter (≥ 0, positive sum).
        weight: Vec<f64>,
    },
}

/// Number of lognormal quadrature nodes.
pub const LOGNORMAL_NODES: usize = 33;
/// Lognormal truncation in units of σ.
pub const LOGNORMAL_HALF_WIDTH: f64 = 4.0;

impl SizeDistribution {
    /// Checks the parameters (`key` names the scene key in messages).
    pub fn validate(&self, key: &str) -> Result<(), MediumError> {
        let bad = |m: String| {
            Err(MediumError::Key {
                key: key.to_string(),
                message: m,
            })
        };
        match self {
            SizeDistribution::Monodisperse { diameter_um } => {
                if !(diameter_um.is_finite() && *diameter_um > 0.0) {
                    return bad(format!(
                        "diameter_um must be a positive number of micrometres (got {diameter_um})"
                    ));
                }
            }
            SizeDistribution::Lognormal { median_um, sigma } => {
                if !(median_um.is_finite() && *median_um > 0.0) {
                    return bad(format!(
                        "lognormal median_um must be positive (got {median_um})"
                    ));
                }
                if !(sigma.is_finite() && *sigma >= 0.0 && *sigma <= 1.5) {
                    return bad(format!(
                        "lognormal sigma (of ln d) must be in [0, 1.5] (got {sigma})"
                    ));
                }
            }
            SizeDistribution::Histogram {
                diameter_um,
                weight,
            } => {
                if diameter_um.is_empty() || diameter_um.len() != weight.len() {
                    return bad("the size histogram is empty".into());
                }
                if weight.iter().sum::<f64>() <= 0.0 {
                    return bad("the size histogram weights sum to zero".into());
                }
            }
        }
        Ok(())
    }

    /// Quadrature nodes (diameter µm, number weight), weights summing to 1.
    pub fn nodes(&self) -> Vec<(f64, f64)> {
        match self {
            SizeDistribution::Monodisperse { diameter_um } => vec![(*diameter_um, 1.0)],
            SizeDistribution::Lognormal { median_um, sigma } => {
                if *sigma == 0.0 {
                    return vec![(*median_um, 1.0)];
                }
                let n = LOGNORMAL_NODES;
                let mut v: Vec<(f64, f64)> = (0..n)
                    .map(|i| {
                        let t = LOGNORMAL_HALF_WIDTH * (-1.0 + 2.0 * i as f64 / (n - 1) as f64);
                        let w = (-0.5 * t * t).exp() * if i == 0 || i == n - 1 { 0.5 } else { 1.0 };
                        (median_um * (sigma * t).exp(), w)
                    })
                    .collect();
                let s: f64 = v.iter().map(|p| p.1).sum();
                for p in v.iter_mut() {
                    p.1 /= s;
                }
                v
            }
            SizeDistribution::Histogram {
                diameter_um,
                weight,
            } => {
                let s: f64 = weight.iter().sum();
                diameter_um
                    .iter()
                    .zip(weight)
                    .filter(|(_, w)| **w > 0.0)
                    .map(|(d, w)| (*d, w / s))
                    .collect()
            }
        }
    }

    /// Mean particle volume V̄ = Σ w_i π d_i³/6 in mm³.
    pub fn mean_volume_mm3(&self) -> f64 {
        self.nodes()
            .iter()
            .map(|(d, w)| w * std::f64::consts::PI / 6.0 * (d * 1e-3).powi(3))
            .sum()
    }

    /// The diameter that sets the angular resolution of an ensemble phase
    /// table: the largest, or for a lognormal the one at +2σ (larger sizes
    /// carry little of the scattering; adaptive refinement still resolves them).
    pub fn resolution_diameter_um(&self) -> f64 {
        match self {
            SizeDistribution::Lognormal { median_um, sigma } => median_um * (2.0 * sigma).exp(),
            _ => self.nodes().iter().map(|p| p.0).fold(0.0, f64::max),
        }
    }

    /// Volume-equivalent mean diameter (6 V̄/π)^{1/3} in µm (used for S(q) of a distribution).
    pub fn volume_mean_diameter_um(&self) -> f64 {
        (6.0 * self.mean_volume_mm3() / std::f64::consts::PI).cbrt() * 1e3
    }

    /// Parses a size histogram CSV (`diameter_um,weight`); `file` names it in errors.
    ///
    /// # Format
    /// Text, comma-separated, first non-comment line the header
    /// `diameter_um,weight`; then one `diameter,weight` row per line; lines
    /// starting with `#` and blank lines are ignored. Diameters in µm,
    /// strictly increasing and positive; weights are relative particle
    /// numbers (not volumes), finite and ≥ 0.
    pub fn parse_histogram(text: &str, file: &str) -> Result<Self, MediumError> {
        let err = |line: usize, m: String| MediumError::Data {
            file: file.to_string(),
            line,
            message: m,
        };
        let mut lines = text.lines().enumerate().filter(|(_, l)| {
            let t = l.trim();
            !t.is_empty() && !t.starts_with('#')
        });
        let Some((hl, header)) = lines.next() else {
            return Err(err(
                1,
                "empty file; expected a header `diameter_um,weight`".into(),
            ));
        };
        let h: Vec<&str> = header.split(',').map(str::trim).collect();
        if h != ["diameter_um", "weight"] {
            return Err(err(
                hl + 1,
                format!(
                    "header must be `diameter_um,weight` (got `{}`)",
                    spectra::io::excerpt(header.trim())
                ),
            ));
        }
        let (mut d, mut w) = (Vec::new(), Vec::new());
        for (ln, line) in lines {
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            if f.len() != 2 {
                return Err(err(
                    ln + 1,
                    format!("expected 2 values `diameter_um,weight`, got {}", f.len()),
                ));
            }
            let parse = |s: &str, what: &str| -> Result<f64, MediumError> {
                let v: f64 = s.parse().map_err(|_| {
                    err(
                        ln + 1,
                        format!("{what} `{}` is not a number", spectra::io::excerpt(s)),
                    )
                })?;
                if !v.is_finite() {
                    return Err(err(
                        ln + 1,
                        format!("{what} `{}` is not finite", spectra::io::excerpt(s)),
                    ));
                }
                Ok(v)
            };
            let di = parse(f[0], "diameter_um")?;
            let wi = parse(f[1], "weight")?;
            if di <= 0.0 {
                return Err(err(
                    ln + 1,
                    format!("diameter_um must be positive (got {di})"),
                ));
            }
            if wi < 0.0 {
                return Err(err(ln + 1, format!("weight must be ≥ 0 (got {wi})")));
            }
            if let Some(&last) = d.last() {
                if di <= last {
                    return Err(err(
                        ln + 1,
                        format!("diameters must strictly increase: {di} follows {last}"),
                    ));
                }
            }
            d.push(di);
            w.push(wi);
        }
        if d.is_empty() || w.iter().sum::<f64>() <= 0.0 {
            return Err(err(
                hl + 1,
                "the histogram has no row with a positive weight".into(),
            ));
        }
        Ok(SizeDistribution::Histogram {
            diameter_um: d,
            weight: w,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lognormal_moments_match_closed_form() {
        let s = SizeDistribution::Lognormal {
            median_um: 15.0,
            sigma: 0.35,
        };
        // Untruncated ⟨V⟩ = π/6 d_m³ e^{9σ²/2}; truncation at ±4σ removes the
        // volume-weighted tail beyond 4σ − 3σ² /σ = 2.95σ: a factor Φ(2.95) ≈ 0.9984.
        let exact = std::f64::consts::PI / 6.0 * (15e-3f64).powi(3) * (4.5 * 0.35f64 * 0.35).exp();
        let ratio = s.mean_volume_mm3() / exact;
        assert!((ratio - 0.9984).abs() < 3e-4, "ratio {ratio}");
        let w: f64 = s.nodes().iter().map(|p| p.1).sum();
        assert!((w - 1.0).abs() < 1e-14);
    }

    #[test]
    fn histogram_errors_name_the_line() {
        let e = SizeDistribution::parse_histogram("diameter_um,weight\n10,1\n9,1\n", "h.csv")
            .unwrap_err();
        assert!(e.to_string().starts_with("h.csv:3:"), "{e}");
        let e =
            SizeDistribution::parse_histogram("diameter_um,weight\n10,-1\n", "h.csv").unwrap_err();
        assert!(e.to_string().contains("h.csv:2:"), "{e}");
        let h =
            SizeDistribution::parse_histogram("# sizes\ndiameter_um,weight\n10,1\n20,3\n", "h.csv")
                .unwrap();
        assert_eq!(h.nodes(), vec![(10.0, 0.25), (20.0, 0.75)]);
    }
}
