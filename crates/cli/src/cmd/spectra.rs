//! `stokes spectra SCENE -o FILE.spectra [--set K=V] [--concentration F]`:
//! resolves every spectrum of the scene onto its grid (the spectra crate's
//! box-filter resolver), computes the Mie data of every particle component
//! and the fluorescence tables, and writes one `.spectra` file atomically
//! (temp file + rename; format: `medium::optics`, `# Format`).
//!
//! `stokes spectra --show FILE.spectra` prints a readable summary.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use medium::build::{ComponentInput, FluorescenceInput, OpticsInput};
use medium::component::ParticleModel;
use medium::fluorescence::Eem;
use medium::optics::{decode, encode, Provenance, SpectraFile};
use medium::size::SizeDistribution;
use medium::{Extinction, OpticalData, PhaseFunction};
use spectra::{photon_energy_j, WavelengthGrid};

use crate::scene::{
    load_scene, ComponentSpec, ComponentSpectra, FluorescenceSpec, KashaSpectra, LoadedScene,
    ParticleSizeSpec, SceneArgs,
};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The scene file (TOML, docs/reference.md); not needed with --show.
    #[arg(required_unless_present = "show")]
    pub scene: Option<PathBuf>,
    /// Override a scene key: `--set cap.height_mm=0.3` (dotted path).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Volume fraction of the first `particles` component (0.12 = 12 %).
    #[arg(long, value_name = "F", allow_negative_numbers = true)]
    pub concentration: Option<f64>,
    /// Output file (`.spectra`).
    #[arg(
        short = 'o',
        long = "output",
        value_name = "FILE.spectra",
        required_unless_present = "show"
    )]
    pub output: Option<PathBuf>,
    /// Print a summary of an existing `.spectra` file instead.
    #[arg(long, value_name = "FILE.spectra", conflicts_with_all = ["scene", "output", "set", "concentration"])]
    pub show: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    if let Some(path) = &args.show {
        let bytes = crate::scene::read_data_input(path)?;
        let file = decode(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        print!("{}", summary(path, bytes.len(), &file));
        return Ok(());
    }
    let scene = args.scene.clone().context("a SCENE file is required")?;
    let output = args.output.clone().context("-o FILE.spectra is required")?;
    let loaded = load_scene(&SceneArgs {
        scene,
        set: args.set.clone(),
        concentration: args.concentration,
    })?;
    crate::files::guard_scene_output(&output, crate::files::Kind::Spectra, &loaded, &[])?;
    let (optics, notes) = build_optics(&loaded)?;
    for n in &notes {
        eprintln!("note: {n}");
    }
    let optical = crate::trace_setup::optical_scene_json(&loaded.spec);
    let file = SpectraFile {
        provenance: Provenance {
            producer: format!("stokes {}", env!("CARGO_PKG_VERSION")),
            scene_name: loaded.spec.name.clone(),
            scene_json: serde_json::to_string(&loaded.spec)?,
            optical_scene_sha256: Provenance::optical_hash(&optical),
            optical_scene_json: optical,
        },
        optics,
    };
    write_atomically(&output, &encode(&file))?;
    eprintln!(
        "wrote {} ({} bins, {} components)",
        output.display(),
        file.optics.grid.len(),
        file.optics.components.len()
    );
    Ok(())
}

/// Writes `bytes` atomically (temp file, fsync, rename): the one atomic writer
/// of the project, `tally::write_atomic`, with the directory created.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create directory {}", dir.display()))?;
    }
    tally::write_atomic(path, bytes).map_err(|e| anyhow::anyhow!("{e}"))
}

/// The scene's optical data (`medium::build`, from the spectra the scene
/// resolved onto its grid and the EEM and size-histogram files it names);
/// also returns notes for the user (zero-extended spectra, weakly absorbing
/// bins outside an EEM).
pub fn build_optics(loaded: &LoadedScene) -> Result<(OpticalData, Vec<String>)> {
    let spec = &loaded.spec;
    let model = &loaded.model;
    let s = &model.spectra;
    let scene = loaded.path.display().to_string();
    let mut components = Vec::with_capacity(spec.cap.components.len());
    for (i, (c, cs)) in spec.cap.components.iter().zip(&s.components).enumerate() {
        let key = format!("cap.components[{i}]");
        let fluorescence_of = |f| fluorescence(loaded, f, cs, &key);
        components.push(match (c, cs) {
            (ComponentSpec::Particles(p), ComponentSpectra::Particles { index, k, .. }) => {
                ComponentInput::Particles {
                    model: ParticleModel {
                        size: size_distribution(loaded, &p.size, &key)?,
                        volume_fraction: p.volume_fraction,
                        dependent_scattering: p.dependent_scattering.unwrap_or_default(),
                        phase: p.phase.unwrap_or_default(),
                    },
                    index: index.clone(),
                    k: k.clone(),
                    fluorescence: fluorescence_of(p.fluorescence.as_ref())?,
                }
            }
            (
                ComponentSpec::Bulk(b),
                ComponentSpectra::Bulk {
                    scattering_per_mm,
                    absorption_per_mm,
                    ..
                },
            ) => ComponentInput::Bulk {
                scattering_per_mm: scattering_per_mm.clone(),
                anisotropy: b.anisotropy,
                absorption_per_mm: absorption_per_mm.clone(),
                fluorescence: fluorescence_of(b.fluorescence.as_ref())?,
            },
            _ => bail!("internal error: {scene}: {key}: its resolved spectra are of another kind"),
        });
    }
    let input = OpticsInput {
        grid: model.grid.clone(),
        source_power_density: s.source.clone(),
        die_reflectance: s.die_reflectance.clone(),
        substrate_reflectance: s.substrate_reflectance.clone(),
        cap_index: s.cap_index.clone(),
        cap_absorption_per_mm: s.cap_absorption_per_mm.clone(),
        components,
        operating_temperature_k: medium::phosphor::operating_temperature_k(
            spec.operating
                .as_ref()
                .map_or(medium::phosphor::DEFAULT_OPERATING_TEMPERATURE_C, |o| {
                    o.temperature_c
                }),
            "operating.temperature_c",
        )
        .map_err(|e| anyhow::anyhow!("{scene}: {e}"))?,
    };
    let (optics, eem_notes) =
        medium::build::build_optics(input).map_err(|e| anyhow::anyhow!("{scene}: {e}"))?;
    let notes = s.notes.iter().cloned().chain(eem_notes).collect();
    Ok((optics, notes))
}

/// The size distribution of a `particles` component (a histogram is read
/// from its file).
fn size_distribution(
    loaded: &LoadedScene,
    size: &ParticleSizeSpec,
    key: &str,
) -> Result<SizeDistribution> {
    Ok(match size {
        ParticleSizeSpec::Diameter { diameter_um } => SizeDistribution::Monodisperse {
            diameter_um: *diameter_um,
        },
        ParticleSizeSpec::Lognormal { median_um, sigma } => SizeDistribution::Lognormal {
            median_um: *median_um,
            sigma: *sigma,
        },
        ParticleSizeSpec::DValues {
            d10_um,
            d50_um,
            d90_um,
            basis,
        } => medium::phosphor::lognormal_from_d_values(
            *d10_um,
            *d50_um,
            *d90_um,
            basis.unwrap_or_default(),
            &format!("{key}.size.d_values"),
        )
        .map_err(|e| anyhow::anyhow!("{}: {e}", loaded.path.display()))?,
        ParticleSizeSpec::Histogram { file } => {
            let scene = loaded.path.display();
            let path = loaded.resolve_path(file);
            let text = crate::scene::read_text_input(&path).with_context(|| {
                format!("{scene}: {key}.size.histogram: cannot read the histogram")
            })?;
            SizeDistribution::parse_histogram(&text, &path.display().to_string())
                .map_err(|e| anyhow::anyhow!("{scene}: {key}.size.histogram: {e}"))?
        }
    })
}

/// The fluorescence of one component: an EEM read from its file, or the
/// Kasha spectra the scene resolved.
fn fluorescence(
    loaded: &LoadedScene,
    f: Option<&FluorescenceSpec>,
    spectra: &ComponentSpectra,
    key: &str,
) -> Result<Option<FluorescenceInput>> {
    let scene = loaded.path.display().to_string();
    let fkey = format!("{key}.fluorescence");
    Ok(match f {
        None => None,
        Some(FluorescenceSpec::Eem(e)) => {
            let path = loaded.resolve_path(&e.eem);
            let text = crate::scene::read_text_input(&path)
                .with_context(|| format!("{scene}: {fkey}.eem: cannot read the EEM file"))?;
            let eem = Eem::parse_csv(&text, &path.display().to_string(), e.anti_stokes)
                .map_err(|err| anyhow::anyhow!("{err}\n(in {fkey}.eem of {scene})"))?;
            Some(FluorescenceInput::Eem {
                eem,
                anti_stokes: e.anti_stokes,
                quenching: e.quenching,
            })
        }
        Some(FluorescenceSpec::Kasha(k)) => {
            let KashaSpectra {
                emission,
                quantum_yield,
                excitation,
            } = spectra.kasha().cloned().with_context(|| {
                format!("internal error: {scene}: {fkey}: the Kasha spectra were not resolved")
            })?;
            Some(FluorescenceInput::Kasha {
                emission,
                quantum_yield,
                anti_stokes: k.anti_stokes,
                excitation,
                quenching: k.quenching,
            })
        }
    })
}

/// Nearest grid bin to λ.
fn nearest(grid: &WavelengthGrid, lambda_nm: f64) -> usize {
    let c = grid.centers_nm();
    (0..c.len())
        .min_by(|&a, &b| {
            (c[a] - lambda_nm)
                .abs()
                .total_cmp(&(c[b] - lambda_nm).abs())
        })
        .unwrap()
}

fn range(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        })
}

/// The human-readable summary printed by `--show`.
pub fn summary(path: &Path, bytes: usize, f: &SpectraFile) -> String {
    use std::fmt::Write;
    let o = &f.optics;
    let g = &o.grid;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: stokes .spectra format v{}, {bytes} bytes",
        path.display(),
        medium::optics::FORMAT_VERSION
    );
    let _ = writeln!(
        s,
        "producer: {}; scene: {}",
        f.provenance.producer, f.provenance.scene_name
    );
    let _ = writeln!(
        s,
        "grid: {} bins, {}–{} nm",
        g.len(),
        g.min_nm(),
        g.max_nm()
    );
    let peak = (0..g.len())
        .max_by(|&a, &b| o.source_photon_pdf[a].total_cmp(&o.source_photon_pdf[b]))
        .unwrap();
    let _ = writeln!(
        s,
        "source: photon pdf peaks at {} nm; mean photon energy {:.4e} J (≙ {:.1} nm)",
        g.centers_nm()[peak],
        o.source_mean_photon_energy_j,
        photon_energy_j(1.0) / o.source_mean_photon_energy_j
    );
    let (a, b) = range(&o.die_reflectance);
    let _ = writeln!(s, "die reflectance: {a}–{b}");
    match &o.substrate_reflectance {
        Some(r) => {
            let (a, b) = range(r);
            let _ = writeln!(s, "substrate reflectance: {a}–{b}");
        }
        None => {
            let _ = writeln!(s, "substrate: none");
        }
    }
    let (a, b) = range(&o.cap_index);
    let (c, d) = range(&o.cap_absorption_per_mm);
    let _ = writeln!(s, "binder: index {a}–{b}, absorption {c}–{d} /mm");
    let probes: Vec<usize> = {
        let mut v: Vec<usize> = [400.0, 450.0, 500.0, 550.0, 600.0, 650.0, 700.0]
            .iter()
            .map(|&l| nearest(g, l))
            .collect();
        v.dedup();
        v
    };
    for c in &o.components {
        let mu_s = c.extinction.mu_s_per_mm();
        let mu_a = c.extinction.mu_a_per_mm();
        let _ = write!(s, "component {}:", c.label);
        match &c.extinction {
            Extinction::Particles {
                mean_particle_volume_mm3,
                volume_fraction,
                structure_factor_volume_fraction,
                ..
            } => {
                let d_um = (6.0 * mean_particle_volume_mm3 / std::f64::consts::PI).cbrt() * 1e3;
                let _ = writeln!(
                    s,
                    " volume fraction {volume_fraction}, mean particle volume {mean_particle_volume_mm3:.4e} mm³ \
                     (volume-equivalent diameter {d_um:.3} µm), N = {:.4e} /mm³, Percus–Yevick: {}",
                    volume_fraction / mean_particle_volume_mm3,
                    match structure_factor_volume_fraction {
                        Some(f0) => format!("at f = {f0} (valid only there)"),
                        None => "no".into(),
                    }
                );
            }
            Extinction::Bulk { .. } => {
                let _ = writeln!(s, " bulk coefficients");
            }
        }
        let nodes: Vec<usize> = c
            .phase
            .iter()
            .filter_map(|p| match p {
                PhaseFunction::Tabulated(t) => Some(t.cos_theta().len()),
                _ => None,
            })
            .collect();
        let kind = match c.phase.first() {
            Some(PhaseFunction::Tabulated(_)) => {
                format!(
                    "tabulated Mie, {}–{} nodes per bin",
                    nodes.iter().min().unwrap_or(&0),
                    nodes.iter().max().unwrap_or(&0)
                )
            }
            Some(PhaseFunction::HenyeyGreenstein { .. }) => "Henyey–Greenstein".into(),
            Some(PhaseFunction::Isotropic) => "isotropic".into(),
            None => "none".into(),
        };
        let _ = writeln!(s, "  phase function: {kind}");
        let _ = writeln!(
            s,
            "  {:>8} {:>12} {:>12} {:>8} {:>6}",
            "λ nm", "mu_s /mm", "mu_a /mm", "g", "QY"
        );
        for &b in &probes {
            let qy = c
                .fluorescence
                .as_ref()
                .map(|f| format!("{:.3}", f.quantum_yield[b]))
                .unwrap_or_else(|| "-".into());
            let _ = writeln!(
                s,
                "  {:>8} {:>12.5} {:>12.5e} {:>8.4} {:>6}",
                g.centers_nm()[b],
                mu_s[b],
                // A Mie absorption that is rounding of σ_ext − σ_sca (below
                // 1e-12 of the extinction) is shown as the zero it is.
                if mu_a[b].abs() <= 1e-12 * (mu_s[b] + mu_a[b]).abs() {
                    0.0
                } else {
                    mu_a[b]
                },
                c.phase[b].mean_cosine(),
                qy
            );
        }
        match &c.fluorescence {
            Some(f) => {
                let absorbing: Vec<f64> = (0..g.len())
                    .filter(|&k| mu_a[k] > 0.0 && f.quantum_yield[k] > 0.0)
                    .map(|k| f.quantum_yield[k])
                    .collect();
                let (a, b) = range(&absorbing);
                let n = g.len();
                let mean_em = |k: usize| -> f64 {
                    (0..n)
                        .map(|m| f.emission_pdf[k * n + m] * g.centers_nm()[m])
                        .sum()
                };
                let kk = (0..n).max_by(|&a, &b| mu_a[a].total_cmp(&mu_a[b])).unwrap();
                let _ = writeln!(
                    s,
                    "  fluorescence: QY {a:.4}–{b:.4} over the {} absorbing bins; at the absorption peak ({} nm) the \
                     mean emission wavelength is {:.1} nm",
                    absorbing.len(),
                    g.centers_nm()[kk],
                    mean_em(kk)
                );
            }
            None => {
                let _ = writeln!(s, "  fluorescence: none (absorption is heat)");
            }
        }
    }
    s
}
