//! # spectra — the wavelength grid every optical quantity of stokes lives on
//!
//! Every spectrum (sources, indices, absorption, emission, reflectance, the
//! CIE colour-matching functions) is converted onto one [`WavelengthGrid`]
//! before any photon is traced (SPEC §2.1). A grid is a list of bin centres
//! λ_i; bin i spans from the midpoint with its left neighbour to the midpoint
//! with its right neighbour, so its width is Δλ_i = (λ_{i+1} − λ_{i−1})/2 and
//! the two end bins are half bins. The grid therefore covers exactly
//! [λ_0, λ_{n−1}].
//!
//! Resampling integrates a spectral density over each bin (a box filter), so
//! a narrow LED line keeps its power on a coarse grid.
//!
//! Architecture invariant: this crate does no I/O except in [`io`], which
//! reads spectrum CSV files and names the file and line in every error.

pub mod grid;
pub mod spec;

pub use grid::WavelengthGrid;
pub use spec::SpectrumSpec;

/// Errors of the spectra crate. Each names the thing that was wrong and, where
/// there is one, the file and line.
#[derive(Debug, thiserror::Error)]
pub enum SpectraError {
    #[error("invalid wavelength grid: {0}")]
    InvalidGrid(String),
    #[error("invalid spectrum: {0}")]
    InvalidSpectrum(String),
}
