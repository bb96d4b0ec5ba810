//! Unit conversions on a grid: spectral density ↔ power per bin, photon
//! number ↔ radiant energy (physics §2.1: a packet carries power per bin,
//! P_i = φ(λ_i) Δλ_i).

use crate::analytic::{LIGHT_SPEED_M_PER_S, PLANCK_J_S};
use crate::WavelengthGrid;

/// Photon energy E = h c / λ in joules (CODATA 2018 h and c, both exact).
pub fn photon_energy_j(lambda_nm: f64) -> f64 {
    PLANCK_J_S * LIGHT_SPEED_M_PER_S / (lambda_nm * 1e-9)
}

/// Density per nm (bin averages) → quantity per bin: P_i = φ_i · Δλ_i.
///
/// All functions here panic if the slice length differs from the grid's
/// (a programming error, not bad input).
pub fn density_to_per_bin(grid: &WavelengthGrid, density_per_nm: &[f64]) -> Vec<f64> {
    assert_eq!(
        density_per_nm.len(),
        grid.len(),
        "density length must equal the grid length"
    );
    density_per_nm
        .iter()
        .zip(grid.bin_widths_nm())
        .map(|(d, w)| d * w)
        .collect()
}

/// Quantity per bin → density per nm: φ_i = P_i / Δλ_i.
pub fn per_bin_to_density(grid: &WavelengthGrid, per_bin: &[f64]) -> Vec<f64> {
    assert_eq!(
        per_bin.len(),
        grid.len(),
        "per-bin length must equal the grid length"
    );
    per_bin
        .iter()
        .zip(grid.bin_widths_nm())
        .map(|(p, w)| p / w)
        .collect()
}

/// Radiant power per bin (W) → photon rate per bin (photons/s): N_i = P_i / E(λ_i),
/// each bin's photons taken at its centre wavelength.
pub fn power_to_photons(grid: &WavelengthGrid, power_w_per_bin: &[f64]) -> Vec<f64> {
    assert_eq!(power_w_per_bin.len(), grid.len());
    power_w_per_bin
        .iter()
        .zip(grid.centers_nm())
        .map(|(p, &l)| p / photon_energy_j(l))
        .collect()
}

/// Photon rate per bin (photons/s) → radiant power per bin (W): P_i = N_i E(λ_i).
pub fn photons_to_power(grid: &WavelengthGrid, photons_per_bin: &[f64]) -> Vec<f64> {
    assert_eq!(photons_per_bin.len(), grid.len());
    photons_per_bin
        .iter()
        .zip(grid.centers_nm())
        .map(|(n, &l)| n * photon_energy_j(l))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn photon_energy_at_500_nm() {
        // hc = 1.98644586e-25 J m → 3.97289e-19 J at 500 nm (2.4797 eV)
        let e = photon_energy_j(500.0);
        assert!((e - 3.972_891_714_297_857e-19).abs() < 1e-30);
        assert!((e / 1.602_176_634e-19 - 2.479_683_969).abs() < 1e-8);
    }

    #[test]
    fn conversions_round_trip() {
        let g = WavelengthGrid::uniform(400.0, 700.0, 10.0).unwrap();
        let d: Vec<f64> = (0..g.len()).map(|i| 1.0 + i as f64).collect();
        let p = density_to_per_bin(&g, &d);
        assert_eq!(p[0], 5.0);
        assert_eq!(p[1], 20.0);
        let back = per_bin_to_density(&g, &p);
        assert!(back.iter().zip(&d).all(|(a, b)| (a - b).abs() < 1e-12));
        let n = power_to_photons(&g, &p);
        let p2 = photons_to_power(&g, &n);
        assert!(p2.iter().zip(&p).all(|(a, b)| (a / b - 1.0).abs() < 1e-14));
    }
}
