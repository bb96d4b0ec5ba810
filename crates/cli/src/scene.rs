//! The scene file (docs/reference.md): TOML → `--set` / `--concentration` overrides →
//! [`SceneSpec`] (plain structs, unknown keys refused) → [`validate`]
//! (finite numbers, signs, ranges, the grid, every spectrum, the files named),
//! so every stage refuses a bad scene alike, before writing anything.
//! Converting the spec into physics types is each stage's job (`cmd/*.rs`),
//! using the library crates' constructors.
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
    /// The scene file (TOML, docs/reference.md).
    pub scene: PathBuf,
    /// Override a scene key: `--set cap.height_mm=0.3` (dotted path; array
    /// elements by index, e.g. `cap.components.0.volume_fraction=0.1`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Volume fraction of the first `particles` component (0.12 = 12 %).
    #[arg(long, value_name = "F", allow_negative_numbers = true)]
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
    Lognormal {
        median_um: f64,
        sigma: f64,
    },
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
    "{ eem = \"file.csv\" } or { emission = SPECTRUM, quantum_yield = 0.9 } (optional: anti_stokes = true)";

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
        Self {
            pixels: default_pixels(),
            central_zone_mm: default_central_zone(),
            angle_bins: default_angle_bins(),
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
        Self {
            photons: default_photons(),
            seed: default_seed(),
            mode: None,
        }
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

/// Reads a text input file (scene, CSV) through the one input reader,
/// `spectra::io::read_input_text`: a regular file of at most
/// `spectra::io::MAX_TEXT_INPUT_BYTES`, UTF-8 without NUL bytes.
pub fn read_text_input(path: &Path) -> Result<String> {
    spectra::io::read_input_text(path, spectra::io::MAX_TEXT_INPUT_BYTES)
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// Reads a binary stage file (`.spectra`, `.ply`) through the one input
/// reader: a regular file of at most `spectra::io::MAX_DATA_INPUT_BYTES`.
pub fn read_data_input(path: &Path) -> Result<Vec<u8>> {
    spectra::io::read_input_file(path, spectra::io::MAX_DATA_INPUT_BYTES)
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// A TOML error as `line L, column C: message`, quoting at most a short,
/// escaped excerpt of the line (never the file's text whole: a scene path
/// may name any file).
fn toml_error(text: &str, message: &str, span: Option<std::ops::Range<usize>>) -> String {
    let message = spectra::io::excerpt_lines(message.trim_end());
    let Some(span) = span else { return message };
    let start = span.start.min(text.len());
    let before = &text.as_bytes()[..start];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let line_start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |i| i + 1);
    let col = String::from_utf8_lossy(&before[line_start..])
        .chars()
        .count()
        + 1;
    let rest = String::from_utf8_lossy(&text.as_bytes()[line_start..]);
    let src = rest.lines().next().unwrap_or("");
    format!(
        "line {line}, column {col}: {message} (the line begins `{}`)",
        spectra::io::excerpt(src)
    )
}

/// Reads a scene, applies `--set` and `--concentration`, checks the keys
/// and then the values ([`validate`]).
pub fn load_scene(args: &SceneArgs) -> Result<LoadedScene> {
    let path = &args.scene;
    let text = read_text_input(path)
        .context("cannot read the scene file (check the path; a scene is a TOML file)")?;
    let mut value: toml::Table = toml::from_str(&text).map_err(|e| {
        anyhow::anyhow!(
            "{}: not a valid TOML scene: {}",
            path.display(),
            toml_error(&text, e.message(), e.span())
        )
    })?;
    for s in &args.set {
        apply_set(&mut value, s).with_context(|| format!("{}: --set {s}", path.display()))?;
    }
    if let Some(f) = args.concentration {
        set_concentration(&mut value, f)
            .with_context(|| format!("--concentration {f} on {}", path.display()))?;
    }
    let spec: SceneSpec = SceneSpec::deserialize(toml::Value::Table(value)).map_err(|e| {
        // The same error in the file as written carries its line: show that one.
        let located = toml::from_str::<SceneSpec>(&text)
            .err()
            .filter(|t| t.message() == e.message() && t.span().is_some());
        let shown = match located {
            Some(t) => toml_error(&text, t.message(), t.span()),
            None => spectra::io::excerpt_lines(e.message().trim_end()),
        };
        anyhow::anyhow!(
            "{}: {}\n(see the scene keys in the reference docs; `--set` values are included in this check)",
            path.display(),
            shown
        )
    })?;
    validate(&spec, path)?;
    Ok(LoadedScene {
        spec,
        path: path.clone(),
        base_dir: base_dir_of(path),
    })
}

/// The directory that relative paths in the scene file at `path` are resolved against.
fn base_dir_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Most image cells (`tally.pixels`² × grid bins) a tally may hold: 2²⁷
/// (1 GiB of f64), far above the reference 128² × 81.
pub const MAX_IMAGE_CELLS: u64 = 1 << 27;
/// Largest total volume fraction of particles: random close packing of
/// equal spheres (≈ 0.64).
pub const MAX_PACKING_FRACTION: f64 = 0.64;
/// Most far-field angle bins a tally may hold.
pub const MAX_ANGLE_BINS: u32 = 3600;

/// Checks every value of a scene that its serde types cannot: finite numbers,
/// positive lengths, non-negative coefficients, fractions in range, the grid
/// (the spectra crate's constructor), every spectrum (resolved on the grid
/// with the rules `stokes spectra` applies, so CSV files are read and
/// checked), the names of the string options, and that every file the scene
/// names exists. Runs in [`load_scene`], so every stage refuses a bad scene
/// the same way, before it writes anything. Each problem is reported as
/// `FILE: KEY = VALUE …` with the fix; all problems are listed at once.
///
/// What needs more than the scene (an EEM's contents, a mesh being closed,
/// the `.spectra` file matching) stays with the stage that reads it.
pub fn validate(spec: &SceneSpec, path: &Path) -> Result<()> {
    let mut v = Validator {
        base_dir: base_dir_of(path),
        problems: Vec::new(),
        grid: None,
    };
    v.scene(spec);
    // Values quoted in the problems are the user's: no raw control characters.
    for p in &mut v.problems {
        *p = spectra::io::excerpt_lines(p);
    }
    match v.problems.len() {
        0 => Ok(()),
        1 => bail!("{}: {}", path.display(), v.problems[0]),
        n => bail!(
            "{}: {n} problems:\n  {}",
            path.display(),
            v.problems.join("\n  ")
        ),
    }
}

struct Validator {
    base_dir: PathBuf,
    problems: Vec<String>,
    grid: Option<spectra::WavelengthGrid>,
}

/// How a spectrum-valued key is checked (the rules of `cmd/spectra.rs`).
#[derive(Clone, Copy)]
enum SpecRule {
    Values(spectra::ValueRules),
    /// Non-negative and at most 1 (a diffuse reflectance).
    Reflectance,
}

impl Validator {
    fn problem(&mut self, p: String) {
        self.problems.push(p);
    }

    /// A positive finite length in mm.
    fn length(&mut self, key: &str, x: f64) {
        if !(x.is_finite() && x > 0.0) {
            self.problem(format!("{key} = {x} must be a positive length in mm"));
        }
    }

    fn lengths<const N: usize>(&mut self, key: &str, xs: &[f64; N]) {
        for (i, x) in xs.iter().enumerate() {
            if !(x.is_finite() && *x > 0.0) {
                self.problem(format!("{key}[{i}] = {x} must be a positive length in mm"));
            }
        }
    }

    fn file(&mut self, key: &str, file: &str) {
        let p = self.base_dir.join(file);
        match std::fs::metadata(&p) {
            Ok(m) if m.is_file() => {}
            Ok(_) => self.problem(format!(
                "{key} = \"{file}\": {} is not a regular file (a directory, device or FIFO); give the path of a file",
                p.display()
            )),
            Err(_) => self.problem(format!(
                "{key} = \"{file}\": no such file {} (paths are relative to the scene file)",
                p.display()
            )),
        }
    }

    fn spectrum(&mut self, key: &str, s: &SpectrumSpec, rule: SpecRule) {
        let rules = match rule {
            SpecRule::Values(r) => r,
            SpecRule::Reflectance => spectra::ValueRules::non_negative(),
        };
        let Some(grid) = &self.grid else {
            // No valid grid to resolve on: check what can be checked without one.
            match s {
                SpectrumSpec::Constant(x) => {
                    if let Some(m) = rules.check_value(*x) {
                        self.problem(format!("{key} = {x} {m}"));
                    }
                }
                SpectrumSpec::File(f) => self.file(key, f),
                _ => {}
            }
            return;
        };
        match s.resolve(&self.base_dir, grid, key, rules) {
            Err(e) => self.problem(e.to_string()),
            Ok(values) => {
                if let SpecRule::Reflectance = rule {
                    if let Some((i, r)) = values.iter().enumerate().find(|(_, r)| **r > 1.0 + 1e-12)
                    {
                        let l = grid.centers_nm()[i];
                        self.problem(format!(
                            "{key}: reflectance {r} at {l} nm exceeds 1; give a value in [0, 1]"
                        ));
                    }
                }
            }
        }
    }

    fn scene(&mut self, spec: &SceneSpec) {
        use spectra::ValueRules;
        if spec.name.chars().any(char::is_control) {
            self.problem(format!(
                "name = \"{}\" holds control characters; a scene name is a label of printable characters",
                spectra::io::excerpt(&spec.name)
            ));
        }
        self.physical_limits(spec);
        let g = &spec.grid;
        match spectra::WavelengthGrid::uniform(g.min_nm, g.max_nm, g.step_nm) {
            Ok(grid) => self.grid = Some(grid),
            Err(e) => self.problem(format!(
                "[grid] min_nm = {}, max_nm = {}, step_nm = {}: {e}",
                g.min_nm, g.max_nm, g.step_nm
            )),
        }

        let s = &spec.source;
        if let Some(sz) = &s.size_mm {
            self.lengths("source.size_mm", sz);
        }
        if let Some(r) = s.radius_mm {
            self.length("source.radius_mm", r);
        }
        match s.shape {
            SourceShapeSpec::Square if s.size_mm.is_none() => {
                self.problem("source.shape = \"square\" needs source.size_mm = [w, d]".into())
            }
            SourceShapeSpec::Disk if s.radius_mm.is_none() => {
                self.problem("source.shape = \"disk\" needs source.radius_mm".into())
            }
            _ => {}
        }
        if !(s.power_w.is_finite() && s.power_w > 0.0) {
            self.problem(format!(
                "source.power_w = {} must be a positive power in W",
                s.power_w
            ));
        }
        self.spectrum(
            "source.spectrum",
            &s.spectrum,
            SpecRule::Values(ValueRules::emission()),
        );

        if let Some(d) = &spec.die {
            self.lengths("die.size_mm", &d.size_mm);
            if let Some(t) = d.thickness_mm {
                self.length("die.thickness_mm", t);
            }
            self.spectrum("die.reflectance", &d.reflectance, SpecRule::Reflectance);
        }
        if let Some(sub) = &spec.substrate {
            self.spectrum(
                "substrate.reflectance",
                &sub.reflectance,
                SpecRule::Reflectance,
            );
        }

        let c = &spec.cap;
        if let Some(r) = c.radius_mm {
            self.length("cap.radius_mm", r);
        }
        if let Some(h) = c.height_mm {
            self.length("cap.height_mm", h);
        }
        if let Some(sz) = &c.size_mm {
            self.lengths("cap.size_mm", sz);
        }
        let shape = format!("{:?}", c.shape).to_lowercase();
        match c.shape {
            CapShapeSpec::Cylinder | CapShapeSpec::Dome => {
                for (key, v) in [("radius_mm", c.radius_mm), ("height_mm", c.height_mm)] {
                    if v.is_none() {
                        self.problem(format!("cap.shape = \"{shape}\" needs cap.{key}"));
                    }
                }
            }
            CapShapeSpec::Box if c.size_mm.is_none() => {
                self.problem("cap.shape = \"box\" needs cap.size_mm = [x, y, z]".into())
            }
            CapShapeSpec::Mesh => match &c.file {
                Some(f) => self.file("cap.file", f),
                None => self.problem("cap.shape = \"mesh\" needs cap.file = \"cap.ply\"".into()),
            },
            _ => {}
        }
        if !(c.gap_mm.is_finite() && c.gap_mm >= 0.0) {
            self.problem(format!(
                "cap.gap_mm = {} must be a length ≥ 0 in mm",
                c.gap_mm
            ));
        }
        if let Some(n) = c.segments {
            if !(3..=1 << 16).contains(&n) {
                self.problem(format!("cap.segments = {n} must be between 3 and 65536"));
            }
        }
        if let Some(n) = c.rings {
            if !(1..=1 << 14).contains(&n) {
                self.problem(format!("cap.rings = {n} must be between 1 and 16384"));
            }
        }
        self.spectrum(
            "cap.index",
            &c.index,
            SpecRule::Values(ValueRules::positive()),
        );
        self.spectrum(
            "cap.absorption_per_mm",
            &c.absorption_per_mm,
            SpecRule::Values(ValueRules::non_negative()),
        );

        for (i, comp) in c.components.iter().enumerate() {
            let key = format!("cap.components[{i}]");
            match comp {
                ComponentSpec::Particles(p) => self.particles(&key, p),
                ComponentSpec::Bulk(b) => {
                    self.spectrum(
                        &format!("{key}.scattering_per_mm"),
                        &b.scattering_per_mm,
                        SpecRule::Values(ValueRules::non_negative()),
                    );
                    if !(b.anisotropy.is_finite() && b.anisotropy > -1.0 && b.anisotropy < 1.0) {
                        self.problem(format!(
                            "{key}.anisotropy = {} must be a Henyey–Greenstein g in (−1, 1)",
                            b.anisotropy
                        ));
                    }
                    self.spectrum(
                        &format!("{key}.absorption_per_mm"),
                        &b.absorption_per_mm,
                        SpecRule::Values(ValueRules::non_negative()),
                    );
                    if let Some(f) = &b.fluorescence {
                        self.fluorescence(&key, f);
                    }
                }
            }
        }

        let t = &spec.tally;
        let bins = self.grid.as_ref().map_or(1, |g| g.len() as u64);
        if t.pixels == 0 {
            self.problem("tally.pixels = 0 must be ≥ 1 (the image is pixels × pixels)".into());
        } else if u64::from(t.pixels).pow(2) * bins > MAX_IMAGE_CELLS {
            self.problem(format!(
                "tally.pixels = {} is too many: pixels² × {bins} grid bins exceeds {MAX_IMAGE_CELLS} image cells;                  use at most {}",
                t.pixels,
                ((MAX_IMAGE_CELLS / bins) as f64).sqrt().floor()
            ));
        }
        self.lengths("tally.central_zone_mm", &t.central_zone_mm);
        if !(1..=MAX_ANGLE_BINS).contains(&t.angle_bins) {
            self.problem(format!(
                "tally.angle_bins = {} must be between 1 and {MAX_ANGLE_BINS}",
                t.angle_bins
            ));
        }

        let r = &spec.run;
        if r.photons == 0 {
            self.problem("run.photons = 0 must be ≥ 1".into());
        }
        if let Some(m) = &r.mode {
            if m != "poly" && m != "mono" {
                self.problem(format!("run.mode = \"{m}\": expected \"poly\" or \"mono\""));
            }
        }
    }

    /// Scenes that cannot exist: particles packed beyond random close
    /// packing, a central zone larger than the cap's top, a source larger
    /// than its die.
    fn physical_limits(&mut self, spec: &SceneSpec) {
        let fractions: Vec<(usize, f64)> = spec
            .cap
            .components
            .iter()
            .enumerate()
            .filter_map(|(i, c)| match c {
                // Fractions outside [0, 1) are refused by their own check.
                ComponentSpec::Particles(p) if (0.0..1.0).contains(&p.volume_fraction) => {
                    Some((i, p.volume_fraction))
                }
                _ => None,
            })
            .collect();
        let total: f64 = fractions.iter().map(|(_, f)| f).sum();
        if total > MAX_PACKING_FRACTION {
            let key = match fractions.as_slice() {
                [(i, f)] => format!("cap.components[{i}].volume_fraction = {f} is"),
                many => format!(
                    "the particle volume fractions ({}) add up to {total},",
                    many.iter()
                        .map(|(i, f)| format!("cap.components[{i}].volume_fraction = {f}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            };
            self.problem(format!(
                "{key} above random close packing of spheres ({MAX_PACKING_FRACTION}): \
                 no suspension holds that much; give at most {MAX_PACKING_FRACTION} in total"
            ));
        }

        let c = &spec.cap;
        let top_half = match c.shape {
            CapShapeSpec::Cylinder | CapShapeSpec::Dome => c.radius_mm.map(|r| [r, r]),
            CapShapeSpec::Box => c.size_mm.map(|s| [s[0] / 2.0, s[1] / 2.0]),
            CapShapeSpec::Mesh => None, // checked by trace against the mesh
        };
        let [zw, zd] = spec.tally.central_zone_mm;
        if let Some([hx, hy]) = top_half.filter(|h| h.iter().all(|x| x.is_finite() && *x > 0.0)) {
            if zw / 2.0 > hx * (1.0 + 1e-12) || zd / 2.0 > hy * (1.0 + 1e-12) {
                self.problem(format!(
                    "tally.central_zone_mm = [{zw}, {zd}] is larger than the cap's top ({} × {} mm): \
                     give a zone inside it",
                    2.0 * hx,
                    2.0 * hy
                ));
            }
        }

        let s = &spec.source;
        if let Some(d) = &spec.die {
            let [dw, dd] = d.size_mm;
            let fits = |x: f64, lim: f64| x <= lim * (1.0 + 1e-12);
            match s.shape {
                SourceShapeSpec::Square => {
                    if let Some([w, h]) = s.size_mm {
                        if !(fits(w, dw) && fits(h, dd)) {
                            self.problem(format!(
                                "source.size_mm = [{w}, {h}] is larger than die.size_mm = [{dw}, {dd}]: \
                                 the source is the die's emitting top; make it at most the die"
                            ));
                        }
                    }
                }
                SourceShapeSpec::Disk => {
                    if let Some(r) = s.radius_mm {
                        if !(fits(2.0 * r, dw) && fits(2.0 * r, dd)) {
                            self.problem(format!(
                                "source.radius_mm = {r} is larger than the die (die.size_mm = [{dw}, {dd}]): \
                                 the source is the die's emitting top; give a radius of at most {}",
                                dw.min(dd) / 2.0
                            ));
                        }
                    }
                }
                SourceShapeSpec::Point => {}
            }
        }
    }

    fn particles(&mut self, key: &str, p: &ParticlesSpec) {
        use spectra::ValueRules;
        match (&p.diameter_um, &p.size) {
            (Some(d), None) => {
                if !(d.is_finite() && *d > 0.0) {
                    self.problem(format!(
                        "{key}.diameter_um = {d} must be a positive diameter in µm"
                    ));
                }
            }
            (None, Some(SizeSpec::Lognormal { median_um, sigma })) => {
                if !(median_um.is_finite() && *median_um > 0.0) {
                    self.problem(format!("{key}.size.lognormal.median_um = {median_um} must be a positive diameter in µm"));
                }
                if !(sigma.is_finite() && *sigma >= 0.0 && *sigma <= 1.5) {
                    self.problem(format!(
                        "{key}.size.lognormal.sigma = {sigma} must be in [0, 1.5] (σ of ln d)"
                    ));
                }
            }
            (None, Some(SizeSpec::Histogram(f))) => self.file(&format!("{key}.size.histogram"), f),
            (Some(_), Some(_)) => {
                self.problem(format!("{key}: give either diameter_um or size, not both"))
            }
            (None, None) => self.problem(format!(
                "{key}: the particle size is missing: give diameter_um = 15.0 or \
                 size = {{ lognormal = {{ median_um = 15, sigma = 0.35 }} }}"
            )),
        }
        self.spectrum(
            &format!("{key}.index"),
            &p.index,
            SpecRule::Values(ValueRules::positive()),
        );
        self.spectrum(
            &format!("{key}.k"),
            &p.k,
            SpecRule::Values(ValueRules::non_negative().zero_extend()),
        );
        let f = p.volume_fraction;
        if !(f.is_finite() && (0.0..1.0).contains(&f)) {
            self.problem(format!(
                "{key}.volume_fraction = {f} must be in [0, 1) (0.12 = 12 %)"
            ));
        }
        // The option names of `cmd/spectra.rs`.
        if let Some(o) = p.dependent_scattering.as_deref() {
            if o != "none" && o != "percus-yevick" {
                self.problem(format!(
                    "{key}.dependent_scattering = \"{o}\": expected \"none\" or \"percus-yevick\""
                ));
            }
        }
        if let Some(o) = p.phase.as_deref() {
            if o != "mie" && o != "henyey-greenstein" {
                self.problem(format!(
                    "{key}.phase = \"{o}\": expected \"mie\" or \"henyey-greenstein\""
                ));
            }
        }
        if let Some(fl) = &p.fluorescence {
            self.fluorescence(key, fl);
        }
    }

    fn fluorescence(&mut self, key: &str, f: &FluorescenceSpec) {
        use spectra::ValueRules;
        let fkey = format!("{key}.fluorescence");
        match f {
            FluorescenceSpec::Eem(e) => self.file(&format!("{fkey}.eem"), &e.eem),
            FluorescenceSpec::Kasha(k) => {
                self.spectrum(
                    &format!("{fkey}.emission"),
                    &k.emission,
                    SpecRule::Values(ValueRules::emission()),
                );
                self.spectrum(
                    &format!("{fkey}.quantum_yield"),
                    &k.quantum_yield,
                    SpecRule::Values(ValueRules::non_negative().zero_extend()),
                );
            }
        }
    }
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
                t.entry(part.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            }
            toml::Value::Array(a) => {
                let idx: usize = part
                    .parse()
                    .map_err(|_| anyhow::anyhow!("`{here}` is an array: index it by number"))?;
                let len = a.len();
                let slot = a.get_mut(idx).ok_or_else(|| {
                    anyhow::anyhow!("`{here}` has {len} elements, index {idx} is out of range")
                })?;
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
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(raw.to_string())),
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
        // The EEM the reference scene names (validation checks that it exists).
        std::fs::write(dir.path().join("white-led-eem.csv"), REFERENCE_EEM).unwrap();
        load_scene(&SceneArgs {
            scene: p,
            set: set.iter().map(|s| s.to_string()).collect(),
            concentration: conc,
        })
    }

    const REFERENCE: &str = include_str!("../../../data/scenes/white-led.toml");
    const REFERENCE_EEM: &str = include_str!("../../../data/scenes/white-led-eem.csv");

    #[test]
    fn reference_scene_parses_with_overrides() {
        let s = load(
            REFERENCE,
            &["cap.height_mm=0.3", "run.mode=mono"],
            Some(0.04),
        )
        .unwrap();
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
        let ComponentSpec::Particles(p) = &s.spec.cap.components[0] else {
            panic!()
        };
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

    #[test]
    fn both_reference_scenes_validate_and_kasha_parses() {
        for name in ["white-led.toml", "white-led-kasha.toml"] {
            let scene =
                PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/scenes")).join(name);
            let s = load_scene(&SceneArgs {
                scene,
                set: vec![],
                concentration: None,
            })
            .unwrap();
            let ComponentSpec::Particles(p) = &s.spec.cap.components[0] else {
                panic!("{name}")
            };
            let want_kasha = name.contains("kasha");
            assert_eq!(
                matches!(p.fluorescence, Some(FluorescenceSpec::Kasha(_))),
                want_kasha,
                "{name}"
            );
        }
    }

    #[test]
    fn validation_names_the_file_the_key_and_the_value() {
        let e = format!(
            "{:#}",
            load(REFERENCE, &["cap.height_mm=-0.25"], None).unwrap_err()
        );
        assert!(
            e.contains("s.toml: cap.height_mm = -0.25 must be a positive length in mm"),
            "{e}"
        );
        let e = format!(
            "{:#}",
            load(REFERENCE, &["source.power_w=nan", "tally.pixels=0"], None).unwrap_err()
        );
        assert!(
            e.contains("2 problems")
                && e.contains("source.power_w = NaN")
                && e.contains("tally.pixels = 0"),
            "{e}"
        );
        let e = format!(
            "{:#}",
            load(REFERENCE, &["run.mode=fast"], None).unwrap_err()
        );
        assert!(e.contains("run.mode = \"fast\""), "{e}");
        let e = format!(
            "{:#}",
            load(
                REFERENCE,
                &["cap.components.0.fluorescence.eem=nope.csv"],
                None
            )
            .unwrap_err()
        );
        assert!(
            e.contains("cap.components[0].fluorescence.eem") && e.contains("nope.csv"),
            "{e}"
        );
        // Values that are merely unusual stay accepted.
        load(
            REFERENCE,
            &[
                "cap.gap_mm=0",
                "cap.components.0.volume_fraction=0",
                "tally.pixels=1",
            ],
            None,
        )
        .unwrap();
    }

    #[test]
    fn fluorescence_forms_name_the_bad_key() {
        let e = load(
            REFERENCE,
            &["cap.components.0.fluorescence={ eem = \"white-led-eem.csv\", qy = 1 }"],
            None,
        );
        let e = format!("{:#}", e.unwrap_err());
        assert!(e.contains("unknown field `qy`"), "{e}");
        let e = load(
            REFERENCE,
            &["cap.components.0.fluorescence={ emission = 1.0 }"],
            None,
        );
        let e = format!("{:#}", e.unwrap_err());
        assert!(e.contains("missing field `quantum_yield`"), "{e}");
        let e = load(
            REFERENCE,
            &["cap.components.0.fluorescence={ yield = 1.0 }"],
            None,
        );
        let e = format!("{:#}", e.unwrap_err());
        assert!(e.contains("neither `eem` nor `emission`"), "{e}");
        let ok = load(
            REFERENCE,
            &["cap.components.0.fluorescence={ emission = { blackbody_k = 3000 }, quantum_yield = 0.9, anti_stokes = true }"],
            None,
        )
        .unwrap();
        let ComponentSpec::Particles(p) = &ok.spec.cap.components[0] else {
            panic!()
        };
        assert!(matches!(&p.fluorescence, Some(FluorescenceSpec::Kasha(k)) if k.anti_stokes));
    }
}
