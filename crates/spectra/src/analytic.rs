//! Analytic spectra (docs/reference.md): Gaussian lines and Planck blackbodies, with
//! their exact (or converged) bin averages on a grid.

use crate::special::erf_diff;
use crate::WavelengthGrid;

/// FWHM = 2√(2 ln 2) σ.
pub const FWHM_PER_SIGMA: f64 = 2.354_820_045_030_949_3;

/// A Gaussian line f(λ) = peak · exp(−(λ − λ₀)² / (2σ²)), σ = FWHM / (2√(2 ln 2)).
///
/// Its bin average is exact through the error function:
/// ∫_a^b f dλ = peak · σ √(π/2) · [erf((b − λ₀)/(√2 σ)) − erf((a − λ₀)/(√2 σ))].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gaussian {
    /// Centre wavelength λ₀ (nm).
    pub peak_nm: f64,
    /// Full width at half maximum (nm); > 0.
    pub fwhm_nm: f64,
    /// Value at λ₀, in the unit of the spectrum it describes.
    pub peak: f64,
}

impl Gaussian {
    /// Standard deviation σ = FWHM / (2√(2 ln 2)) (nm).
    pub fn sigma_nm(&self) -> f64 {
        self.fwhm_nm / FWHM_PER_SIGMA
    }

    /// f(λ) at `lambda_nm` (nm).
    pub fn value_at(&self, lambda_nm: f64) -> f64 {
        let z = (lambda_nm - self.peak_nm) / self.sigma_nm();
        self.peak * (-0.5 * z * z).exp()
    }

    /// ∫_a^b f dλ, exact.
    pub fn integral(&self, a_nm: f64, b_nm: f64) -> f64 {
        let s = self.sigma_nm();
        let k = std::f64::consts::SQRT_2 * s;
        self.peak
            * s
            * (std::f64::consts::PI / 2.0).sqrt()
            * erf_diff((a_nm - self.peak_nm) / k, (b_nm - self.peak_nm) / k)
    }

    /// Bin averages on `grid`.
    pub fn bin_averages(&self, grid: &WavelengthGrid) -> Vec<f64> {
        let e = grid.edges_nm();
        e.windows(2)
            .map(|w| self.integral(w[0], w[1]) / (w[1] - w[0]))
            .collect()
    }
}

/// CODATA 2018 Planck constant h [J s] (exact).
pub const PLANCK_J_S: f64 = 6.626_070_15e-34;
/// Speed of light in vacuum c [m/s] (exact).
pub const LIGHT_SPEED_M_PER_S: f64 = 299_792_458.0;
/// CODATA 2018 Boltzmann constant k [J/K] (exact).
pub const BOLTZMANN_J_PER_K: f64 = 1.380_649e-23;

/// Planck's law, spectral radiance per unit wavelength
/// B_λ(λ, T) = 2hc² / λ⁵ · 1 / (exp(hc / (λ k T)) − 1)   [W sr⁻¹ m⁻² m⁻¹], λ in m.
/// Here λ is given in nm; the result is in W sr⁻¹ m⁻² nm⁻¹.
pub fn planck_radiance_w_per_sr_m2_nm(lambda_nm: f64, temperature_k: f64) -> f64 {
    let l = lambda_nm * 1e-9;
    let c2 = PLANCK_J_S * LIGHT_SPEED_M_PER_S / BOLTZMANN_J_PER_K; // m K
    let c1 = 2.0 * PLANCK_J_S * LIGHT_SPEED_M_PER_S * LIGHT_SPEED_M_PER_S;
    c1 / l.powi(5) / (c2 / (l * temperature_k)).exp_m1() * 1e-9
}

/// Reference wavelength of the blackbody normalisation.
pub const BLACKBODY_NORM_NM: f64 = 560.0;

/// A blackbody of temperature T, **normalised to 1 at 560 nm**:
/// f(λ) = B_λ(λ, T) / B_λ(560 nm, T). The normalisation does not depend on
/// the grid, so the same scene key gives the same spectrum on any grid (the
/// convention of CIE illuminant A, which is 100 at 560 nm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blackbody {
    /// Temperature T (K); > 0.
    pub temperature_k: f64,
}

/// 5-point Gauss–Legendre nodes and weights on [−1, 1].
const GL5: [(f64, f64); 5] = [
    (0.0, 0.568_888_888_888_888_9),
    (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
    (0.906_179_845_938_664, 0.236_926_885_056_189_1),
];

/// ∫_a^b f by composite 5-point Gauss–Legendre with panels ≤ 1 nm (for smooth f,
/// error ~ f⁽¹⁰⁾ h¹⁰: rounding-level for Planck and CMF-like curves).
pub(crate) fn integrate_smooth(f: impl Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    if b <= a {
        return 0.0;
    }
    let panels = ((b - a).ceil() as usize).max(1);
    let h = (b - a) / panels as f64;
    let mut s = 0.0;
    for p in 0..panels {
        let mid = a + (p as f64 + 0.5) * h;
        for (x, w) in GL5 {
            s += w * f(mid + 0.5 * h * x);
        }
    }
    s * 0.5 * h
}

impl Blackbody {
    /// B_λ(λ, T) / B_λ(560 nm, T) at `lambda_nm` (nm): dimensionless, 1 at 560 nm.
    pub fn value_at(&self, lambda_nm: f64) -> f64 {
        planck_radiance_w_per_sr_m2_nm(lambda_nm, self.temperature_k)
            / planck_radiance_w_per_sr_m2_nm(BLACKBODY_NORM_NM, self.temperature_k)
    }

    /// Bin averages on `grid` (Gauss–Legendre, converged to rounding).
    pub fn bin_averages(&self, grid: &WavelengthGrid) -> Vec<f64> {
        let e = grid.edges_nm();
        e.windows(2)
            .map(|w| integrate_smooth(|l| self.value_at(l), w[0], w[1]) / (w[1] - w[0]))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fine midpoint-rule integral (10⁴ panels per bin).
    fn fine(f: impl Fn(f64) -> f64, a: f64, b: f64) -> f64 {
        let n = 10_000;
        let h = (b - a) / n as f64;
        (0..n).map(|k| f(a + (k as f64 + 0.5) * h)).sum::<f64>() * h
    }

    #[test]
    fn gaussian_bin_integration_matches_fine_numeric_integration() {
        let g = Gaussian {
            peak_nm: 450.0,
            fwhm_nm: 20.0,
            peak: 2.5,
        };
        let grid = WavelengthGrid::uniform(380.0, 780.0, 5.0).unwrap();
        let avg = g.bin_averages(&grid);
        let e = grid.edges_nm();
        for i in 0..grid.len() {
            let num = fine(|l| g.value_at(l), e[i], e[i + 1]) / (e[i + 1] - e[i]);
            // midpoint rule error ≤ h²/24 · max|f''| · (relative) ~ 1e-9 of the peak
            assert!(
                (avg[i] - num).abs() <= 1e-9 * g.peak + 1e-7 * num.abs(),
                "bin {i}: {} vs {num}",
                avg[i]
            );
        }
        // total: the whole line is inside the grid, ∫ = peak σ √(2π)
        let total: f64 = avg
            .iter()
            .zip(grid.bin_widths_nm())
            .map(|(a, w)| a * w)
            .sum();
        let exact = g.peak * g.sigma_nm() * (2.0 * std::f64::consts::PI).sqrt();
        assert!((total / exact - 1.0).abs() < 1e-12, "{total} vs {exact}");
        // a narrow line (FWHM 0.5 nm) inside one 5 nm bin keeps all its power there
        let n = Gaussian {
            peak_nm: 451.0,
            fwhm_nm: 0.5,
            peak: 1.0,
        };
        let a = n.bin_averages(&grid);
        let w = grid.bin_widths_nm();
        let area = n.peak * n.sigma_nm() * (2.0 * std::f64::consts::PI).sqrt();
        assert!((a[14] * w[14] / area - 1.0).abs() < 1e-12);
    }

    #[test]
    fn blackbody_is_one_at_560_and_bins_converge() {
        let b = Blackbody {
            temperature_k: 2856.0,
        };
        assert!((b.value_at(560.0) - 1.0).abs() < 1e-15);
        // CIE illuminant A (2856 K; CIE 15:2004 formula uses c2 = 1.435e-2 m K) at 380 nm
        // is 9.7951 relative to 100 at 560 nm; with CODATA c2 the ratio differs by ~0.5 %.
        assert!((b.value_at(380.0) * 100.0 / 9.7951 - 1.0).abs() < 0.01);
        let grid = WavelengthGrid::uniform(380.0, 780.0, 10.0).unwrap();
        let avg = b.bin_averages(&grid);
        let e = grid.edges_nm();
        for i in 0..grid.len() {
            let num = fine(|l| b.value_at(l), e[i], e[i + 1]) / (e[i + 1] - e[i]);
            assert!((avg[i] / num - 1.0).abs() < 1e-9, "bin {i}");
        }
    }
}
