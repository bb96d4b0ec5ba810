//! A read scene → the domain values every stage uses ([`SceneModel`]):
//! the grid, the source, the cap, the die, every spectrum on the grid.
//!
//! Each value is built by its library's constructor, which owns the rule
//! (`spectra::WavelengthGrid::uniform`, `geometry::Cap::new`,
//! `geometry::Die::new`, `geometry::MeshResolution::new`,
//! `trace::source::validate_model`, `medium::size::SizeDistribution::validate`,
//! `medium::component::check_volume_fraction` / `check_anisotropy`,
//! `tally::Mode`'s names, every spectrum through `SpectrumSpec::resolve`
//! under its `ValueRules`); this module adds the key and the file. What no
//! library owns is the scene's own: the tally's size limits, the particles'
//! packing, a zone inside the cap's top, a source inside its die, the files
//! named existing. Every problem is listed at once, as `FILE: KEY = VALUE …`
//! with the fix.
//!
//! What needs more than the scene (an EEM's contents, a mesh being closed,
//! the `.spectra` file matching) stays with the stage that reads it.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use geometry::{Cap, CapShape, Die, MeshResolution};
use medium::component::{check_anisotropy, check_volume_fraction};
use medium::size::SizeDistribution;
use spectra::{SpectrumSpec, ValueRules, WavelengthGrid};
use trace::setup::{
    DieModel, Emission, EmissionFaces, ReflectorModel, SourceModel, SourceShape, WallFinish,
};

use super::spec::{
    CapShapeSpec, ComponentSpec, EmissionSpec, FinishSpec, FluorescenceSpec, ParticleSizeSpec,
    ParticlesSpec, SceneSpec, SourceShapeSpec,
};

/// Most image cells (`tally.pixels`² × grid bins) a tally may hold: 2²⁷
/// (1 GiB of f64), far above the reference 128² × 81.
pub const MAX_IMAGE_CELLS: u64 = 1 << 27;
/// Largest total volume fraction of particles: random close packing of
/// equal spheres (≈ 0.64).
pub const MAX_PACKING_FRACTION: f64 = 0.64;
/// Most far-field angle bins a tally may hold.
pub const MAX_ANGLE_BINS: u32 = 3600;
/// Relative slack of the "inside" checks (a zone in the cap's top, a source
/// on its die): rounding of the same length written twice.
const FIT_TOLERANCE: f64 = 1e-9;

/// The scene as domain values, built and checked by [`resolve`].
#[derive(Debug, Clone)]
pub struct SceneModel {
    pub grid: WavelengthGrid,
    pub source: SourceModel,
    /// The exact cap; None for `cap.shape = "mesh"`.
    pub cap: Option<Cap>,
    pub die: Option<Die>,
    /// The reflector cup, when the scene has one (its reflectance on the grid).
    pub reflector: Option<ReflectorModel>,
    /// Every spectrum of the scene on the grid.
    pub spectra: SceneSpectra,
}

/// Every spectrum of a scene as bin averages on its grid, under the rules
/// of its key, plus the notes of their resolution (zero-extended CSVs).
#[derive(Debug, Clone, Default)]
pub struct SceneSpectra {
    /// `source.spectrum`: power density per nm.
    pub source: Vec<f64>,
    pub die_reflectance: Option<Vec<f64>>,
    pub substrate_reflectance: Option<Vec<f64>>,
    pub cap_index: Vec<f64>,
    pub cap_absorption_per_mm: Vec<f64>,
    /// One per `cap.components` entry, in order.
    pub components: Vec<ComponentSpectra>,
    pub notes: Vec<String>,
}

/// The spectra of one component, each under the rules of its key.
#[derive(Debug, Clone)]
pub enum ComponentSpectra {
    Particles {
        index: Vec<f64>,
        k: Vec<f64>,
        kasha: Option<KashaSpectra>,
    },
    Bulk {
        scattering_per_mm: Vec<f64>,
        absorption_per_mm: Vec<f64>,
        kasha: Option<KashaSpectra>,
    },
}

/// The spectra of a Kasha fluorescence: emission density per nm, the
/// quantum yield per excitation bin, and the relative excitation spectrum.
#[derive(Debug, Clone)]
pub struct KashaSpectra {
    pub emission: Vec<f64>,
    pub quantum_yield: Vec<f64>,
    pub excitation: Option<Vec<f64>>,
}

impl ComponentSpectra {
    /// The Kasha spectra, when the component has a Kasha fluorescence.
    pub fn kasha(&self) -> Option<&KashaSpectra> {
        match self {
            ComponentSpectra::Particles { kasha, .. } | ComponentSpectra::Bulk { kasha, .. } => {
                kasha.as_ref()
            }
        }
    }
}

/// The scene's primary source as the transport takes it (its face shares
/// given, checked by the caller).
fn source_model(spec: &SceneSpec, faces: EmissionFaces) -> SourceModel {
    let s = &spec.source;
    SourceModel {
        faces,
        shape: match s.shape {
            SourceShapeSpec::Square { size_mm: [w, d] } => SourceShape::Square {
                width_mm: w,
                depth_mm: d,
            },
            SourceShapeSpec::Disk { radius_mm } => SourceShape::Disk { radius_mm },
            SourceShapeSpec::Point => SourceShape::Point,
        },
        emission: match s.emission {
            EmissionSpec::Lambertian => Emission::Lambertian,
            EmissionSpec::Collimated => Emission::Collimated,
        },
        power_w: s.power_w,
    }
}

/// The exact cap shape of the scene; None for a mesh.
fn cap_shape(spec: &SceneSpec) -> Option<CapShape> {
    match spec.cap.shape {
        CapShapeSpec::Cylinder {
            radius_mm,
            height_mm,
        } => Some(CapShape::Cylinder {
            radius_mm,
            height_mm,
        }),
        CapShapeSpec::Dome {
            radius_mm,
            height_mm,
        } => Some(CapShape::Dome {
            radius_mm,
            height_mm,
        }),
        CapShapeSpec::Box { size_mm } => Some(CapShape::Box { size_mm }),
        CapShapeSpec::Frustum {
            bottom_radius_mm,
            top_radius_mm,
            height_mm,
        } => Some(CapShape::Frustum {
            bottom_radius_mm,
            top_radius_mm,
            height_mm,
        }),
        CapShapeSpec::Mesh { .. } => None,
    }
}

/// The one check that a central zone lies inside a cap's top of half
/// extents `[hx, hy]`.
pub fn check_central_zone(zone_mm: [f64; 2], top_half_extent_mm: [f64; 2]) -> Result<(), String> {
    let ([zw, zd], [hx, hy]) = (zone_mm, top_half_extent_mm);
    if zw / 2.0 > hx * (1.0 + FIT_TOLERANCE) || zd / 2.0 > hy * (1.0 + FIT_TOLERANCE) {
        return Err(format!(
            "tally.central_zone_mm = [{zw}, {zd}] is larger than the cap's top ({} × {} mm): give a zone inside it",
            2.0 * hx,
            2.0 * hy
        ));
    }
    Ok(())
}

/// Checks every value of `spec` (read from `path`) and builds its
/// [`SceneModel`]; all problems are listed at once.
pub fn resolve(spec: &SceneSpec, path: &Path, base_dir: &Path) -> Result<SceneModel> {
    let mut r = Resolver {
        base_dir: base_dir.to_path_buf(),
        problems: Vec::new(),
        grid: None,
        spectra: SceneSpectra::default(),
        temperature_k: medium::phosphor::DEFAULT_OPERATING_TEMPERATURE_C
            + medium::phosphor::ZERO_CELSIUS_K,
    };
    let model = r.scene(spec);
    // Values quoted in the problems are the user's: no raw control characters.
    let problems: Vec<String> = r
        .problems
        .iter()
        .map(|p| spectra::io::excerpt_lines(p))
        .collect();
    match (problems.len(), model) {
        (0, Some(model)) => Ok(model),
        (0, None) => bail!("{}: the scene could not be resolved", path.display()),
        (1, _) => bail!("{}: {}", path.display(), problems[0]),
        (n, _) => bail!(
            "{}: {n} problems:\n  {}",
            path.display(),
            problems.join("\n  ")
        ),
    }
}

struct Resolver {
    base_dir: PathBuf,
    problems: Vec<String>,
    grid: Option<WavelengthGrid>,
    spectra: SceneSpectra,
    /// `[operating] temperature_c` in kelvin (25 °C when absent or invalid:
    /// an invalid one is a problem of its own).
    temperature_k: f64,
}

impl Resolver {
    fn problem(&mut self, p: String) {
        self.problems.push(p);
    }

    /// `result`'s value, or its error recorded as a problem.
    fn ok<T, E: std::fmt::Display>(
        &mut self,
        result: Result<T, E>,
        context: impl FnOnce(E) -> String,
    ) -> Option<T> {
        result.map_err(|e| self.problem(context(e))).ok()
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

    /// The spectrum at `key` on the grid under `rules` (empty without a grid,
    /// when only what needs none is checked).
    fn spectrum(&mut self, key: &str, s: &SpectrumSpec, rules: ValueRules) -> Vec<f64> {
        let Some(grid) = &self.grid else {
            match s {
                SpectrumSpec::Constant(x) => {
                    if let Some(m) = rules.check_value(*x) {
                        self.problem(format!("{key} = {x} {m}"));
                    }
                }
                SpectrumSpec::File(f)
                | SpectrumSpec::Csv(spectra::spec::CsvSpec { csv: f, .. }) => self.file(key, f),
                _ => {}
            }
            return Vec::new();
        };
        match s.resolve_detailed(&self.base_dir, grid, key, rules) {
            Err(e) => {
                self.problem(e.to_string());
                Vec::new()
            }
            Ok(r) => {
                self.spectra
                    .notes
                    .extend(r.note.map(|n| format!("{key}: {n}")));
                r.values
            }
        }
    }

    fn scene(&mut self, spec: &SceneSpec) -> Option<SceneModel> {
        if spec.name.chars().any(char::is_control) {
            self.problem(format!(
                "name = \"{}\" holds control characters; a scene name is a label of printable characters",
                spectra::io::excerpt(&spec.name)
            ));
        }
        let g = &spec.grid;
        self.grid = self.ok(
            WavelengthGrid::uniform(g.min_nm, g.max_nm, g.step_nm),
            |e| {
                format!(
                    "[grid] min_nm = {}, max_nm = {}, step_nm = {}: {e}",
                    g.min_nm, g.max_nm, g.step_nm
                )
            },
        );

        let source = self.source(spec);
        let die = spec.die.as_ref().and_then(|d| {
            let die = self.ok(Die::new(d.size_mm, d.thickness_mm), |e| e.to_string());
            self.spectra.die_reflectance =
                Some(self.spectrum("die.reflectance", &d.reflectance, ValueRules::reflectance()));
            die
        });
        if let Some(sub) = &spec.substrate {
            self.spectra.substrate_reflectance = Some(self.spectrum(
                "substrate.reflectance",
                &sub.reflectance,
                ValueRules::reflectance(),
            ));
        }
        if let Some(op) = &spec.operating {
            if let Some(t) = self.ok(
                medium::phosphor::operating_temperature_k(
                    op.temperature_c,
                    "operating.temperature_c",
                ),
                |e| e.to_string(),
            ) {
                self.temperature_k = t;
            }
        }
        let cap = self.cap(spec);
        self.die_in_package(source.as_ref(), cap.as_ref(), die.as_ref());
        let reflector = self.reflector(spec, cap.as_ref(), die.as_ref());
        self.components(spec);
        self.tally_and_run(spec);
        self.physical_limits(spec, source.as_ref(), cap.as_ref(), die.as_ref());

        let (grid, source, cap_ok, die_ok) = (self.grid.clone()?, source?, cap, die);
        if cap_ok.is_none() && !matches!(spec.cap.shape, CapShapeSpec::Mesh { .. }) {
            return None;
        }
        if die_ok.is_none() && spec.die.is_some() {
            return None;
        }
        if reflector.is_none() && spec.reflector.is_some() {
            return None;
        }
        Some(SceneModel {
            grid,
            source,
            cap: cap_ok,
            die: die_ok,
            reflector,
            spectra: std::mem::take(&mut self.spectra),
        })
    }

    /// A box die and its emission: `source.faces.sides` only with a box die
    /// (`EmissionFaces::check_die`), a box die in the binder or under the gap
    /// of an exact cap (`Die::check_in_cap`; a mesh cap is checked by trace).
    fn die_in_package(
        &mut self,
        source: Option<&SourceModel>,
        cap: Option<&Cap>,
        die: Option<&Die>,
    ) {
        if let Some(s) = source {
            let model = die.copied().map(DieModel::from);
            self.ok(s.faces.check_die(model.as_ref()), |e| e);
        }
        if let (Some(d), Some(c)) = (die, cap) {
            self.ok(d.check_in_cap(c), |e| format!("[die] and [cap]: {e}"));
        }
    }

    /// `[reflector]`: the cup (`geometry::Cup::new`), its reflectance, the
    /// die on its floor and under its rim (`Die::check_in_cup`) and the cap inside it
    /// (`Cup::check_cap`, for an exact cap; a mesh cap is checked by trace).
    fn reflector(
        &mut self,
        spec: &SceneSpec,
        cap: Option<&Cap>,
        die: Option<&Die>,
    ) -> Option<ReflectorModel> {
        let r = spec.reflector.as_ref()?;
        let reflectance = self.spectrum(
            "reflector.reflectance",
            &r.reflectance,
            ValueRules::reflectance(),
        );
        let cup = self.ok(
            geometry::Cup::new(r.bottom_radius_mm, r.top_radius_mm, r.height_mm),
            |e| e.to_string(),
        )?;
        if let Some(d) = die {
            self.ok(d.check_in_cup(&cup), |e| e.to_string());
        }
        if let Some(c) = cap {
            self.ok(cup.check_cap(c), |e| format!("[reflector] and [cap]: {e}"));
        }
        Some(ReflectorModel {
            cup,
            reflectance,
            finish: match r.finish {
                FinishSpec::Specular => WallFinish::Specular,
                FinishSpec::Diffuse => WallFinish::Diffuse,
            },
            // The exact cone; `stokes trace --geometry mesh` sets the PLY's cup.
            wall_mesh: None,
        })
    }

    fn source(&mut self, spec: &SceneSpec) -> Option<SourceModel> {
        let s = &spec.source;
        self.spectra.source = self.spectrum("source.spectrum", &s.spectrum, ValueRules::emission());
        let faces = match s.faces {
            None => EmissionFaces::TOP,
            Some(f) => self.ok(EmissionFaces::new(f.top, f.sides), |e| e)?,
        };
        let model = source_model(spec, faces);
        // The scene's source emits: a power of 0 W is refused here (the
        // transport accepts ≥ 0).
        if !(s.power_w.is_finite() && s.power_w > 0.0) {
            self.problem(format!(
                "source.power_w = {} must be a positive power in W",
                s.power_w
            ));
            return None;
        }
        let key = match s.shape {
            SourceShapeSpec::Square { .. } => "source.size_mm",
            SourceShapeSpec::Disk { .. } => "source.radius_mm",
            SourceShapeSpec::Point => "source",
        };
        self.ok(trace::source::validate_model(&model), |e| {
            format!("{key}: {e}")
        })?;
        Some(model)
    }

    fn cap(&mut self, spec: &SceneSpec) -> Option<Cap> {
        let c = &spec.cap;
        let shape = cap_shape(spec);
        let cap = match shape {
            Some(shape) => self.ok(Cap::new(shape, c.gap_mm), |e| e.to_string()),
            None => {
                if let CapShapeSpec::Mesh { file } = &c.shape {
                    self.file("cap.file", file);
                }
                // A mesh cap has no exact shape for `Cap::new` to check its gap with.
                if !(c.gap_mm.is_finite() && c.gap_mm >= 0.0) {
                    self.problem(format!(
                        "cap.gap_mm = {} must be a length ≥ 0 in mm",
                        c.gap_mm
                    ));
                }
                None
            }
        };
        if c.segments.is_some() || c.rings.is_some() {
            let def = shape
                .map(|s| MeshResolution::default_for(&s))
                .unwrap_or_default();
            let res = MeshResolution::new(
                c.segments.unwrap_or(def.segments),
                c.rings.unwrap_or(def.rings),
            );
            self.ok(res, |e| e.to_string());
        }
        self.spectra.cap_index = self.spectrum("cap.index", &c.index, ValueRules::positive());
        self.spectra.cap_absorption_per_mm = self.spectrum(
            "cap.absorption_per_mm",
            &c.absorption_per_mm,
            ValueRules::non_negative(),
        );
        cap
    }

    fn components(&mut self, spec: &SceneSpec) {
        for (i, comp) in spec.cap.components.iter().enumerate() {
            let key = format!("cap.components[{i}]");
            let spectra = match comp {
                ComponentSpec::Particles(p) => self.particles(&key, p),
                ComponentSpec::Bulk(b) => {
                    let scattering_per_mm = self.spectrum(
                        &format!("{key}.scattering_per_mm"),
                        &b.scattering_per_mm,
                        ValueRules::non_negative(),
                    );
                    self.ok(check_anisotropy(b.anisotropy), |e| {
                        format!("{key}.anisotropy = {e}")
                    });
                    let absorption_per_mm = self.spectrum(
                        &format!("{key}.absorption_per_mm"),
                        &b.absorption_per_mm,
                        ValueRules::non_negative(),
                    );
                    let kasha = b
                        .fluorescence
                        .as_ref()
                        .and_then(|f| self.fluorescence(&key, f));
                    ComponentSpectra::Bulk {
                        scattering_per_mm,
                        absorption_per_mm,
                        kasha,
                    }
                }
            };
            self.spectra.components.push(spectra);
        }
    }

    fn particles(&mut self, key: &str, p: &ParticlesSpec) -> ComponentSpectra {
        match &p.size {
            ParticleSizeSpec::Diameter { diameter_um } => {
                let size = SizeDistribution::Monodisperse {
                    diameter_um: *diameter_um,
                };
                self.ok(size.validate(&format!("{key}.diameter_um")), |e| {
                    e.to_string()
                });
            }
            ParticleSizeSpec::Lognormal { median_um, sigma } => {
                let size = SizeDistribution::Lognormal {
                    median_um: *median_um,
                    sigma: *sigma,
                };
                self.ok(size.validate(&format!("{key}.size.lognormal")), |e| {
                    e.to_string()
                });
            }
            ParticleSizeSpec::Histogram { file } => {
                self.file(&format!("{key}.size.histogram"), file)
            }
            ParticleSizeSpec::DValues {
                d10_um,
                d50_um,
                d90_um,
                basis,
            } => {
                let fitted = medium::phosphor::lognormal_from_d_values(
                    *d10_um,
                    *d50_um,
                    *d90_um,
                    basis.unwrap_or_default(),
                    &format!("{key}.size.d_values"),
                );
                self.ok(fitted, |e| e.to_string());
            }
        }
        let index = self.spectrum(&format!("{key}.index"), &p.index, ValueRules::positive());
        let k = self.spectrum(
            &format!("{key}.k"),
            &p.k,
            ValueRules::non_negative().zero_extend(),
        );
        self.ok(check_volume_fraction(p.volume_fraction), |e| {
            format!("{key}.volume_fraction = {e}")
        });
        let kasha = p
            .fluorescence
            .as_ref()
            .and_then(|f| self.fluorescence(key, f));
        ComponentSpectra::Particles { index, k, kasha }
    }

    fn fluorescence(&mut self, key: &str, f: &FluorescenceSpec) -> Option<KashaSpectra> {
        let fkey = format!("{key}.fluorescence");
        let quenching = match f {
            FluorescenceSpec::Eem(e) => e.quenching,
            FluorescenceSpec::Kasha(k) => k.quenching,
        };
        if let Some(q) = quenching {
            self.ok(q.validate(&format!("{fkey}.quenching")), |e| e.to_string());
        }
        match f {
            FluorescenceSpec::Eem(e) => {
                self.file(&format!("{fkey}.eem"), &e.eem);
                None
            }
            FluorescenceSpec::Kasha(k) => {
                let mut emission = self.spectrum(
                    &format!("{fkey}.emission"),
                    &k.emission,
                    ValueRules::emission(),
                );
                if let Some(shift) = &k.thermal_shift {
                    emission = self.emission_at_temperature(&fkey, &k.emission, shift, emission);
                }
                let quantum_yield = self.spectrum(
                    &format!("{fkey}.quantum_yield"),
                    &k.quantum_yield,
                    ValueRules::quantum_yield(),
                );
                let excitation = k.excitation.as_ref().map(|x| {
                    self.spectrum(&format!("{fkey}.excitation"), x, ValueRules::emission())
                });
                Some(KashaSpectra {
                    emission,
                    quantum_yield,
                    excitation,
                })
            }
        }
    }

    /// The emission at `[operating] temperature_c` from its bin averages at
    /// the reference temperature (`reference`): the spectrum resolved again
    /// on the affine image of the grid that
    /// `medium::phosphor::EmissionThermalShift::reference_grid` gives, over β.
    fn emission_at_temperature(
        &mut self,
        fkey: &str,
        emission: &SpectrumSpec,
        shift: &medium::phosphor::EmissionThermalShift,
        reference: Vec<f64>,
    ) -> Vec<f64> {
        let key = format!("{fkey}.thermal_shift");
        let Some(grid) = self.grid.clone() else {
            return reference;
        };
        let Some(mean_nm) = medium::phosphor::mean_wavelength_nm(&reference, &grid) else {
            return reference;
        };
        let t = self.temperature_k;
        let Some((on, stretch)) = self.ok(
            shift
                .reference_grid(&grid, mean_nm, t, &key)
                .and_then(|g| shift.at(t, &key).map(|(_, b)| (g, b))),
            |e| e.to_string(),
        ) else {
            return reference;
        };
        match emission.resolve(
            &self.base_dir,
            &on,
            &format!("{fkey}.emission"),
            ValueRules::emission(),
        ) {
            Ok(v) => v.iter().map(|x| x / stretch).collect(),
            Err(e) => {
                self.problem(format!("{key}: {e}"));
                reference
            }
        }
    }

    fn tally_and_run(&mut self, spec: &SceneSpec) {
        let t = &spec.tally;
        let bins = self.grid.as_ref().map_or(1, |g| g.len() as u64);
        if t.pixels == 0 {
            self.problem("tally.pixels = 0 must be ≥ 1 (the image is pixels × pixels)".into());
        } else if u64::from(t.pixels).pow(2) * bins > MAX_IMAGE_CELLS {
            self.problem(format!(
                "tally.pixels = {} is too many: pixels² × {bins} grid bins exceeds {MAX_IMAGE_CELLS} image cells; \
                 use at most {}",
                t.pixels,
                ((MAX_IMAGE_CELLS / bins) as f64).sqrt().floor()
            ));
        }
        for (i, x) in t.central_zone_mm.iter().enumerate() {
            if !(x.is_finite() && *x > 0.0) {
                self.problem(format!(
                    "tally.central_zone_mm[{i}] = {x} must be a positive length in mm"
                ));
            }
        }
        if !(1..=MAX_ANGLE_BINS).contains(&t.angle_bins) {
            self.problem(format!(
                "tally.angle_bins = {} must be between 1 and {MAX_ANGLE_BINS}",
                t.angle_bins
            ));
        }

        if let Some(f) = &spec.farfield {
            let max = tally::MAX_FARFIELD_BINS;
            match f.theta_bins() {
                Some(t) if t <= max => {}
                _ => self.problem(format!(
                    "farfield.theta_step_deg = {} must divide 180° into 1 … {max} whole bins (e.g. 5)",
                    f.theta_step_deg
                )),
            }
            if !(1..=max as u32).contains(&f.phi_bins) {
                self.problem(format!(
                    "farfield.phi_bins = {} must be between 1 (φ folded) and {max}",
                    f.phi_bins
                ));
            }
        }

        let r = &spec.run;
        if r.photons == 0 {
            self.problem("run.photons = 0 must be ≥ 1".into());
        }
        if let Some(m) = &r.mode {
            // Mode's own names (its serde form, as `--mode` and the tally use them).
            use serde::de::{value::Error, IntoDeserializer};
            use serde::Deserialize;
            let mode =
                tally::Mode::deserialize(IntoDeserializer::<Error>::into_deserializer(m.as_str()));
            self.ok(mode, |e| format!("run.mode = \"{m}\": {e}"));
        }
        if let Some(g) = &r.reweight {
            if let Err(e) = tally::reweight::parse_scale_grid(g) {
                self.problem(format!("run.reweight = \"{g}\": {e}"));
            }
        }
        if let Some(a) = &r.reweight_anchors {
            if let Err(e) = tally::reweight::check_anchor_fractions(a) {
                self.problem(format!("run.reweight_anchors = {a:?}: {e}"));
            }
        }
    }

    /// Scenes that cannot exist: particles packed beyond random close
    /// packing, a central zone larger than the cap's top, a source larger
    /// than its die.
    fn physical_limits(
        &mut self,
        spec: &SceneSpec,
        source: Option<&SourceModel>,
        cap: Option<&Cap>,
        die: Option<&Die>,
    ) {
        let fractions: Vec<(usize, f64)> = spec
            .cap
            .components
            .iter()
            .enumerate()
            .filter_map(|(i, c)| match c {
                // Fractions outside [0, 1) are refused by their own check.
                ComponentSpec::Particles(p) if check_volume_fraction(p.volume_fraction).is_ok() => {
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

        // A mesh cap's top is checked by trace against the mesh.
        if let Some(cap) = cap {
            let zone = spec.tally.central_zone_mm;
            if zone.iter().all(|x| x.is_finite() && *x > 0.0) {
                self.ok(check_central_zone(zone, cap.top_half_extent_mm()), |e| e);
            }
        }

        let (Some(d), Some(source)) = (die, source) else {
            return;
        };
        let [dw, dd] = d.size_mm;
        let fits = |x: f64, lim: f64| x <= lim * (1.0 + FIT_TOLERANCE);
        match source.shape {
            SourceShape::Square {
                width_mm: w,
                depth_mm: h,
            } => {
                if !(fits(w, dw) && fits(h, dd)) {
                    self.problem(format!(
                        "source.size_mm = [{w}, {h}] is larger than die.size_mm = [{dw}, {dd}]: \
                         the source is the die's emitting top; make it at most the die"
                    ));
                }
            }
            SourceShape::Disk { radius_mm: r } => {
                if !(fits(2.0 * r, dw) && fits(2.0 * r, dd)) {
                    self.problem(format!(
                        "source.radius_mm = {r} is larger than the die (die.size_mm = [{dw}, {dd}]): \
                         the source is the die's emitting top; give a radius of at most {}",
                        dw.min(dd) / 2.0
                    ));
                }
            }
            SourceShape::Point => {}
        }
    }
}
