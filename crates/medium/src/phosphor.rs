//! Phosphor data as vendors give it (physics "Phosphors from datasheets"):
//! a relative excitation spectrum shaping the quantum yield, thermal
//! quenching at the operating temperature, and particle sizes from D-values.
//!
//! - Excitation: QY(λx) = QY · exc(λx) / max exc — the absorbed light the
//!   excitation spectrum does not turn into emission becomes heat.
//! - Thermal quenching (Struck–Fonger, one-barrier Arrhenius form):
//!   QY(T) = QY / (1 + rate · exp(−E_a / (k_B T))), T in kelvin.
//! - Emission at temperature (optional): the band shifts by s·ΔT nm and
//!   widens by the factor β = 1 + b·ΔT about its mean wavelength λ̄, ΔT =
//!   T − T_ref: e_T(λ) = e(λ̄ + (λ − λ̄ − s·ΔT)/β) / β (see
//!   [`EmissionThermalShift`]).
//! - D-values (D10, D50, D90, volume- or number-weighted): the lognormal
//!   whose quantiles they are, fitted by least squares in ln d (see
//!   [`lognormal_from_d_values`]).

use serde::{Deserialize, Serialize};

use spectra::WavelengthGrid;

use crate::fluorescence::MAX_UNCOVERED_ABSORPTION;
use crate::size::SizeDistribution;
use crate::MediumError;

/// Boltzmann constant, eV/K (CODATA 2018, exact: 1.380649e-23 J/K / e).
pub const BOLTZMANN_EV_PER_K: f64 = 8.617_333_262e-5;
/// 0 °C in kelvin.
pub const ZERO_CELSIUS_K: f64 = 273.15;
/// The operating temperature when a scene gives none, °C.
pub const DEFAULT_OPERATING_TEMPERATURE_C: f64 = 25.0;

/// The standard normal quantile at 0.9 (D90; D10 is its negative).
pub const Z_90: f64 = 1.281_551_565_545;

/// Thermal quenching of a phosphor's quantum yield (scene key
/// `fluorescence.quenching = { activation_ev, rate }`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermalQuenching {
    /// Activation energy of the non-radiative path E_a, eV (> 0).
    pub activation_ev: f64,
    /// Ratio of the non-radiative attempt rate to the radiative rate (≥ 0).
    pub rate: f64,
}

impl ThermalQuenching {
    /// Checks the parameters; `key` names the scene key in messages.
    pub fn validate(&self, key: &str) -> Result<(), MediumError> {
        let bad = |message: String| {
            Err(MediumError::Key {
                key: key.to_string(),
                message,
            })
        };
        if !(self.activation_ev.is_finite() && self.activation_ev > 0.0) {
            return bad(format!(
                "activation_ev = {} must be a positive energy in eV (Ce:YAG ≈ 0.3–0.4 eV)",
                self.activation_ev
            ));
        }
        if !(self.rate.is_finite() && self.rate >= 0.0) {
            return bad(format!(
                "rate = {} must be a finite ratio ≥ 0 (0 = no quenching)",
                self.rate
            ));
        }
        Ok(())
    }

    /// QY(T) / QY = 1 / (1 + rate · exp(−E_a / (k_B T))) at `temperature_k` > 0.
    pub fn factor(&self, temperature_k: f64) -> f64 {
        1.0 / (1.0 + self.rate * (-self.activation_ev / (BOLTZMANN_EV_PER_K * temperature_k)).exp())
    }
}

/// The operating temperature in kelvin from °C; below absolute zero (or not
/// a number) is refused, naming `key`.
pub fn operating_temperature_k(temperature_c: f64, key: &str) -> Result<f64, MediumError> {
    let t = temperature_c + ZERO_CELSIUS_K;
    if !(temperature_c.is_finite() && t > 0.0) {
        return Err(MediumError::Key {
            key: key.to_string(),
            message: format!(
                "{temperature_c} °C is {t} K, at or below absolute zero; give a temperature above −273.15 °C \
                 (a package runs at 25–150 °C)"
            ),
        });
    }
    Ok(t)
}

/// The shift and broadening of an emission band with temperature (scene key
/// `fluorescence.thermal_shift = { shift_nm_per_k, broadening_per_k,
/// reference_c }`): the given emission is the band at `reference_c`; at T
/// it is moved by s·ΔT and stretched by β = 1 + b·ΔT about its mean
/// wavelength λ̄ (photon-weighted, at the reference), ΔT = T − T_ref:
/// e_T(λ) = e(λ̄ + (λ − λ̄ − s·ΔT)/β) / β, which keeps its photon integral.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmissionThermalShift {
    /// Shift of the band per kelvin, nm/K (positive: to the red).
    pub shift_nm_per_k: f64,
    /// Relative broadening per kelvin, 1/K (β = 1 + b·ΔT); default 0.
    #[serde(default)]
    pub broadening_per_k: f64,
    /// The temperature at which the given emission was measured, °C; default 25.
    #[serde(default = "default_reference_c")]
    pub reference_c: f64,
}

fn default_reference_c() -> f64 {
    DEFAULT_OPERATING_TEMPERATURE_C
}

/// The largest |shift| per kelvin accepted, nm/K (garnets and nitrides
/// shift by a few hundredths of a nm per kelvin).
pub const MAX_SHIFT_NM_PER_K: f64 = 1.0;

impl EmissionThermalShift {
    /// The shift s·ΔT (nm) and stretch β at `temperature_k`; refused (naming
    /// `key`) for parameters that are not finite, a |shift| above
    /// [`MAX_SHIFT_NM_PER_K`], a reference below absolute zero, or a band
    /// that would shrink to β ≤ 0.1.
    pub fn at(&self, temperature_k: f64, key: &str) -> Result<(f64, f64), MediumError> {
        let bad = |message: String| {
            Err(MediumError::Key {
                key: key.to_string(),
                message,
            })
        };
        if !(self.shift_nm_per_k.is_finite() && self.shift_nm_per_k.abs() <= MAX_SHIFT_NM_PER_K) {
            return bad(format!(
                "shift_nm_per_k = {} must be a shift within ±{MAX_SHIFT_NM_PER_K} nm/K \
                 (Ce:YAG moves by a few hundredths of a nm per kelvin)",
                self.shift_nm_per_k
            ));
        }
        if !self.broadening_per_k.is_finite() {
            return bad(format!(
                "broadening_per_k = {} must be a finite relative broadening per kelvin",
                self.broadening_per_k
            ));
        }
        let reference_k = operating_temperature_k(self.reference_c, &format!("{key}.reference_c"))?;
        let dt = temperature_k - reference_k;
        let stretch = 1.0 + self.broadening_per_k * dt;
        if !(stretch > 0.1) {
            return bad(format!(
                "broadening_per_k = {} shrinks the band to {stretch:.3} of its width at {:.1} K \
                 (ΔT = {dt:.1} K); give a smaller broadening",
                self.broadening_per_k, temperature_k
            ));
        }
        Ok((self.shift_nm_per_k * dt, stretch))
    }

    /// The grid on which the bin averages of the reference emission are
    /// β × the bin averages of the emission at T on `grid`: its centres are
    /// λ̄ + (λ_i − λ̄ − s·ΔT)/β (an affine image of `grid`, so its bin edges
    /// are the images of the grid's). `mean_nm` is λ̄.
    pub fn reference_grid(
        &self,
        grid: &WavelengthGrid,
        mean_nm: f64,
        temperature_k: f64,
        key: &str,
    ) -> Result<WavelengthGrid, MediumError> {
        let (shift_nm, stretch) = self.at(temperature_k, key)?;
        let centres = grid
            .centers_nm()
            .iter()
            .map(|l| mean_nm + (l - mean_nm - shift_nm) / stretch)
            .collect();
        WavelengthGrid::from_centers(centres).map_err(|e| MediumError::Key {
            key: key.to_string(),
            message: format!(
                "the shifted band reaches outside the wavelengths stokes handles ({e}); \
                 give a smaller shift_nm_per_k or broadening_per_k"
            ),
        })
    }
}

/// The photon-weighted mean wavelength of bin averages `values` on `grid`,
/// nm (None for a spectrum that is zero).
pub fn mean_wavelength_nm(values: &[f64], grid: &WavelengthGrid) -> Option<f64> {
    let w = grid.bin_widths_nm();
    let (mut n, mut nl) = (0.0, 0.0);
    for ((v, dw), l) in values.iter().zip(&w).zip(grid.centers_nm()) {
        n += v * dw;
        nl += v * dw * l;
    }
    (n > 0.0).then(|| nl / n)
}

/// The relative excitation efficiency per bin, exc(k) / max exc, from the
/// excitation spectrum's bin averages (any scale). Refused when it is zero
/// everywhere, or zero in bins holding more than
/// [`MAX_UNCOVERED_ABSORPTION`] of the component's `absorption` (an
/// excitation spectrum that does not cover the absorption band turns that
/// light silently into heat: a data error, not a phosphor).
pub fn excitation_efficiency(
    excitation: &[f64],
    absorption: &[f64],
    grid_centers_nm: &[f64],
    key: &str,
) -> Result<Vec<f64>, MediumError> {
    let bad = |message: String| {
        Err(MediumError::Key {
            key: key.to_string(),
            message,
        })
    };
    let max = excitation.iter().cloned().fold(0.0, f64::max);
    if excitation.iter().any(|e| !(e.is_finite() && *e >= 0.0)) {
        return bad("the excitation spectrum must be finite and ≥ 0".into());
    }
    if !(max > 0.0) {
        return bad("the excitation spectrum is zero over the whole grid".into());
    }
    let total: f64 = absorption.iter().map(|a| a.max(0.0)).sum();
    let uncovered: Vec<usize> = (0..excitation.len())
        .filter(|&k| excitation[k] <= 0.0 && absorption[k] > 0.0)
        .collect();
    let lost: f64 = uncovered.iter().map(|&k| absorption[k]).sum();
    if total > 0.0 && lost > MAX_UNCOVERED_ABSORPTION * total {
        let (a, b) = (
            grid_centers_nm[uncovered[0]],
            grid_centers_nm[*uncovered.last().expect("not empty")],
        );
        return bad(format!(
            "the excitation spectrum is zero at {a}–{b} nm where the phosphor absorbs ({:.2} % of its absorption): \
             that light would all become heat; extend the excitation spectrum over the absorption band \
             (vendors measure both over the same range), or drop `excitation`",
            100.0 * lost / total
        ));
    }
    Ok(excitation.iter().map(|e| e / max).collect())
}

/// Whether D-values are of the volume (mass) distribution, as laser
/// diffraction reports them, or of the number distribution.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SizeBasis {
    #[default]
    /// D-values of the volume (mass) distribution (laser diffraction); the default.
    Volume,
    /// D-values of the number distribution.
    Number,
}

/// The lognormal number distribution whose D10, D50, D90 (µm, of the
/// `basis` distribution) are given: ln D_p = μ + σ z_p with z = ∓1.2816, 0
/// fitted by least squares, μ = mean of the three ln D, σ = (ln D90 − ln
/// D10) / (2 z_90). A volume-weighted lognormal of median d_v has the
/// number median d_v · exp(−3σ²) and the same σ (Hatch–Choate). Refused
/// unless 0 < D10 < D50 < D90.
pub fn lognormal_from_d_values(
    d10_um: f64,
    d50_um: f64,
    d90_um: f64,
    basis: SizeBasis,
    key: &str,
) -> Result<SizeDistribution, MediumError> {
    let bad = |message: String| {
        Err(MediumError::Key {
            key: key.to_string(),
            message,
        })
    };
    for (name, d) in [("d10_um", d10_um), ("d50_um", d50_um), ("d90_um", d90_um)] {
        if !(d.is_finite() && d > 0.0) {
            return bad(format!("{name} = {d} must be a positive diameter in µm"));
        }
    }
    if !(d10_um < d50_um && d50_um < d90_um) {
        return bad(format!(
            "D-values out of order (d10_um = {d10_um}, d50_um = {d50_um}, d90_um = {d90_um}): \
             10 % of the particles are below D10, half below D50, 90 % below D90, so D10 < D50 < D90"
        ));
    }
    let (l10, l50, l90) = (d10_um.ln(), d50_um.ln(), d90_um.ln());
    let sigma = (l90 - l10) / (2.0 * Z_90);
    let mu = (l10 + l50 + l90) / 3.0;
    let median_um = match basis {
        SizeBasis::Number => mu.exp(),
        SizeBasis::Volume => (mu - 3.0 * sigma * sigma).exp(),
    };
    let size = SizeDistribution::Lognormal { median_um, sigma };
    size.validate(key)?;
    Ok(size)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bin averages of a Gaussian band on the reference grid, over β,
    /// are exactly those of the Gaussian moved by s·ΔT and widened by β
    /// about λ̄ (peak λ̄ + β(λ₀ − λ̄) + s·ΔT, FWHM β·w, peak value / β), and
    /// the shifted band's mean wavelength moves by s·ΔT.
    #[test]
    fn a_shifted_broadened_gaussian_is_the_gaussian_moved_and_widened() {
        use spectra::analytic::Gaussian;
        let grid = WavelengthGrid::uniform(380.0, 780.0, 5.0).unwrap();
        let band = Gaussian {
            peak_nm: 560.0,
            fwhm_nm: 110.0,
            peak: 1.0,
        };
        let averages = |g: &Gaussian, on: &WavelengthGrid| -> Vec<f64> {
            on.edges_nm()
                .windows(2)
                .map(|w| g.integral(w[0], w[1]) / (w[1] - w[0]))
                .collect()
        };
        let reference = averages(&band, &grid);
        let mean = mean_wavelength_nm(&reference, &grid).unwrap();
        let shift = EmissionThermalShift {
            shift_nm_per_k: 0.04,
            broadening_per_k: 5e-4,
            reference_c: 25.0,
        };
        let t = operating_temperature_k(150.0, "t").unwrap();
        let (ds, beta) = shift.at(t, "k").unwrap();
        assert!((ds - 5.0).abs() < 1e-12 && (beta - 1.0625).abs() < 1e-12);
        let on_ref = shift.reference_grid(&grid, mean, t, "k").unwrap();
        let hot: Vec<f64> = averages(&band, &on_ref).iter().map(|v| v / beta).collect();
        let expected = averages(
            &Gaussian {
                peak_nm: mean + beta * (560.0 - mean) + ds,
                fwhm_nm: beta * 110.0,
                peak: 1.0 / beta,
            },
            &grid,
        );
        for (i, (a, b)) in hot.iter().zip(&expected).enumerate() {
            assert!((a - b).abs() < 1e-12, "bin {i}: {a} vs {b}");
        }
        // Without broadening, the band's mean moves by the shift alone
        // (up to what the grid's ends cut off of its tails: < 0.01 nm for this band).
        let pure = EmissionThermalShift {
            broadening_per_k: 0.0,
            ..shift
        };
        let g2 = pure.reference_grid(&grid, mean, t, "k").unwrap();
        let moved = mean_wavelength_nm(&averages(&band, &g2), &grid).unwrap();
        assert!((moved - mean - 5.0).abs() < 0.01, "{moved} vs {mean} + 5");
        // At the reference temperature nothing changes.
        let same = shift
            .reference_grid(
                &grid,
                mean,
                operating_temperature_k(25.0, "t").unwrap(),
                "k",
            )
            .unwrap();
        assert_eq!(same.centers_nm(), grid.centers_nm());
    }

    #[test]
    fn bad_thermal_shifts_name_the_key() {
        let t = operating_temperature_k(150.0, "t").unwrap();
        for (s, b, r, needle) in [
            (2.0, 0.0, 25.0, "shift_nm_per_k"),
            (f64::NAN, 0.0, 25.0, "shift_nm_per_k"),
            (0.05, -0.01, 25.0, "broadening_per_k"),
            (0.05, f64::INFINITY, 25.0, "broadening_per_k"),
            (0.05, 0.0, -300.0, "reference_c"),
        ] {
            let e = EmissionThermalShift {
                shift_nm_per_k: s,
                broadening_per_k: b,
                reference_c: r,
            }
            .at(t, "cap.components[0].fluorescence.thermal_shift")
            .unwrap_err()
            .to_string();
            assert!(
                e.contains("cap.components[0].fluorescence.thermal_shift"),
                "{e}"
            );
            assert!(e.contains(needle), "{needle}: {e}");
        }
    }

    /// The formula at five temperatures, with the exponent evaluated by hand
    /// from k_B.
    #[test]
    fn quenching_follows_struck_fonger_at_five_temperatures() {
        let q = ThermalQuenching {
            activation_ev: 0.35,
            rate: 3.0e3,
        };
        q.validate("q").unwrap();
        for t_c in [-40.0, 25.0, 85.0, 150.0, 250.0] {
            let t = operating_temperature_k(t_c, "t").unwrap();
            let expect = 1.0 / (1.0 + 3.0e3 * (-0.35 / (8.617_333_262e-5 * (t_c + 273.15))).exp());
            assert!((q.factor(t) - expect).abs() < 1e-15, "{t_c} °C");
        }
        // monotone falling, 1 at 0 K's limit, 1/(1+rate) at infinite T
        assert!(q.factor(1.0) > 1.0 - 1e-12);
        assert!((q.factor(1e12) - 1.0 / 3001.0).abs() < 1e-9);
        assert!(q.factor(423.15) < q.factor(298.15));
        // at 25 °C this phosphor keeps 99.64 %, at 150 °C 83.09 %
        assert!(
            (q.factor(298.15) - 0.99637).abs() < 1e-4,
            "{}",
            q.factor(298.15)
        );
        assert!(
            (q.factor(423.15) - 0.8309).abs() < 1e-4,
            "{}",
            q.factor(423.15)
        );
    }

    #[test]
    fn bad_quenching_and_temperature_name_the_key() {
        let e = ThermalQuenching {
            activation_ev: -0.1,
            rate: 1.0,
        }
        .validate("cap.components[0].fluorescence.quenching")
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("quenching") && e.contains("activation_ev"),
            "{e}"
        );
        let e = operating_temperature_k(-300.0, "operating.temperature_c")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("operating.temperature_c") && e.contains("absolute zero"),
            "{e}"
        );
    }

    #[test]
    fn excitation_is_relative_and_must_cover_the_absorption() {
        let c = [400.0, 450.0, 500.0, 550.0];
        let w =
            excitation_efficiency(&[1.0, 4.0, 2.0, 0.0], &[1.0, 1.0, 1.0, 0.0], &c, "k").unwrap();
        assert_eq!(w, vec![0.25, 1.0, 0.5, 0.0]);
        let e = excitation_efficiency(
            &[0.0, 4.0, 2.0, 0.0],
            &[1.0, 1.0, 1.0, 0.0],
            &c,
            "k.excitation",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("k.excitation") && e.contains("400–400 nm"),
            "{e}"
        );
        assert!(excitation_efficiency(&[0.0; 4], &[1.0; 4], &c, "k").is_err());
    }

    #[test]
    fn d_values_give_the_lognormal_they_are_quantiles_of() {
        // A number lognormal of median 15 µm, σ = 0.35: its quantiles come back.
        let (m, s) = (15.0f64, 0.35f64);
        let d = |z: f64| m * (s * z).exp();
        let size =
            lognormal_from_d_values(d(-Z_90), d(0.0), d(Z_90), SizeBasis::Number, "k").unwrap();
        let SizeDistribution::Lognormal { median_um, sigma } = size else {
            panic!()
        };
        assert!((median_um - 15.0).abs() < 1e-12 && (sigma - 0.35).abs() < 1e-12);
        // Volume D-values: the number median is exp(−3σ²) smaller.
        let size =
            lognormal_from_d_values(d(-Z_90), d(0.0), d(Z_90), SizeBasis::Volume, "k").unwrap();
        let SizeDistribution::Lognormal { median_um, .. } = size else {
            panic!()
        };
        assert!((median_um - 15.0 * (-3.0 * 0.35f64 * 0.35).exp()).abs() < 1e-12);
        let e = lognormal_from_d_values(
            20.0,
            15.0,
            25.0,
            SizeBasis::Volume,
            "cap.components[0].size",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("cap.components[0].size") && e.contains("D10 < D50 < D90"),
            "{e}"
        );
    }
}
