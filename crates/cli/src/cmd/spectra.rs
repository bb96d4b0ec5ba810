//! `stokes spectra SCENE -o FILE.spectra [--set K=V] [--concentration F]`:
//! resolves every spectrum of the scene onto its grid (the spectra crate's
//! box-filter resolver), computes the Mie data of every particle component
//! and the fluorescence tables, and writes one `.spectra` file atomically
//! (temp file + rename; format: `medium::optics`, `# Format`).
//!
//! `stokes spectra --show FILE.spectra` prints a readable summary.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use medium::component::{
    bulk, particle_bins, particles, DependentScattering, ParticleModel, PhaseModel,
};
use medium::fluorescence::{kasha, Eem};
use medium::optics::{decode, encode, Provenance, SpectraFile};
use medium::size::SizeDistribution;
use medium::{ComponentOptics, Extinction, Fluorescence, OpticalData, PhaseFunction};
use spectra::{photon_energy_j, SpectrumSpec, ValueRules, WavelengthGrid};

use crate::scene::{load_scene, ComponentSpec, FluorescenceSpec, LoadedScene, SceneArgs, SizeSpec};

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
/// of the project, `trace::tally_file::write_atomic`, with the directory created.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create directory {}", dir.display()))?;
    }
    trace::tally_file::write_atomic(path, bytes).map_err(|e| anyhow::anyhow!("{e}"))
}

/// Resolves the scene's spectra and computes the optical data; also returns
/// notes for the user (zero-extended spectra, weakly absorbing bins outside an EEM).
pub fn build_optics(loaded: &LoadedScene) -> Result<(OpticalData, Vec<String>)> {
    let spec = &loaded.spec;
    let scene = loaded.path.display().to_string();
    let base = &loaded.base_dir;
    let grid = WavelengthGrid::uniform(spec.grid.min_nm, spec.grid.max_nm, spec.grid.step_nm)
        .map_err(|e| anyhow::anyhow!("{scene}: [grid]: {e}"))?;
    let n = grid.len();
    let mut notes = Vec::new();
    let mut resolve = |s: &SpectrumSpec, key: &str, rules: ValueRules| -> Result<Vec<f64>> {
        let r = s
            .resolve_detailed(base, &grid, key, rules)
            .map_err(|e| anyhow::anyhow!("{scene}: {e}"))?;
        if let Some(note) = r.note {
            notes.push(format!("{key}: {note}"));
        }
        Ok(r.values)
    };

    // Source: power density → photons per bin, P_i/E(λ_i), normalised.
    let density = resolve(
        &spec.source.spectrum,
        "source.spectrum",
        ValueRules::emission(),
    )?;
    let power: Vec<f64> = density
        .iter()
        .zip(grid.bin_widths_nm())
        .map(|(d, w)| d * w)
        .collect();
    let photons: Vec<f64> = power
        .iter()
        .zip(grid.centers_nm())
        .map(|(p, &l)| p / photon_energy_j(l))
        .collect();
    let total_photons: f64 = photons.iter().sum();
    if !(total_photons > 0.0) {
        bail!(
            "{scene}: source.spectrum is zero over the grid {}–{} nm: nothing to emit",
            grid.min_nm(),
            grid.max_nm()
        );
    }
    let source_photon_pdf: Vec<f64> = photons.iter().map(|p| p / total_photons).collect();
    let source_mean_photon_energy_j = power.iter().sum::<f64>() / total_photons;

    let reflectance = |v: Vec<f64>, key: &str| -> Result<Vec<f64>> {
        if let Some((i, r)) = v.iter().enumerate().find(|(_, r)| **r > 1.0 + 1e-12) {
            bail!(
                "{scene}: {key}: reflectance {r} at {} nm exceeds 1",
                grid.centers_nm()[i]
            );
        }
        Ok(v)
    };
    let die_reflectance = match &spec.die {
        Some(d) => reflectance(
            resolve(
                &d.reflectance,
                "die.reflectance",
                ValueRules::non_negative(),
            )?,
            "die.reflectance",
        )?,
        None => vec![0.0; n],
    };
    let substrate_reflectance = match &spec.substrate {
        Some(s) => Some(reflectance(
            resolve(
                &s.reflectance,
                "substrate.reflectance",
                ValueRules::non_negative(),
            )?,
            "substrate.reflectance",
        )?),
        None => None,
    };
    let cap_index = resolve(&spec.cap.index, "cap.index", ValueRules::positive())?;
    let cap_absorption_per_mm = resolve(
        &spec.cap.absorption_per_mm,
        "cap.absorption_per_mm",
        ValueRules::non_negative(),
    )?;

    let mut components = Vec::with_capacity(spec.cap.components.len());
    let mut eem_notes = Vec::new();
    for (i, c) in spec.cap.components.iter().enumerate() {
        let key = format!("cap.components[{i}]");
        let comp: ComponentOptics = match c {
            ComponentSpec::Particles(p) => {
                let size = match (&p.diameter_um, &p.size) {
                    (Some(d), None) => SizeDistribution::Monodisperse { diameter_um: *d },
                    (None, Some(SizeSpec::Lognormal { median_um, sigma })) => {
                        SizeDistribution::Lognormal {
                            median_um: *median_um,
                            sigma: *sigma,
                        }
                    }
                    (None, Some(SizeSpec::Histogram(file))) => {
                        let path = loaded.resolve_path(file);
                        let text = crate::scene::read_text_input(&path).with_context(|| {
                            format!("{scene}: {key}.size.histogram: cannot read the histogram")
                        })?;
                        SizeDistribution::parse_histogram(&text, &path.display().to_string())
                            .map_err(|e| anyhow::anyhow!("{scene}: {key}.size.histogram: {e}"))?
                    }
                    (Some(_), Some(_)) => {
                        bail!("{scene}: {key}: give either diameter_um or size, not both")
                    }
                    (None, None) => bail!(
                        "{scene}: {key}: the particle size is missing: give diameter_um = 15.0 or \
                         size = {{ lognormal = {{ median_um = 15, sigma = 0.35 }} }}"
                    ),
                };
                let dependent_scattering = match p.dependent_scattering.as_deref() {
                    None | Some("none") => DependentScattering::None,
                    Some("percus-yevick") => DependentScattering::PercusYevick,
                    Some(o) => bail!("{scene}: {key}.dependent_scattering = \"{o}\": expected \"none\" or \"percus-yevick\""),
                };
                let phase = match p.phase.as_deref() {
                    None | Some("mie") => PhaseModel::Mie,
                    Some("henyey-greenstein") => PhaseModel::HenyeyGreenstein,
                    Some(o) => bail!(
                        "{scene}: {key}.phase = \"{o}\": expected \"mie\" or \"henyey-greenstein\""
                    ),
                };
                let model = ParticleModel {
                    size,
                    volume_fraction: p.volume_fraction,
                    dependent_scattering,
                    phase,
                };
                let n_p = resolve(&p.index, &format!("{key}.index"), ValueRules::positive())?;
                let k_p = resolve(
                    &p.k,
                    &format!("{key}.k"),
                    ValueRules::non_negative().zero_extend(),
                )?;
                let bins = particle_bins(&grid, &model, &n_p, &k_p, &cap_index, &key)
                    .map_err(|e| anyhow::anyhow!("{scene}: {e}"))?;
                let fl = match &p.fluorescence {
                    Some(f) => {
                        let (fl, note) = fluorescence(
                            loaded,
                            &grid,
                            f,
                            &bins.sigma_abs_mm2,
                            &key,
                            &mut resolve,
                        )?;
                        eem_notes.extend(note);
                        Some(fl)
                    }
                    None => None,
                };
                particles(&format!("particles #{i}"), bins, &model, fl)
            }
            ComponentSpec::Bulk(b) => {
                let mu_s = resolve(
                    &b.scattering_per_mm,
                    &format!("{key}.scattering_per_mm"),
                    ValueRules::non_negative(),
                )?;
                let mu_a = resolve(
                    &b.absorption_per_mm,
                    &format!("{key}.absorption_per_mm"),
                    ValueRules::non_negative(),
                )?;
                let fl = match &b.fluorescence {
                    Some(f) => {
                        let (fl, note) = fluorescence(loaded, &grid, f, &mu_a, &key, &mut resolve)?;
                        eem_notes.extend(note);
                        Some(fl)
                    }
                    None => None,
                };
                bulk(&format!("bulk #{i}"), mu_s, b.anisotropy, mu_a, fl, &key)
                    .map_err(|e| anyhow::anyhow!("{scene}: {e}"))?
            }
        };
        components.push(comp);
    }
    notes.extend(eem_notes);
    let optics = OpticalData {
        grid,
        source_photon_pdf,
        source_mean_photon_energy_j,
        die_reflectance,
        substrate_reflectance,
        cap_index,
        cap_absorption_per_mm,
        components,
    };
    Ok((optics, notes))
}

/// The fluorescence of one component; `absorption` per bin (σ_abs or μ_a).
fn fluorescence(
    loaded: &LoadedScene,
    grid: &WavelengthGrid,
    f: &FluorescenceSpec,
    absorption: &[f64],
    key: &str,
    resolve: &mut impl FnMut(&SpectrumSpec, &str, ValueRules) -> Result<Vec<f64>>,
) -> Result<(Fluorescence, Option<String>)> {
    let scene = loaded.path.display().to_string();
    let fkey = format!("{key}.fluorescence");
    match f {
        FluorescenceSpec::Eem(e) => {
            let path = loaded.resolve_path(&e.eem);
            let text = crate::scene::read_text_input(&path).with_context(|| {
                format!("{scene}: {fkey}.eem: cannot read the EEM file")
            })?;
            let eem = Eem::parse_csv(&text, &path.display().to_string(), e.anti_stokes)
                .map_err(|err| anyhow::anyhow!("{err}\n(in {fkey}.eem of {scene})"))?;
            let (fl, note) = eem
                .to_fluorescence(grid, absorption, e.anti_stokes, key)
                .map_err(|err| anyhow::anyhow!("{err}\n(in {fkey}.eem of {scene})"))?;
            Ok((fl, note))
        }
        FluorescenceSpec::Kasha(k) => {
            let em = resolve(
                &k.emission,
                &format!("{fkey}.emission"),
                ValueRules::emission(),
            )?;
            let qy = resolve(
                &k.quantum_yield,
                &format!("{fkey}.quantum_yield"),
                ValueRules::non_negative().zero_extend(),
            )?;
            let fl = kasha(grid, &em, &qy, absorption, k.anti_stokes, &fkey)
                .map_err(|e| anyhow::anyhow!("{scene}: {e}"))?;
            Ok((fl, None))
        }
    }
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
                if mu_a[b].abs() <= 1e-12 * (mu_s[b] + mu_a[b]).abs() { 0.0 } else { mu_a[b] },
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
