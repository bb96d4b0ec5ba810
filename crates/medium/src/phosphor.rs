//! Phosphor data as vendors give it (physics "Phosphors from datasheets"):
//! a relative excitation spectrum shaping the quantum yield, thermal
//! quenching at the operating temperature, and particle sizes from D-values.
//!
//! - Excitation: QY(λx) = QY · exc(λx) / max exc — the absorbed light the
//!   excitation spectrum does not turn into emission becomes heat.
//! - Thermal quenching (Struck–Fonger, one-barrier Arrhenius form):
//!   QY(T) = QY / (1 + rate · exp(−E_a / (k_B T))), T in kelvin.
//! - D-values (D10, D50, D90, volume- or number-weighted): the lognormal
//!   whose quantiles they are, fitted by least squares in ln d (see
//!   [`lognormal_from_d_values`]).

use serde::{Deserialize, Serialize};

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
