//! # medium — what a cap material does to light, per wavelength bin
//!
//! Mie theory for spheres, size distributions, dependent scattering, phase
//! functions and their samplers, bulk components, fluorescence (Kasha or a
//! full excitation–emission matrix) and [`OpticalData`], the resolved optical
//! description of a scene on its wavelength grid that the `spectra` stage
//! writes and the `trace` stage reads (SPEC §2.5).
//!
//! Architecture invariant: physics only — values in, values out, no paths.
//! Encoding [`OpticalData`] to and from bytes lives in [`optics`].

pub mod optics;
pub mod phase;

pub use optics::{ComponentOptics, Extinction, Fluorescence, OpticalData};
pub use phase::PhaseFunction;

/// Errors of the medium crate.
#[derive(Debug, thiserror::Error)]
pub enum MediumError {
    #[error("invalid medium: {0}")]
    Invalid(String),
    #[error(transparent)]
    Spectra(#[from] spectra::SpectraError),
}
