//! The scene-file form of a spectrum (SPEC §5): a number (constant), a CSV
//! path (relative to the scene file), or an inline table
//! `{ gaussian = { peak_nm, fwhm_nm, peak } }` / `{ blackbody_k = T }`.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SpectrumSpec {
    Constant(f64),
    File(String),
    Gaussian(GaussianWrapper),
    Blackbody(BlackbodyWrapper),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaussianWrapper {
    pub gaussian: GaussianSpec,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaussianSpec {
    pub peak_nm: f64,
    pub fwhm_nm: f64,
    /// Peak value; absent = 1.
    #[serde(default)]
    pub peak: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlackbodyWrapper {
    pub blackbody_k: f64,
}
