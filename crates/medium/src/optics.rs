//! [`OpticalData`]: every optical quantity of a scene on its grid — what the
//! `.spectra` file holds (SPEC §4) and what `trace` consumes.
//!
//! The medium helper owns this module: the types below are the contract with
//! `trace` and may grow, but their meaning must not change.

use serde::{Deserialize, Serialize};
use spectra::WavelengthGrid;

use crate::phase::PhaseFunction;

/// The resolved optical data of one scene on its common grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OpticalData {
    pub grid: WavelengthGrid,
    /// Source photon-number distribution over the bins, summing to 1.
    pub source_photon_pdf: Vec<f64>,
    /// Mean photon energy of the source in joules (converts photons to watts).
    pub source_mean_photon_energy_j: f64,
    /// Diffuse reflectance of the die top per bin (0 where there is no die).
    pub die_reflectance: Vec<f64>,
    /// Diffuse reflectance of the substrate plane per bin; None = no substrate.
    pub substrate_reflectance: Option<Vec<f64>>,
    /// Real refractive index of the binder per bin.
    pub cap_index: Vec<f64>,
    /// Absorption coefficient of the binder per bin, 1/mm.
    pub cap_absorption_per_mm: Vec<f64>,
    /// The components suspended in the binder, in scene order.
    pub components: Vec<ComponentOptics>,
}

/// One component of the cap medium (`particles` or `bulk`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComponentOptics {
    /// "particles" or "bulk", plus its position in the scene, for messages.
    pub label: String,
    pub extinction: Extinction,
    /// Phase function of elastic scattering, one per grid bin.
    pub phase: Vec<PhaseFunction>,
    /// Re-emission of what this component absorbs; None = absorption is heat.
    pub fluorescence: Option<Fluorescence>,
}

/// How a component's coefficients are obtained per bin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Extinction {
    /// Particles: per-particle cross-sections (number-weighted over the size
    /// distribution); μ = N σ with N = f / mean particle volume.
    Particles {
        sigma_sca_mm2: Vec<f64>,
        sigma_abs_mm2: Vec<f64>,
        mean_particle_volume_mm3: f64,
        volume_fraction: f64,
    },
    /// Given coefficients (1/mm).
    Bulk {
        mu_s_per_mm: Vec<f64>,
        mu_a_per_mm: Vec<f64>,
    },
}

/// Fluorescent re-emission of absorbed photons (SPEC §2.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fluorescence {
    /// Photon quantum yield QY(k) of excitation bin k.
    pub quantum_yield: Vec<f64>,
    /// Row-major n × n matrix: entry (k, m) is the probability that a photon
    /// re-emitted after absorption in bin k is emitted in bin m. Each row
    /// with QY(k) > 0 sums to 1.
    pub emission_pdf: Vec<f64>,
}

impl Extinction {
    /// Scattering coefficient per bin, 1/mm.
    pub fn mu_s_per_mm(&self) -> Vec<f64> {
        match self {
            Extinction::Particles { sigma_sca_mm2, mean_particle_volume_mm3, volume_fraction, .. } => {
                let n = volume_fraction / mean_particle_volume_mm3;
                sigma_sca_mm2.iter().map(|s| n * s).collect()
            }
            Extinction::Bulk { mu_s_per_mm, .. } => mu_s_per_mm.clone(),
        }
    }

    /// Absorption coefficient per bin, 1/mm.
    pub fn mu_a_per_mm(&self) -> Vec<f64> {
        match self {
            Extinction::Particles { sigma_abs_mm2, mean_particle_volume_mm3, volume_fraction, .. } => {
                let n = volume_fraction / mean_particle_volume_mm3;
                sigma_abs_mm2.iter().map(|s| n * s).collect()
            }
            Extinction::Bulk { mu_a_per_mm, .. } => mu_a_per_mm.clone(),
        }
    }
}
