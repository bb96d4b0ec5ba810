//! The scene file's types (docs/reference.md): plain data, unknown keys
//! refused, one variant per shape carrying its own keys.
//!
//! The TOML keys are flat (`cap.shape = "box"` beside `cap.size_mm`), so a
//! shaped table is read through its flat key set (`*Keys`, every key of
//! every shape) and converted by `TryFrom`, which refuses a shape without
//! its keys; it is written back through the same key set, so the JSON of a
//! scene (its hash, `.scene.json`, the `.spectra` provenance) keeps the
//! layout it has always had. Keys of another shape are accepted and unused
//! (`--set cap.shape=box` on a cylinder scene keeps working).
//!
//! Values are checked afterwards, by the library constructors, in
//! [`super::resolve`].

use medium::component::{DependentScattering, PhaseModel};
use medium::phosphor::{EmissionThermalShift, SizeBasis, ThermalQuenching};
use serde::{Deserialize, Serialize};
use spectra::SpectrumSpec;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    pub name: String,
    pub grid: GridSpec,
    pub source: SourceSpec,
    #[serde(default)]
    pub die: Option<DieSpec>,
    #[serde(default)]
    pub substrate: Option<SubstrateSpec>,
    pub cap: CapSpec,
    /// `[reflector]`: an optional reflector cup around the die; absent, the
    /// scene (its JSON, its hash, its tally) is what it was before the key.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reflector: Option<ReflectorSpec>,
    #[serde(default)]
    pub tally: TallySpec,
    /// The optional far-field tally; absent, the scene (its JSON, its
    /// hash, its tally) is exactly what it was before the key existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub farfield: Option<FarFieldSpec>,
    #[serde(default)]
    pub run: RunSpec,
    /// `[operating]`: the package's operating conditions; absent = 25 °C.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub operating: Option<OperatingSpec>,
}

/// `[operating]`: the conditions the package runs at.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatingSpec {
    /// Phosphor temperature, °C (the temperature of every thermal quenching).
    #[serde(default = "default_temperature_c")]
    pub temperature_c: f64,
}

fn default_temperature_c() -> f64 {
    medium::phosphor::DEFAULT_OPERATING_TEMPERATURE_C
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    pub min_nm: f64,
    pub max_nm: f64,
    pub step_nm: f64,
}

/// The emitting area on the die top.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SourceShapeSpec {
    /// `shape = "square"`, `size_mm = [w, d]`.
    Square { size_mm: [f64; 2] },
    /// `shape = "disk"`, `radius_mm`.
    Disk { radius_mm: f64 },
    /// `shape = "point"`.
    Point,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EmissionSpec {
    Lambertian,
    Collimated,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SourceKeys", into = "SourceKeys")]
pub struct SourceSpec {
    pub shape: SourceShapeSpec,
    pub emission: EmissionSpec,
    pub spectrum: SpectrumSpec,
    pub power_w: f64,
    /// `source.faces`: the emission shares of a box die's faces; absent =
    /// everything from the top.
    pub faces: Option<FacesSpec>,
}

/// `source.faces = { top = a, sides = b }`: the share of the photons from the
/// die's top face and from its four side faces together; a share left out
/// is 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FacesSpec {
    #[serde(default)]
    pub top: f64,
    #[serde(default)]
    pub sides: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
enum SourceShapeName {
    Square,
    Disk,
    Point,
}

/// `[source]` as written: every key of every shape.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SourceKeys {
    shape: SourceShapeName,
    #[serde(default)]
    size_mm: Option<[f64; 2]>,
    #[serde(default)]
    radius_mm: Option<f64>,
    emission: EmissionSpec,
    spectrum: SpectrumSpec,
    power_w: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    faces: Option<FacesSpec>,
}

impl TryFrom<SourceKeys> for SourceSpec {
    type Error = String;

    fn try_from(k: SourceKeys) -> Result<Self, String> {
        let shape = match k.shape {
            SourceShapeName::Square => SourceShapeSpec::Square {
                size_mm: k
                    .size_mm
                    .ok_or("source.shape = \"square\" needs source.size_mm = [w, d]")?,
            },
            SourceShapeName::Disk => SourceShapeSpec::Disk {
                radius_mm: k
                    .radius_mm
                    .ok_or("source.shape = \"disk\" needs source.radius_mm")?,
            },
            SourceShapeName::Point => SourceShapeSpec::Point,
        };
        Ok(SourceSpec {
            shape,
            emission: k.emission,
            spectrum: k.spectrum,
            power_w: k.power_w,
            faces: k.faces,
        })
    }
}

impl From<SourceSpec> for SourceKeys {
    fn from(s: SourceSpec) -> Self {
        let (shape, size_mm, radius_mm) = match s.shape {
            SourceShapeSpec::Square { size_mm } => (SourceShapeName::Square, Some(size_mm), None),
            SourceShapeSpec::Disk { radius_mm } => (SourceShapeName::Disk, None, Some(radius_mm)),
            SourceShapeSpec::Point => (SourceShapeName::Point, None, None),
        };
        SourceKeys {
            shape,
            size_mm,
            radius_mm,
            emission: s.emission,
            spectrum: s.spectrum,
            power_w: s.power_w,
            faces: s.faces,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DieSpec {
    pub size_mm: [f64; 2],
    /// Diffuse reflectance of the die top (spectrum allowed).
    pub reflectance: SpectrumSpec,
    /// Height of the opaque box die above the floor, mm (0: the flat die top).
    #[serde(default)]
    pub thickness_mm: Option<f64>,
}

/// `[reflector]`: a conical cup wall from z = 0 to `height_mm`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReflectorSpec {
    pub bottom_radius_mm: f64,
    pub top_radius_mm: f64,
    pub height_mm: f64,
    /// Reflectance of the wall (spectrum allowed).
    pub reflectance: SpectrumSpec,
    /// `"specular"` (mirror) or `"diffuse"` (Lambertian).
    pub finish: FinishSpec,
}

/// `reflector.finish`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FinishSpec {
    Specular,
    Diffuse,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SubstrateSpec {
    pub reflectance: SpectrumSpec,
}

/// The cap's shape and its own keys.
#[derive(Debug, Clone, PartialEq)]
pub enum CapShapeSpec {
    Cylinder {
        radius_mm: f64,
        height_mm: f64,
    },
    Dome {
        radius_mm: f64,
        height_mm: f64,
    },
    Box {
        size_mm: [f64; 3],
    },
    /// A frustum of a cone (the binder filling a reflector cup).
    Frustum {
        bottom_radius_mm: f64,
        top_radius_mm: f64,
        height_mm: f64,
    },
    /// A PLY file, relative to the scene.
    Mesh {
        file: String,
    },
}

impl CapShapeSpec {
    /// The `cap.shape` value.
    pub fn name(&self) -> &'static str {
        match self {
            CapShapeSpec::Cylinder { .. } => "cylinder",
            CapShapeSpec::Dome { .. } => "dome",
            CapShapeSpec::Box { .. } => "box",
            CapShapeSpec::Frustum { .. } => "frustum",
            CapShapeSpec::Mesh { .. } => "mesh",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "CapKeys", into = "CapKeys")]
pub struct CapSpec {
    pub shape: CapShapeSpec,
    pub gap_mm: f64,
    /// Binder refractive index (spectrum allowed).
    pub index: SpectrumSpec,
    /// Binder absorption, 1/mm (spectrum allowed).
    pub absorption_per_mm: SpectrumSpec,
    /// Mesh resolution: angular segments around the axis (cylinder, dome).
    pub segments: Option<u32>,
    /// Mesh resolution: rings (dome latitude rings, cylinder top rings).
    pub rings: Option<u32>,
    pub components: Vec<ComponentSpec>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
enum CapShapeName {
    Cylinder,
    Dome,
    Box,
    Frustum,
    Mesh,
}

/// `[cap]` as written: every key of every shape.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CapKeys {
    shape: CapShapeName,
    #[serde(default)]
    radius_mm: Option<f64>,
    #[serde(default)]
    height_mm: Option<f64>,
    #[serde(default)]
    size_mm: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    bottom_radius_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    top_radius_mm: Option<f64>,
    #[serde(default)]
    file: Option<String>,
    #[serde(default)]
    gap_mm: f64,
    index: SpectrumSpec,
    #[serde(default = "zero_spectrum")]
    absorption_per_mm: SpectrumSpec,
    #[serde(default)]
    segments: Option<u32>,
    #[serde(default)]
    rings: Option<u32>,
    #[serde(default)]
    components: Vec<ComponentSpec>,
}

impl TryFrom<CapKeys> for CapSpec {
    type Error = String;

    fn try_from(k: CapKeys) -> Result<Self, String> {
        let round = |shape: &str| -> Result<(f64, f64), String> {
            match (k.radius_mm, k.height_mm) {
                (Some(r), Some(h)) => Ok((r, h)),
                (None, _) => Err(format!("cap.shape = \"{shape}\" needs cap.radius_mm")),
                (_, None) => Err(format!("cap.shape = \"{shape}\" needs cap.height_mm")),
            }
        };
        let shape = match k.shape {
            CapShapeName::Cylinder => {
                let (radius_mm, height_mm) = round("cylinder")?;
                CapShapeSpec::Cylinder {
                    radius_mm,
                    height_mm,
                }
            }
            CapShapeName::Dome => {
                let (radius_mm, height_mm) = round("dome")?;
                CapShapeSpec::Dome {
                    radius_mm,
                    height_mm,
                }
            }
            CapShapeName::Box => CapShapeSpec::Box {
                size_mm: k
                    .size_mm
                    .ok_or("cap.shape = \"box\" needs cap.size_mm = [x, y, z]")?,
            },
            CapShapeName::Frustum => {
                let need = |v: Option<f64>, key: &str| {
                    v.ok_or_else(|| format!("cap.shape = \"frustum\" needs cap.{key}"))
                };
                CapShapeSpec::Frustum {
                    bottom_radius_mm: need(k.bottom_radius_mm, "bottom_radius_mm")?,
                    top_radius_mm: need(k.top_radius_mm, "top_radius_mm")?,
                    height_mm: need(k.height_mm, "height_mm")?,
                }
            }
            CapShapeName::Mesh => CapShapeSpec::Mesh {
                file: k
                    .file
                    .ok_or("cap.shape = \"mesh\" needs cap.file = \"cap.ply\"")?,
            },
        };
        Ok(CapSpec {
            shape,
            gap_mm: k.gap_mm,
            index: k.index,
            absorption_per_mm: k.absorption_per_mm,
            segments: k.segments,
            rings: k.rings,
            components: k.components,
        })
    }
}

impl From<CapSpec> for CapKeys {
    fn from(c: CapSpec) -> Self {
        let mut k = CapKeys {
            shape: CapShapeName::Mesh,
            radius_mm: None,
            height_mm: None,
            size_mm: None,
            bottom_radius_mm: None,
            top_radius_mm: None,
            file: None,
            gap_mm: c.gap_mm,
            index: c.index,
            absorption_per_mm: c.absorption_per_mm,
            segments: c.segments,
            rings: c.rings,
            components: c.components,
        };
        match c.shape {
            CapShapeSpec::Cylinder {
                radius_mm,
                height_mm,
            } => {
                (k.shape, k.radius_mm, k.height_mm) =
                    (CapShapeName::Cylinder, Some(radius_mm), Some(height_mm))
            }
            CapShapeSpec::Dome {
                radius_mm,
                height_mm,
            } => {
                (k.shape, k.radius_mm, k.height_mm) =
                    (CapShapeName::Dome, Some(radius_mm), Some(height_mm))
            }
            CapShapeSpec::Box { size_mm } => {
                (k.shape, k.size_mm) = (CapShapeName::Box, Some(size_mm))
            }
            CapShapeSpec::Frustum {
                bottom_radius_mm,
                top_radius_mm,
                height_mm,
            } => {
                (k.shape, k.bottom_radius_mm, k.top_radius_mm, k.height_mm) = (
                    CapShapeName::Frustum,
                    Some(bottom_radius_mm),
                    Some(top_radius_mm),
                    Some(height_mm),
                )
            }
            CapShapeSpec::Mesh { file } => (k.shape, k.file) = (CapShapeName::Mesh, Some(file)),
        }
        k
    }
}

fn zero_spectrum() -> SpectrumSpec {
    SpectrumSpec::Constant(0.0)
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum ComponentSpec {
    Particles(ParticlesSpec),
    Bulk(BulkSpec),
}

/// The size of a component's particles.
#[derive(Debug, Clone, PartialEq)]
pub enum ParticleSizeSpec {
    /// `diameter_um = d`: one size.
    Diameter { diameter_um: f64 },
    /// `size = { lognormal = { median_um, sigma } }`.
    Lognormal { median_um: f64, sigma: f64 },
    /// `size = { histogram = "file.csv" }`: CSV `diameter_um,weight` (number weights).
    Histogram { file: String },
    /// `size = { d_values = { d10_um, d50_um, d90_um, basis } }`: a datasheet's
    /// D-values, fitted by a lognormal (`medium::phosphor::lognormal_from_d_values`).
    DValues {
        d10_um: f64,
        d50_um: f64,
        d90_um: f64,
        basis: Option<SizeBasis>,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ParticlesKeys", into = "ParticlesKeys")]
pub struct ParticlesSpec {
    pub size: ParticleSizeSpec,
    /// Real part of the particle index (spectrum allowed).
    pub index: SpectrumSpec,
    /// Imaginary part k of the particle index (spectrum allowed).
    pub k: SpectrumSpec,
    pub volume_fraction: f64,
    pub fluorescence: Option<FluorescenceSpec>,
    /// Absent = `"none"`.
    pub dependent_scattering: Option<DependentScattering>,
    /// Absent = `"mie"` (tabulated).
    pub phase: Option<PhaseModel>,
}

/// `size = { … }` as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "lowercase")]
enum SizeKeys {
    Lognormal {
        median_um: f64,
        sigma: f64,
    },
    Histogram(String),
    #[serde(rename = "d_values")]
    DValues {
        d10_um: f64,
        d50_um: f64,
        d90_um: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        basis: Option<SizeBasis>,
    },
}

/// A `particles` component as written: both ways of giving the size.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ParticlesKeys {
    #[serde(default)]
    diameter_um: Option<f64>,
    #[serde(default)]
    size: Option<SizeKeys>,
    index: SpectrumSpec,
    #[serde(default = "zero_spectrum")]
    k: SpectrumSpec,
    volume_fraction: f64,
    #[serde(default)]
    fluorescence: Option<FluorescenceSpec>,
    #[serde(default)]
    dependent_scattering: Option<DependentScattering>,
    #[serde(default)]
    phase: Option<PhaseModel>,
}

impl TryFrom<ParticlesKeys> for ParticlesSpec {
    type Error = String;

    fn try_from(p: ParticlesKeys) -> Result<Self, String> {
        let size = match (p.diameter_um, p.size) {
            (Some(diameter_um), None) => ParticleSizeSpec::Diameter { diameter_um },
            (None, Some(SizeKeys::Lognormal { median_um, sigma })) => {
                ParticleSizeSpec::Lognormal { median_um, sigma }
            }
            (None, Some(SizeKeys::Histogram(file))) => ParticleSizeSpec::Histogram { file },
            (
                None,
                Some(SizeKeys::DValues {
                    d10_um,
                    d50_um,
                    d90_um,
                    basis,
                }),
            ) => ParticleSizeSpec::DValues {
                d10_um,
                d50_um,
                d90_um,
                basis,
            },
            (Some(_), Some(_)) => return Err("give either diameter_um or size, not both".into()),
            (None, None) => {
                return Err("the particle size is missing: give diameter_um = 15.0 or \
                            size = { lognormal = { median_um = 15, sigma = 0.35 } }"
                    .into())
            }
        };
        Ok(ParticlesSpec {
            size,
            index: p.index,
            k: p.k,
            volume_fraction: p.volume_fraction,
            fluorescence: p.fluorescence,
            dependent_scattering: p.dependent_scattering,
            phase: p.phase,
        })
    }
}

impl From<ParticlesSpec> for ParticlesKeys {
    fn from(p: ParticlesSpec) -> Self {
        let (diameter_um, size) = match p.size {
            ParticleSizeSpec::Diameter { diameter_um } => (Some(diameter_um), None),
            ParticleSizeSpec::Lognormal { median_um, sigma } => {
                (None, Some(SizeKeys::Lognormal { median_um, sigma }))
            }
            ParticleSizeSpec::Histogram { file } => (None, Some(SizeKeys::Histogram(file))),
            ParticleSizeSpec::DValues {
                d10_um,
                d50_um,
                d90_um,
                basis,
            } => (
                None,
                Some(SizeKeys::DValues {
                    d10_um,
                    d50_um,
                    d90_um,
                    basis,
                }),
            ),
        };
        ParticlesKeys {
            diameter_um,
            size,
            index: p.index,
            k: p.k,
            volume_fraction: p.volume_fraction,
            fluorescence: p.fluorescence,
            dependent_scattering: p.dependent_scattering,
            phase: p.phase,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BulkSpec {
    pub scattering_per_mm: SpectrumSpec,
    #[serde(default)]
    pub anisotropy: f64,
    #[serde(default = "zero_spectrum")]
    pub absorption_per_mm: SpectrumSpec,
    #[serde(default)]
    pub fluorescence: Option<FluorescenceSpec>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum FluorescenceSpec {
    Eem(EemSpec),
    Kasha(KashaSpec),
}

/// Chooses the form by its keys (`eem` → [`EemSpec`], `emission` /
/// `quantum_yield` → [`KashaSpec`]) so that an unknown or missing key is
/// named, instead of serde's "did not match any variant of untagged enum".
impl<'de> Deserialize<'de> for FluorescenceSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error;
        let value = toml::Value::deserialize(d)?;
        let Some(table) = value.as_table() else {
            return Err(D::Error::custom(format!(
                "fluorescence must be a table, {FLUORESCENCE_FORMS}; got {value}"
            )));
        };
        let msg = |e: toml::de::Error| {
            D::Error::custom(format!("fluorescence: {}", e.message().trim_end()))
        };
        if table.contains_key("eem") {
            EemSpec::deserialize(value)
                .map(FluorescenceSpec::Eem)
                .map_err(msg)
        } else if table.contains_key("emission") || table.contains_key("quantum_yield") {
            KashaSpec::deserialize(value)
                .map(FluorescenceSpec::Kasha)
                .map_err(msg)
        } else {
            let keys: Vec<&str> = table.keys().map(String::as_str).collect();
            Err(D::Error::custom(format!(
                "fluorescence has neither `eem` nor `emission` (keys given: {keys:?}); write {FLUORESCENCE_FORMS}"
            )))
        }
    }
}

const FLUORESCENCE_FORMS: &str =
    "{ eem = \"file.csv\" } or { emission = SPECTRUM, quantum_yield = 0.9 } (optional: anti_stokes = true, \
     excitation = SPECTRUM, quenching = { activation_ev = 0.35, rate = 3.0e3 })";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EemSpec {
    /// EEM CSV path: header `excitation_nm,<λ1>,…`, one row per excitation.
    pub eem: String,
    /// Allow emission below the excitation wavelength.
    #[serde(default)]
    pub anti_stokes: bool,
    /// Thermal quenching of every row's yield at `[operating] temperature_c`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quenching: Option<ThermalQuenching>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KashaSpec {
    pub emission: SpectrumSpec,
    /// Photon quantum yield (spectrum of the excitation wavelength allowed).
    pub quantum_yield: SpectrumSpec,
    #[serde(default)]
    pub anti_stokes: bool,
    /// Relative excitation spectrum: QY(λx) = QY · exc(λx) / max exc.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub excitation: Option<SpectrumSpec>,
    /// Thermal quenching at `[operating] temperature_c`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quenching: Option<ThermalQuenching>,
    /// The emission band's shift and broadening at `[operating] temperature_c`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thermal_shift: Option<EmissionThermalShift>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TallySpec {
    #[serde(default = "default_pixels")]
    pub pixels: u32,
    #[serde(default = "default_central_zone")]
    pub central_zone_mm: [f64; 2],
    #[serde(default = "default_angle_bins")]
    pub angle_bins: u32,
    /// Blocks of the spot-and-angle standard errors (`SPOTBLKS`), 0 = none;
    /// a recording choice, not part of the scene's hash.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub spot_blocks: u32,
}

fn is_zero(n: &u32) -> bool {
    *n == 0
}

impl Default for TallySpec {
    fn default() -> Self {
        Self {
            pixels: default_pixels(),
            central_zone_mm: default_central_zone(),
            angle_bins: default_angle_bins(),
            spot_blocks: 0,
        }
    }
}

fn default_pixels() -> u32 {
    128
}
fn default_central_zone() -> [f64; 2] {
    [1.0, 1.0]
}
fn default_angle_bins() -> u32 {
    18
}

/// `[farfield]`: escape directions binned over the whole sphere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FarFieldSpec {
    /// θ bin width from +z, degrees; 180 / step must be a whole number.
    #[serde(default = "default_theta_step_deg")]
    pub theta_step_deg: f64,
    /// φ bins around z over 360°; 1 folds φ (rotationally symmetric package).
    #[serde(default = "default_phi_bins")]
    pub phi_bins: u32,
}

fn default_theta_step_deg() -> f64 {
    5.0
}
fn default_phi_bins() -> u32 {
    24
}

impl FarFieldSpec {
    /// θ bins over 0–180°, or None when 180 / `theta_step_deg` is not a
    /// whole number of at least 1.
    pub fn theta_bins(&self) -> Option<usize> {
        let b = 180.0 / self.theta_step_deg;
        let r = b.round();
        (self.theta_step_deg.is_finite() && r >= 1.0 && (b - r).abs() < 1e-9 * r)
            .then_some(r as usize)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    #[serde(default = "default_photons")]
    pub photons: u64,
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// "poly" or "mono" (`tally::Mode`'s names, checked in
    /// [`super::resolve`]); absent = the default mode.
    #[serde(default)]
    pub mode: Option<String>,
    /// Scale factors `A..B:N` of the first particle component's volume
    /// fraction to reweight to (docs/physics.md §2.7; checked in [`super::resolve`]);
    /// absent = no reweighting.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reweight: Option<String>,
    /// Volume fractions of the anchor runs of a curve combined per photon,
    /// this run's among them (`--reweight-anchors`; docs/physics.md §2.7;
    /// checked in [`super::resolve`]); absent = this run alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reweight_anchors: Option<Vec<f64>>,
}

impl Default for RunSpec {
    fn default() -> Self {
        Self {
            photons: default_photons(),
            seed: default_seed(),
            mode: None,
            reweight: None,
            reweight_anchors: None,
        }
    }
}

fn default_photons() -> u64 {
    1_000_000
}
fn default_seed() -> u64 {
    1
}
