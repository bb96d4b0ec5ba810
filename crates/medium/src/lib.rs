//! # medium — what a cap material does to light, per wavelength bin
//!
//! Mie theory for spheres, size distributions, dependent scattering, phase
//! functions and their samplers, bulk components, fluorescence (Kasha or a
//! full excitation–emission matrix) and [`OpticalData`], the resolved optical
//! description of a scene on its wavelength grid that the `spectra` stage
//! writes and the `trace` stage reads (physics §2.5).
//!
//! Module map:
//! - [`mie`]: Mie coefficients, efficiencies, amplitudes (Wiscombe 1979);
//! - [`size`]: monodisperse, lognormal and histogram size distributions;
//! - [`dense`]: the Percus–Yevick hard-sphere structure factor;
//! - [`phase`]: phase functions, adaptive Mie tables, exact inverse-CDF sampling;
//! - [`table`]: piecewise-linear table operations: the one linear-piece
//!   inversion every table sampler uses, resampling onto common nodes;
//! - [`component`]: `particles` and `bulk` components → [`ComponentOptics`];
//! - [`fluorescence`]: Kasha emission and EEM tables → [`Fluorescence`];
//! - [`phosphor`]: datasheet phosphor data: relative excitation, thermal
//!   quenching at the operating temperature, lognormal sizes from D-values;
//! - [`optics`]: the contract types and the `.spectra` byte format;
//! - [`build`]: the optics builder, a scene's spectra on its grid → [`OpticalData`].
//!
//! Architecture invariant: physics only — values in, values out, no paths.
//! Parsers take text plus the name of its file (for messages), never a path.
//! Encoding [`OpticalData`] to and from bytes lives in [`optics`].

#![warn(missing_docs)]

pub mod build;
pub mod complex;
pub mod component;
pub mod dense;
pub mod fluorescence;
pub mod mie;
pub mod optics;
pub mod phase;
pub mod phosphor;
pub mod size;
pub mod table;

pub use optics::{ComponentOptics, Extinction, Fluorescence, OpticalData};
pub use phase::PhaseFunction;

/// Errors of the medium crate.
#[derive(Debug, thiserror::Error)]
pub enum MediumError {
    /// Optical input that breaks a physical rule (Mie domain, volume fraction, …); the message says
    /// which.
    #[error("invalid medium: {0}")]
    Invalid(String),
    /// A spectrum could not be resolved (see [`spectra::SpectraError`]).
    #[error(transparent)]
    Spectra(#[from] spectra::SpectraError),
    /// A value in a data file (EEM, size histogram): file, 1-based line, what and the fix.
    #[error("{file}:{line}: {message}")]
    Data {
        /// The data file's name.
        file: String,
        /// The offending line, 1-based.
        line: usize,
        /// What is wrong and how to fix it.
        message: String,
    },
    /// A scene key with a bad value: the dotted key, what and the fix.
    #[error("{key}: {message}")]
    Key {
        /// The dotted scene key, e.g. `cap.components[0].volume_fraction`.
        key: String,
        /// What is wrong and how to fix it.
        message: String,
    },
}
