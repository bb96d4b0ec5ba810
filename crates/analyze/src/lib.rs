//! # analyze — from tallies to answers
//!
//! Colour metrics of the light leaving the cap (linear sRGB, CIE xy, CCT,
//! Duv, the paper's deviation from white d) with standard errors by batch
//! means, spectral images, the spot shape, concentration curves, optima and a
//! noise-aware one-dimensional search.
//!
//! - [`metrics`]: a [`tally::Tally`] → [`metrics::Analysis`] (every
//!   `metrics.json` key of docs/reference.md plus images, spectra and the angular table);
//!   `metrics::Metrics` is the document, written and read back typed;
//! - [`farfield`]: the far-field section → intensity and colour per (θ, φ)
//!   bin, colour over angle, `angle.*`;
//! - [`spot_errors`]: the spot blocks section → standard errors of the
//!   spot figures and of the polar-angle table (delete-one-block jackknife);
//! - [`stats`]: batch means, the delta method, binomial errors;
//! - [`image`]: the top-face images and the spot-shape measures (finding 2);
//! - [`fit`]: the optimum of d from weighted quadratic fits of the smooth
//!   R, G, B (d itself is V-shaped), delta method and bootstrap;
//! - [`curve`]: the concentration curve of a reweighted tally (one run,
//!   every concentration of a range) and its optimum;
//! - [`search`]: golden-section search with common random numbers;
//! - [`root2`]: two equations in two unknowns (Newton–Broyden) with common
//!   random numbers: two concentrations to a target chromaticity;
//! - [`numfmt`]: numbers rounded to their standard errors;
//! - [`synthetic`]: tallies with known answers, for tests and examples;
//! - [`output`]: the **only** module that touches files (metrics.json, CSV,
//!   OpenEXR, PNG, SVG; all written atomically).
//!
//! Architecture invariant: reads tallies through the `tally` crate and
//! never depends on `trace` (the transport); `crates/cli/tests/architecture.rs`
//! checks it.

#![warn(missing_docs)]

mod cie;
pub mod curve;
pub mod farfield;
pub mod fit;
pub mod image;
pub mod metrics;
pub mod numfmt;
pub mod output;
pub mod root2;
pub mod search;
pub mod spot_errors;
pub mod stats;
pub mod synthetic;

pub use metrics::{analyze, Analysis};

/// Errors of the analyze crate.
#[derive(Debug, thiserror::Error)]
pub enum AnalyzeError {
    /// The tally is internally inconsistent (array lengths, zero photons, …).
    #[error("tally is not usable: {0}")]
    BadTally(String),
    /// A colorimetric computation failed (e.g. CCT far from the locus).
    #[error("colorimetry: {0}")]
    Color(String),
    /// Not enough data for a fit or statistic.
    #[error("{0}")]
    Insufficient(String),
    /// Reading or writing a file (only in [`output`]).
    #[error("{path}: {msg}")]
    Io {
        /// The file or directory.
        path: String,
        /// The operating system's error.
        msg: String,
    },
}
