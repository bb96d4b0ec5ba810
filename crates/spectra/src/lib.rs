//! # spectra — the wavelength grid every optical quantity of stokes lives on
//!
//! Every spectrum (sources, indices, absorption, emission, reflectance, the
//! CIE colour-matching functions) is converted onto one [`WavelengthGrid`]
//! before any photon is traced (physics §2.1). A grid is a list of bin centres
//! λ_i; bin i spans from the midpoint with its left neighbour to the midpoint
//! with its right neighbour, so its width is Δλ_i = (λ_{i+1} − λ_{i−1})/2 and
//! the two end bins are half bins. The grid therefore covers exactly
//! [λ_0, λ_{n−1}].
//!
//! Resampling integrates a spectral density over each bin (a box filter), so
//! a narrow LED line keeps its power on a coarse grid: [`Tabulated`] holds a
//! piecewise-linear spectrum and integrates it exactly; [`analytic`] holds
//! Gaussian lines (exact through erf) and blackbodies. A scene's spectrum
//! ([`SpectrumSpec`]) is turned into bin averages by
//! [`SpectrumSpec::resolve`] under [`ValueRules`].
//!
//! [`color`] holds the CIE colorimetry (XYZ, chromaticity, CCT/Duv, CIE 13.3 CRI,
//! ANSI/IES TM-30 Rf/Rg,
//! luminous efficacy, sRGB, the deviation from white d), built on CIE tables
//! embedded in the binary.
//!
//! # Code map
//! - [`grid`]: [`WavelengthGrid`], bins and their widths;
//! - [`tabulated`], [`analytic`]: piecewise-linear and analytic spectra,
//!   integrated exactly over bins;
//! - [`spec`]: [`SpectrumSpec`] (a scene's spectrum) resolved under [`ValueRules`];
//! - [`io`]: the one input reader and spectrum CSV parsing;
//! - [`color`]: CIE colorimetry, CCT/Duv, CRI, TM-30, sRGB, d;
//! - [`units`]: photons ↔ watts; [`special`]: erf and friends.
//!
//! Architecture invariant: this crate does no I/O except in [`io`], which
//! reads spectrum CSV files and names the file and line in every error.

#![warn(missing_docs)]

use std::path::PathBuf;

pub mod analytic;
pub mod color;
pub mod grid;
pub mod io;
pub mod spec;
pub mod special;
pub mod tabulated;
pub mod units;

pub use grid::WavelengthGrid;
pub use spec::{Coverage, Resolved, SpectrumSpec, ValueRules};
pub use tabulated::Tabulated;
pub use units::{
    density_to_per_bin, per_bin_to_density, photon_energy_j, photons_to_power, power_to_photons,
};

/// Errors of the spectra crate. Each names the thing that was wrong and, where
/// there is one, the file and line.
#[derive(Debug, thiserror::Error)]
pub enum SpectraError {
    /// A wavelength grid that cannot be built (too few, unordered, non-finite or
    /// too many wavelengths).
    #[error("invalid wavelength grid: {0}")]
    InvalidGrid(String),
    /// Spectrum data or a scene spectrum that breaks its rules (lengths, ordering,
    /// sign, range).
    #[error("invalid spectrum: {0}")]
    InvalidSpectrum(String),
    /// A spectrum CSV could not be read.
    #[error("cannot read {}: {error}", file.display())]
    Io {
        /// The file that could not be read.
        file: PathBuf,
        /// The underlying I/O error.
        error: std::io::Error,
    },
    /// An input file that is not a readable regular file of a sane size
    /// (see `io::read_input_file`).
    #[error("{}: {message}", file.display())]
    Input {
        /// The file that was refused.
        file: PathBuf,
        /// Why it was refused (not a regular file, too large, unreadable).
        message: String,
    },
    /// A spectrum CSV is malformed at a line (1-based).
    #[error("{}:{line}: {message}", file.display())]
    Csv {
        /// The CSV file.
        file: PathBuf,
        /// The offending line, 1-based.
        line: usize,
        /// What is wrong on that line.
        message: String,
    },
    /// A tabulated spectrum does not span the grid.
    #[error(
        "{}: the data cover {data_min_nm}–{data_max_nm} nm but the grid needs {grid_min_nm}–{grid_max_nm} nm \
         (missing: {missing}); refused, nothing was extrapolated. Fix: extend the file to cover the grid, \
         or narrow [grid] min_nm/max_nm",
        file.display()
    )]
    Coverage {
        /// The CSV file whose data fall short.
        file: PathBuf,
        /// Shortest wavelength in the file (nm).
        data_min_nm: f64,
        /// Longest wavelength in the file (nm).
        data_max_nm: f64,
        /// First bin centre of the grid (nm).
        grid_min_nm: f64,
        /// Last bin centre of the grid (nm).
        grid_max_nm: f64,
        /// The uncovered ranges, e.g. `380–400 nm and 760–780 nm`.
        missing: String,
    },
    /// An error in the spectrum of one scene key (e.g. `cap.components[0].k`).
    #[error("{key}: {inner}")]
    Key {
        /// The scene key, e.g. `cap.components[0].k`.
        key: String,
        /// The error in that key's spectrum.
        inner: Box<SpectraError>,
    },
    /// A colorimetric computation is outside its domain.
    #[error("colorimetry: {0}")]
    Color(String),
}

impl SpectraError {
    /// Wrap this error with the scene key it belongs to.
    pub fn with_key(self, key: &str) -> Self {
        SpectraError::Key {
            key: key.to_string(),
            inner: Box::new(self),
        }
    }
}
