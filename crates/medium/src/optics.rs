//! [`OpticalData`]: every optical quantity of a scene on its grid — what the
//! `.spectra` file holds (docs/reference.md) and what `trace` consumes — and the
//! `.spectra` byte format ([`encode`], [`decode`]).
//!
//! The medium helper owns this module: the types below are the contract with
//! `trace` and may grow, but their meaning must not change.
//!
//! # Format
//! A `.spectra` file (format version [`FORMAT_VERSION`]) is, in order:
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `STOKESSP` (ASCII) |
//! | 4 | format version, u32 little-endian |
//! | 8 | body length L in bytes, u64 little-endian |
//! | 32 | SHA-256 of the body |
//! | L | body: [postcard 1.x](https://postcard.jamesmunns.com/wire-format) encoding of [`SpectraFile`] |
//!
//! [`SpectraFile`] = [`Provenance`] (producer name and version, scene name,
//! the resolved scene as JSON, the optical part of the scene as canonical
//! JSON and its SHA-256) followed by the [`OpticalData`]. Nothing may
//! follow the body. A reader checks magic, version, length and checksum
//! before decoding, so a foreign, truncated or corrupt file is refused with
//! a [`FormatError`], never misread.
//!
//! `optical_scene_json` is every scene key the optical data is computed
//! from (the grid, every spectrum, the components without their volume
//! fractions, which `trace` applies), written by the CLI with object keys
//! sorted and no whitespace; `optical_scene_sha256` is SHA-256 of those
//! bytes. `trace` recomputes both from the scene it is given and refuses a
//! file made for another scene, naming the keys that differ.
//!
//! Version 1 (before the optical scene was recorded) is refused with a
//! message to re-run `stokes spectra`.

use serde::{Deserialize, Serialize};
use spectra::WavelengthGrid;

use crate::phase::PhaseFunction;
use crate::MediumError;

/// The resolved optical data of one scene on its common grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OpticalData {
    /// The common wavelength grid; every vector here has one value per bin.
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
    /// The component's scattering and absorption per bin.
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
        /// Scattering cross-section per particle per bin, mm².
        sigma_sca_mm2: Vec<f64>,
        /// Absorption cross-section per particle per bin, mm².
        sigma_abs_mm2: Vec<f64>,
        /// Number-weighted mean particle volume V̄, mm³.
        mean_particle_volume_mm3: f64,
        /// Volume fraction f ∈ [0, 1).
        volume_fraction: f64,
        /// Some(f0) when the cross-sections include the Percus–Yevick
        /// structure factor computed at volume fraction f0: they are then
        /// valid only at f0 (see [`ComponentOptics::set_volume_fraction`]).
        #[serde(default)]
        structure_factor_volume_fraction: Option<f64>,
    },
    /// Given coefficients (1/mm).
    Bulk {
        /// Scattering coefficient μ_s per bin, 1/mm.
        mu_s_per_mm: Vec<f64>,
        /// Absorption coefficient μ_a per bin, 1/mm.
        mu_a_per_mm: Vec<f64>,
    },
}

/// Fluorescent re-emission of absorbed photons (physics §2.5).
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
            Extinction::Particles {
                sigma_sca_mm2,
                mean_particle_volume_mm3,
                volume_fraction,
                ..
            } => {
                let n = volume_fraction / mean_particle_volume_mm3;
                sigma_sca_mm2.iter().map(|s| n * s).collect()
            }
            Extinction::Bulk { mu_s_per_mm, .. } => mu_s_per_mm.clone(),
        }
    }

    /// Absorption coefficient per bin, 1/mm.
    pub fn mu_a_per_mm(&self) -> Vec<f64> {
        match self {
            Extinction::Particles {
                sigma_abs_mm2,
                mean_particle_volume_mm3,
                volume_fraction,
                ..
            } => {
                let n = volume_fraction / mean_particle_volume_mm3;
                sigma_abs_mm2.iter().map(|s| n * s).collect()
            }
            Extinction::Bulk { mu_a_per_mm, .. } => mu_a_per_mm.clone(),
        }
    }
}

impl ComponentOptics {
    /// Sets the volume fraction f of a `particles` component: N = f / V̄ is
    /// rescaled, the per-particle cross-sections stay. Refused for `bulk`
    /// components and when the cross-sections include the Percus–Yevick
    /// structure factor computed at another fraction (S(q) depends on f).
    pub fn set_volume_fraction(&mut self, f: f64) -> Result<(), MediumError> {
        crate::component::check_volume_fraction(f)
            .map_err(|e| MediumError::Invalid(format!("{}: volume fraction {e}", self.label)))?;
        match &mut self.extinction {
            Extinction::Particles {
                volume_fraction,
                structure_factor_volume_fraction,
                ..
            } => {
                if let Some(f0) = *structure_factor_volume_fraction {
                    if (f - f0).abs() > 1e-9 {
                        return Err(MediumError::Invalid(format!(
                            "{}: its scattering includes the Percus–Yevick structure factor computed at volume \
                             fraction {f0}, which is not valid at {f}; re-run `stokes spectra SCENE --concentration {f}` \
                             to compute the optical data at that concentration",
                            self.label
                        )));
                    }
                }
                *volume_fraction = f;
                Ok(())
            }
            Extinction::Bulk { .. } => Err(MediumError::Invalid(format!(
                "{}: a bulk component has given coefficients and no volume fraction",
                self.label
            ))),
        }
    }
}

/// Magic bytes at the start of a `.spectra` file.
pub const MAGIC: &[u8; 8] = b"STOKESSP";
/// Version of the `.spectra` layout written by [`encode`].
pub const FORMAT_VERSION: u32 = 2;
const HEADER_LEN: usize = 8 + 4 + 8 + 32;

/// Where a `.spectra` file came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// e.g. "stokes 0.1.0".
    pub producer: String,
    /// The scene's `name`.
    pub scene_name: String,
    /// The scene after `--set`/`--concentration`, as JSON.
    pub scene_json: String,
    /// The optical part of that scene as canonical JSON (see `# Format`).
    pub optical_scene_json: String,
    /// SHA-256 of `optical_scene_json`.
    pub optical_scene_sha256: [u8; 32],
}

impl Provenance {
    /// SHA-256 of the canonical optical scene JSON (the
    /// `optical_scene_sha256` of a file made from it).
    pub fn optical_hash(optical_scene_json: &str) -> [u8; 32] {
        sha256(optical_scene_json.as_bytes())
    }
}

/// The body of a `.spectra` file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpectraFile {
    /// Where the data came from.
    pub provenance: Provenance,
    /// The optical data.
    pub optics: OpticalData,
}

/// Why bytes are not a readable `.spectra` file.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// The bytes do not start with the magic `STOKESSP`.
    #[error("not a stokes .spectra file (it does not start with `STOKESSP`)")]
    BadMagic,
    /// A format version other than the one this build reads ([`FORMAT_VERSION`]).
    #[error("written in .spectra format version {found}, this stokes reads version {FORMAT_VERSION}; re-run `stokes spectra` with this version")]
    UnsupportedVersion {
        /// The file's format version.
        found: u32,
    },
    /// Fewer bytes than the header promises.
    #[error("truncated: {got} bytes where the header promises {expected}; the file was cut short, re-run `stokes spectra`")]
    Truncated {
        /// The length the header promises, bytes.
        expected: u64,
        /// The length actually there, bytes.
        got: u64,
    },
    /// Bytes left over after the body.
    #[error(
        "{extra} unexpected bytes after the body; the file is corrupt, re-run `stokes spectra`"
    )]
    TrailingBytes {
        /// Bytes after the body.
        extra: u64,
    },
    /// The body's SHA-256 does not match the header's.
    #[error("checksum mismatch: the file is corrupt, re-run `stokes spectra`")]
    Checksum,
    /// The body does not decode as a [`SpectraFile`] (the decoder's message).
    #[error("the body does not decode ({0}); the file is corrupt or from an incompatible build, re-run `stokes spectra`")]
    Body(String),
}

fn sha256(bytes: &[u8]) -> [u8; 32] {
    use sha2::Digest;
    sha2::Sha256::digest(bytes).into()
}

/// Encodes a `.spectra` file (see the module's `# Format`).
pub fn encode(file: &SpectraFile) -> Vec<u8> {
    let body = postcard::to_stdvec(file).expect("postcard encoding of plain data cannot fail");
    let mut out = Vec::with_capacity(HEADER_LEN + body.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(&sha256(&body));
    out.extend_from_slice(&body);
    out
}

/// Decodes a `.spectra` file, checking magic, version, length and checksum.
pub fn decode(bytes: &[u8]) -> Result<SpectraFile, FormatError> {
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        return Err(FormatError::BadMagic);
    }
    if bytes.len() < HEADER_LEN {
        return Err(FormatError::Truncated {
            expected: HEADER_LEN as u64,
            got: bytes.len() as u64,
        });
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
    if version != FORMAT_VERSION {
        return Err(FormatError::UnsupportedVersion { found: version });
    }
    let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap());
    let expected = (HEADER_LEN as u64).saturating_add(len);
    let got = bytes.len() as u64;
    if got < expected {
        return Err(FormatError::Truncated { expected, got });
    }
    if got > expected {
        return Err(FormatError::TrailingBytes {
            extra: got - expected,
        });
    }
    let body = &bytes[HEADER_LEN..];
    if sha256(body) != bytes[20..52] {
        return Err(FormatError::Checksum);
    }
    // The grid deserialises through its validating constructor.
    postcard::from_bytes(body).map_err(|e| match e {
        postcard::Error::SerdeDeCustom => {
            grid_problem(body).unwrap_or(FormatError::Body(e.to_string()))
        }
        e => FormatError::Body(e.to_string()),
    })
}

/// Why the grid of a body was refused. postcard drops the message of a
/// refusal inside a `Deserialize` (its `SerdeDeCustom` carries none), so the
/// grid, the body's first table after the provenance, is read again raw and
/// handed to the constructor for its message.
fn grid_problem(body: &[u8]) -> Option<FormatError> {
    let ((_, centers_nm), _): ((Provenance, Vec<f64>), _) = postcard::take_from_bytes(body).ok()?;
    let e = WavelengthGrid::from_centers(centers_nm).err()?;
    Some(FormatError::Body(format!("its wavelength grid: {e}")))
}

/// Decodes a `.spectra` file and returns only its optical data.
pub fn decode_optics(bytes: &[u8]) -> Result<OpticalData, FormatError> {
    decode(bytes).map(|f| f.optics)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_version_1_file_is_refused_with_the_fix() {
        // Version 1 had no recorded optical scene: its bytes are refused by
        // version before the body is decoded.
        let mut b = Vec::new();
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&1u32.to_le_bytes());
        b.extend_from_slice(&0u64.to_le_bytes());
        b.extend_from_slice(&sha256(&[]));
        let e = decode(&b).unwrap_err().to_string();
        assert!(
            e.contains("version 1") && e.contains("re-run `stokes spectra`"),
            "{e}"
        );
    }

    #[test]
    fn the_optical_hash_is_sha256_of_the_json() {
        let h = Provenance::optical_hash("{}");
        assert_eq!(h, sha256(b"{}"));
        assert_ne!(h, Provenance::optical_hash("{ }"));
    }
}
