//! The scene file (SPEC §5): TOML → `--set` / `--concentration` overrides →
//! [`SceneSpec`] (plain structs, unknown keys refused). Converting the spec
//! into validated physics types is each stage's job (`cmd/*.rs`), using the
//! library crates' constructors.
//!
//! These keys are a contract with scripts outside the project: add keys,
//! never change the meaning of one.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use spectra::SpectrumSpec;

/// Scene-reading options shared by every subcommand that reads a scene.
#[derive(Debug, Clone, clap::Args)]
pub struct SceneArgs {
    /// The scene file (TOML, SPEC §5).
    pub scene: PathBuf,
    /// Override a scene key: `--set cap.height_mm=0.3` (dotted path; array
    /// elements by index, e.g. `cap.components.0.volume_fraction=0.1`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Volume fraction of the first `particles` component (0.12 = 12 %).
    #[arg(long, value_name = "F")]
    pub concentration: Option<f64>,
}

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
    #[serde(default)]
    pub tally: TallySpec,
    #[serde(default)]
    pub run: RunSpec,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    pub min_nm: f64,
    pub max_nm: f64,
    pub step_nm: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SourceShapeSpec {
    Square,
    Disk,
    Point,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EmissionSpec {
    Lambertian,
    Collimated,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceSpec {
    pub shape: SourceShapeSpec,
    /// square: [w, d] in mm.
    #[serde(default)]
    pub size_mm: Option<[f64; 2]>,
    /// disk: radius in mm.
    #[serde(default)]
    pub radius_mm: Option<f64>,
    pub emission: EmissionSpec,
    pub spectrum: SpectrumSpec,
    pub power_w: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DieSpec {
    pub size_mm: [f64; 2],
    /// Diffuse reflectance of the die top (spectrum allowed).
    pub reflectance: SpectrumSpec,
    /// Die thickness below z = 0, mm (only drawn in the mesh).
    #[serde(default)]
    pub thickness_mm: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SubstrateSpec {
    pub reflectance: SpectrumSpec,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CapShapeSpec {
    Cylinder,
    Dome,
    Box,
    Mesh,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CapSpec {
    pub shape: CapShapeSpec,
    #[serde(default)]
    pub radius_mm: Option<f64>,
    #[serde(default)]
    pub height_mm: Option<f64>,
    /// box: [x, y, z] in mm.
    #[serde(default)]
    pub size_mm: Option<[f64; 3]>,
    /// mesh: a PLY file, relative to the scene.
    #[serde(default)]
    pub file: Option<String>,
    #[serde(default)]
    pub gap_mm: f64,
    /// Binder refractive index (spectrum allowed).
    pub index: SpectrumSpec,
    /// Binder absorption, 1/mm (spectrum allowed).
    #[serde(default = "zero_spectrum")]
    pub absorption_per_mm: SpectrumSpec,
    /// Mesh resolution: angular segments around the axis (cylinder, dome).
    #[serde(default)]
    pub segments: Option<u32>,
    /// Mesh resolution: rings (dome latitude rings, cylinder top rings).
    #[serde(default)]
    pub rings: Option<u32>,
    #[serde(default)]
    pub components: Vec<ComponentSpec>,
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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesSpec {
    #[serde(default)]
    pub diameter_um: Option<f64>,
    #[serde(default)]
    pub size: Option<SizeSpec>,
    /// Real part of the particle index (spectrum allowed).
    pub index: SpectrumSpec,
    /// Imaginary part k of the particle index (spectrum allowed).
    #[serde(default = "zero_spectrum")]
    pub k: SpectrumSpec,
    pub volume_fraction: f64,
    #[serde(default)]
    pub fluorescence: Option<FluorescenceSpec>,
    /// "none" (default) or "percus-yevick".
    #[serde(default)]
    pub dependent_scattering: Option<String>,
    /// "mie" (default, tabulated) or "henyey-greenstein" (HG with the Mie g).
    #[serde(default)]
    pub phase: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "lowercase")]
pub enum SizeSpec {
    Lognormal { median_um: f64, sigma: f64 },
    /// CSV `diameter_um,weight` (number weights).
    Histogram(String),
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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FluorescenceSpec {
    Eem(EemSpec),
    Kasha(KashaSpec),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EemSpec {
    /// EEM CSV path: header `excitation_nm,<λ1>,…`, one row per excitation.
    pub eem: String,
    /// Allow emission below the excitation wavelength.
    #[serde(default)]
    pub anti_stokes: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KashaSpec {
    pub emission: SpectrumSpec,
    /// Photon quantum yield (spectrum of the excitation wavelength allowed).
    pub quantum_yield: SpectrumSpec,
    #[serde(default)]
    pub anti_stokes: bool,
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
}

impl Default for TallySpec {
    fn default() -> Self {
        Self { pixels: default_pixels(), central_zone_mm: default_central_zone(), angle_bins: default_angle_bins() }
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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    #[serde(default = "default_photons")]
    pub photons: u64,
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// "poly" or "mono"; absent = the default mode.
    #[serde(default)]
    pub mode: Option<String>,
}

impl Default for RunSpec {
    fn default() -> Self {
        Self { photons: default_photons(), seed: default_seed(), mode: None }
    }
}

fn default_photons() -> u64 {
    1_000_000
}
fn default_seed() -> u64 {
    1
}

/// A scene read from disk with its overrides applied.
#[derive(Debug, Clone)]
pub struct LoadedScene {
    pub spec: SceneSpec,
    /// The scene file as given.
    pub path: PathBuf,
    /// Directory that relative paths in the scene are resolved against.
    pub base_dir: PathBuf,
}

impl LoadedScene {
    /// Resolves a path written in the scene file.
    pub fn resolve_path(&self, p: &str) -> PathBuf {
        let p = Path::new(p);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base_dir.join(p)
        }
    }
}

/// Reads a scene, applies `--set` and `--concentration`, and checks the keys.
pub fn load_scene(args: &SceneArgs) -> Result<LoadedScene> {
    let path = &args.scene;
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read scene file {}", path.display()))?;
    let mut value: toml::Table = toml::from_str(&text)
        .map_err(|e| anyhow::anyhow!("{}: not a valid TOML scene: {e}", path.display()))?;
    for s in &args.set {
        apply_set(&mut value, s).with_context(|| format!("--set {s}"))?;
    }
    if let Some(f) = args.concentration {
        set_concentration(&mut value, f)
            .with_context(|| format!("--concentration {f} on {}", path.display()))?;
    }
    let spec: SceneSpec = SceneSpec::deserialize(toml::Value::Table(value)).map_err(|e| {
        anyhow::anyhow!(
            "{}: {e}\n(see SPEC §5 for the scene keys; `--set` values are included in this check)",
            path.display()
        )
    })?;
    let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    let base_dir = if base_dir.as_os_str().is_empty() { PathBuf::from(".") } else { base_dir };
    Ok(LoadedScene { spec, path: path.clone(), base_dir })
}

/// `KEY=VALUE` with a dotted key; VALUE is parsed as a TOML value (number,
/// bool, array, inline table, quoted string) and else taken as a bare string.
pub fn apply_set(root: &mut toml::Table, assignment: &str) -> Result<()> {
    let mut whole = toml::Value::Table(std::mem::take(root));
    let result = set_in(&mut whole, assignment);
    if let toml::Value::Table(t) = whole {
        *root = t;
    }
    result
}

fn set_in(root: &mut toml::Value, assignment: &str) -> Result<()> {
    let Some((key, raw)) = assignment.split_once('=') else {
        bail!("expected KEY=VALUE, e.g. --set cap.height_mm=0.3");
    };
    let key = key.trim();
    let value = parse_toml_value(raw.trim());
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        bail!("`{key}` is not a dotted key path");
    }
    let mut cur = root;
    for (i, part) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        let here = parts[..i].join(".");
        cur = match cur {
            toml::Value::Table(t) => {
                if last {
                    t.insert(part.to_string(), value);
                    return Ok(());
                }
                t.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()))
            }
            toml::Value::Array(a) => {
                let idx: usize =
                    part.parse().map_err(|_| anyhow::anyhow!("`{here}` is an array: index it by number"))?;
                let len = a.len();
                let slot = a
                    .get_mut(idx)
                    .ok_or_else(|| anyhow::anyhow!("`{here}` has {len} elements, index {idx} is out of range"))?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                slot
            }
            _ => bail!("`{here}` is not a table, cannot set `{key}`"),
        };
    }
    Ok(())
}

fn parse_toml_value(raw: &str) -> toml::Value {
    let doc = format!("v = {raw}");
    match toml::from_str::<toml::Table>(&doc) {
        Ok(mut t) => t.remove("v").unwrap_or_else(|| toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    }
}

/// Sets `volume_fraction` of the first `kind = "particles"` component.
pub fn set_concentration(root: &mut toml::Table, f: f64) -> Result<()> {
    if !(f.is_finite() && (0.0..1.0).contains(&f)) {
        bail!("a volume fraction must be in [0, 1) (0.12 = 12 %), got {f}");
    }
    let comps = root
        .get_mut("cap")
        .and_then(|c| c.as_table_mut())
        .and_then(|c| c.get_mut("components"))
        .and_then(|c| c.as_array_mut())
        .ok_or_else(|| anyhow::anyhow!("the scene has no [[cap.components]]: nothing to set"))?;
    for c in comps.iter_mut() {
        if let Some(t) = c.as_table_mut() {
            if t.get("kind").and_then(|k| k.as_str()) == Some("particles") {
                t.insert("volume_fraction".into(), toml::Value::Float(f));
                return Ok(());
            }
        }
    }
    bail!("the scene has no component with kind = \"particles\" for --concentration")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str, set: &[&str], conc: Option<f64>) -> Result<LoadedScene> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.toml");
        std::fs::write(&p, text).unwrap();
        load_scene(&SceneArgs { scene: p, set: set.iter().map(|s| s.to_string()).collect(), concentration: conc })
    }

    const REFERENCE: &str = include_str!("../../../data/scenes/white-led.toml");

    #[test]
    fn reference_scene_parses_with_overrides() {
        let s = load(REFERENCE, &["cap.height_mm=0.3", "run.mode=mono"], Some(0.04)).unwrap();
        assert_eq!(s.spec.cap.height_mm, Some(0.3));
        assert_eq!(s.spec.run.mode.as_deref(), Some("mono"));
        match &s.spec.cap.components[0] {
            ComponentSpec::Particles(p) => {
                assert_eq!(p.volume_fraction, 0.04);
                assert!(matches!(p.fluorescence, Some(FluorescenceSpec::Eem(_))));
                assert!(matches!(p.k, SpectrumSpec::Gaussian(_)));
            }
            other => panic!("expected particles, got {other:?}"),
        }
        let s = load(REFERENCE, &["cap.components.0.volume_fraction=0.2"], None).unwrap();
        let ComponentSpec::Particles(p) = &s.spec.cap.components[0] else { panic!() };
        assert_eq!(p.volume_fraction, 0.2);
    }

    #[test]
    fn unknown_keys_are_refused_with_their_name() {
        let e = load(REFERENCE, &["cap.hieght_mm=0.3"], None).unwrap_err();
        assert!(format!("{e:#}").contains("hieght_mm"), "{e:#}");
        let e = load(REFERENCE, &["cap.components.0.colour=1"], None).unwrap_err();
        assert!(format!("{e:#}").contains("colour"), "{e:#}");
        let e = load(REFERENCE, &["cap.components.3.volume_fraction=0.1"], None).unwrap_err();
        assert!(format!("{e:#}").contains("out of range"), "{e:#}");
        assert!(load(REFERENCE, &[], Some(1.5)).is_err());
    }
}
