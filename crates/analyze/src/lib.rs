//! # analyze — from tallies to answers
//!
//! Colour metrics of the light leaving the cap (linear sRGB, CIE xy, CCT,
//! Duv, the paper's deviation from white d) with standard errors by batch
//! means, spectral images, concentration curves and optima.
//!
//! Architecture invariant: uses `trace::tally` (the format) only, never the
//! transport.
