//! Components of a cap medium → [`ComponentOptics`] (physics §2.5).
//!
//! - `particles`: spheres with a size distribution and complex index
//!   n_p(λ) + i k_p(λ) in a binder of index n_host(λ), at volume fraction f.
//!   Per grid bin (Mie at the bin centre with the bin-averaged indices):
//!   σ_sca = Σ_i w_i Q_sca,i π d_i²/4, σ_abs likewise (number weights w_i,
//!   see [`crate::size`]); the phase function is the σ_sca-weighted mixture
//!   of the sizes' Mie phase functions, tabulated on an adaptive grid
//!   ([`TabulatedPhase::adaptive`]), or Henyey–Greenstein with the ensemble
//!   g. μ_s = N σ_sca, μ_a = N σ_abs, N = f / V̄ (trace computes these).
//! - With `dependent_scattering = "percus-yevick"` the scattered intensity
//!   of each bin is multiplied by S(q) ([`crate::dense`]), q d = 4 x_v sin(θ/2)
//!   with x_v the size parameter of the volume-mean diameter:
//!   σ_sca ← σ_sca ∫ i S dΩ / ∫ i dΩ, and the phase function and g are
//!   those of i·S. The result is only valid at that f.
//! - `bulk`: μ_s(λ), HG g, μ_a(λ) given directly.

use serde::{Deserialize, Serialize};
use spectra::WavelengthGrid;

use crate::complex::C64;
use crate::dense::percus_yevick;
use crate::mie::{mie, size_parameter, MieCoefficients};
use crate::optics::{ComponentOptics, Extinction, Fluorescence};
use crate::phase::{PhaseFunction, TabulatedPhase};
use crate::size::SizeDistribution;
use crate::MediumError;

/// Interference correction for dense packing (scene key
/// `dependent_scattering`: `"none"`, `"percus-yevick"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DependentScattering {
    /// Independent scattering (default): the particles' cross-sections as they are.
    #[default]
    None,
    /// Percus–Yevick hard-sphere structure factor S(q) at the component's volume fraction.
    PercusYevick,
}

/// How the particles' phase function is represented (scene key `phase`:
/// `"mie"`, `"henyey-greenstein"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PhaseModel {
    /// Tabulated Mie phase function (default).
    #[default]
    Mie,
    /// Henyey–Greenstein with the Mie asymmetry g (for comparison).
    HenyeyGreenstein,
}

/// The one rule for a particle volume fraction: f ∈ [0, 1). The error reads
/// after the key: "`KEY = `1.2 must be in [0, 1) (0.12 = 12 %)".
pub fn check_volume_fraction(f: f64) -> Result<(), String> {
    if f.is_finite() && (0.0..1.0).contains(&f) {
        Ok(())
    } else {
        Err(format!("{f} must be in [0, 1) (0.12 = 12 %)"))
    }
}

/// The one rule for a Henyey–Greenstein asymmetry: g ∈ (−1, 1). The error
/// reads after the key, like [`check_volume_fraction`]'s.
pub fn check_anisotropy(g: f64) -> Result<(), String> {
    if g.is_finite() && g > -1.0 && g < 1.0 {
        Ok(())
    } else {
        Err(format!("{g} must be a Henyey–Greenstein g in (−1, 1)"))
    }
}

/// The particle model of one `particles` component.
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleModel {
    /// Particle diameters.
    pub size: SizeDistribution,
    /// Volume fraction f ∈ [0, 1).
    pub volume_fraction: f64,
    /// Correction for dense packing.
    pub dependent_scattering: DependentScattering,
    /// How the phase function is represented.
    pub phase: PhaseModel,
}

/// Per-bin results of a particle component.
#[derive(Debug, Clone)]
pub struct ParticleBins {
    /// Scattering cross-section per particle per bin (number-weighted over sizes), mm².
    pub sigma_sca_mm2: Vec<f64>,
    /// Absorption cross-section per particle per bin (number-weighted over sizes), mm².
    pub sigma_abs_mm2: Vec<f64>,
    /// Asymmetry g per bin (of the phase function actually used).
    pub g: Vec<f64>,
    /// Phase function per bin.
    pub phase: Vec<PhaseFunction>,
    /// Size parameter setting the table resolution per bin (largest size, or +2σ of a lognormal).
    pub x_max: Vec<f64>,
    /// Number-weighted mean particle volume V̄, mm³ (N = f / V̄).
    pub mean_particle_volume_mm3: f64,
}

/// Mie data of the whole size distribution at one wavelength.
struct Ensemble {
    nodes: Vec<(f64, f64, MieCoefficients)>, // (diameter µm, number weight, coefficients)
    sigma_sca_mm2: f64,
    sigma_abs_mm2: f64,
    g: f64,
    /// Size parameter that sets the table resolution.
    x_max: f64,
}

fn ensemble(
    size: &SizeDistribution,
    lambda_nm: f64,
    n_p: f64,
    k_p: f64,
    n_h: f64,
) -> Result<Ensemble, MediumError> {
    let m = C64::new(n_p / n_h, k_p / n_h);
    let (mut sca, mut abs, mut gs) = (0.0, 0.0, 0.0);
    let x_max = size_parameter(size.resolution_diameter_um(), n_h, lambda_nm);
    let mut nodes = Vec::new();
    for (d_um, w) in size.nodes() {
        let x = size_parameter(d_um, n_h, lambda_nm);
        let c = mie(x, m)?;
        let e = c.efficiencies();
        let area_mm2 = std::f64::consts::PI * 0.25 * (d_um * 1e-3).powi(2);
        sca += w * e.qsca * area_mm2;
        abs += w * e.qabs * area_mm2;
        gs += w * e.qsca * area_mm2 * e.g;
        nodes.push((d_um, w, c));
    }
    Ok(Ensemble {
        nodes,
        sigma_sca_mm2: sca,
        sigma_abs_mm2: abs,
        g: if sca > 0.0 { gs / sca } else { 0.0 },
        x_max,
    })
}

impl Ensemble {
    /// ∫ Σ w i(μ) dμ over [−1, 1] in closed form: Q_sca x²/2 per sphere,
    /// since σ_sca = (2π/k²) ∫ i dμ and σ_sca = Q_sca π (d/2)², k d/2 = x.
    fn integrated_intensity(&self) -> f64 {
        self.nodes
            .iter()
            .map(|(_, w, c)| w * c.efficiencies().qsca * c.x * c.x * 0.5)
            .sum()
    }

    /// Number-weighted intensity Σ w_i d_i²-scaled i_i(μ): proportional to the
    /// ensemble's dσ/dΩ (all sizes share k, so i/k² ∝ i).
    fn intensities(&self, mus: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; mus.len()];
        for (_, w, c) in &self.nodes {
            for (o, v) in out.iter_mut().zip(c.intensities(mus)) {
                *o += w * v;
            }
        }
        out
    }
}

/// Mie cross-sections and phase functions of a particle component per bin.
/// `n_particle`, `k_particle`, `n_host` are bin averages on `grid`.
pub fn particle_bins(
    grid: &WavelengthGrid,
    model: &ParticleModel,
    n_particle: &[f64],
    k_particle: &[f64],
    n_host: &[f64],
    key: &str,
) -> Result<ParticleBins, MediumError> {
    model.size.validate(key)?;
    let f = model.volume_fraction;
    check_volume_fraction(f).map_err(|message| MediumError::Key {
        key: format!("{key}.volume_fraction"),
        message,
    })?;
    if model.dependent_scattering == DependentScattering::PercusYevick && f > 0.55 {
        return Err(MediumError::Key {
            key: format!("{key}.dependent_scattering"),
            message: format!(
                "Percus–Yevick is valid up to a volume fraction of about 0.55 (got {f})"
            ),
        });
    }
    let n = grid.len();
    for (name, v) in [
        ("index", n_particle),
        ("k", k_particle),
        ("cap.index", n_host),
    ] {
        if v.len() != n {
            return Err(MediumError::Invalid(format!(
                "{key}: {name} has {} values for {n} bins",
                v.len()
            )));
        }
    }
    let d_v = model.size.volume_mean_diameter_um();
    let mut out = ParticleBins {
        sigma_sca_mm2: Vec::with_capacity(n),
        sigma_abs_mm2: Vec::with_capacity(n),
        g: Vec::with_capacity(n),
        phase: Vec::with_capacity(n),
        x_max: Vec::with_capacity(n),
        mean_particle_volume_mm3: model.size.mean_volume_mm3(),
    };
    for (b, &lambda_nm) in grid.centers_nm().iter().enumerate() {
        let (np, kp, nh) = (n_particle[b], k_particle[b], n_host[b]);
        if !(np > 0.0 && kp >= 0.0 && nh > 0.0) {
            return Err(MediumError::Key {
                key: key.to_string(),
                message: format!("at {lambda_nm} nm the indices n = {np}, k = {kp}, binder n = {nh} are not physical"),
            });
        }
        let ens = ensemble(&model.size, lambda_nm, np, kp, nh).map_err(|e| MediumError::Key {
            key: key.to_string(),
            message: format!("Mie at {lambda_nm} nm: {e}"),
        })?;
        let table_err =
            |e: String| MediumError::Invalid(format!("{key}: phase table at {lambda_nm} nm: {e}"));
        let (sigma_sca, g, phase) = match model.dependent_scattering {
            DependentScattering::None => {
                let phase = match model.phase {
                    PhaseModel::Mie => PhaseFunction::Tabulated(
                        TabulatedPhase::adaptive_batch(|mus| ens.intensities(mus), ens.x_max)
                            .map_err(table_err)?,
                    ),
                    PhaseModel::HenyeyGreenstein => PhaseFunction::HenyeyGreenstein { g: ens.g },
                };
                (ens.sigma_sca_mm2, ens.g, phase)
            }
            DependentScattering::PercusYevick => {
                let x_v = size_parameter(d_v, nh, lambda_nm);
                let s_of =
                    |mu: f64| percus_yevick(4.0 * x_v * (0.5 * (1.0 - mu)).max(0.0).sqrt(), f);
                let table = TabulatedPhase::adaptive_batch(
                    |mus| {
                        ens.intensities(mus)
                            .into_iter()
                            .zip(mus)
                            .map(|(i, &mu)| i * s_of(mu))
                            .collect()
                    },
                    ens.x_max,
                )
                .map_err(table_err)?;
                // σ_sca,PY / σ_sca = ∫ i S dμ / ∫ i dμ. The numerator by the
                // trapezoid on the table's nodes, which are placed for i S;
                // the denominator exactly, ∫ i dμ = Q_sca x²/2 per sphere
                // (σ_sca = 2π/k² ∫ i dμ): the nodes of i S under-resolve the
                // forward peak of i that S removes, and the trapezoid of i on
                // them overestimated it (−0.5 % in μ_s at f = 0.35, x ≈ 21).
                let mut with_s = 0.0;
                let mut prev: Option<(f64, f64)> = None;
                let all_i = ens.intensities(&table.cos_theta());
                for (&mu, &i) in table.cos_theta().iter().zip(&all_i) {
                    let is = i * s_of(mu);
                    if let Some((m0, is0)) = prev {
                        with_s += 0.5 * (mu - m0) * (is0 + is);
                    }
                    prev = Some((mu, is));
                }
                let without = ens.integrated_intensity();
                let ratio = if without > 0.0 { with_s / without } else { 1.0 };
                let g = table.g();
                let phase = match model.phase {
                    PhaseModel::Mie => PhaseFunction::Tabulated(table),
                    PhaseModel::HenyeyGreenstein => PhaseFunction::HenyeyGreenstein { g },
                };
                (ens.sigma_sca_mm2 * ratio, g, phase)
            }
        };
        out.sigma_sca_mm2.push(sigma_sca);
        out.sigma_abs_mm2.push(ens.sigma_abs_mm2);
        out.g.push(g);
        out.phase.push(phase);
        out.x_max.push(ens.x_max);
    }
    Ok(out)
}

/// A `particles` component from its per-bin Mie data.
pub fn particles(
    label: &str,
    bins: ParticleBins,
    model: &ParticleModel,
    fluorescence: Option<Fluorescence>,
) -> ComponentOptics {
    ComponentOptics {
        label: label.to_string(),
        extinction: Extinction::Particles {
            sigma_sca_mm2: bins.sigma_sca_mm2,
            sigma_abs_mm2: bins.sigma_abs_mm2,
            mean_particle_volume_mm3: bins.mean_particle_volume_mm3,
            volume_fraction: model.volume_fraction,
            structure_factor_volume_fraction: match model.dependent_scattering {
                DependentScattering::None => None,
                DependentScattering::PercusYevick => Some(model.volume_fraction),
            },
        },
        phase: bins.phase,
        fluorescence,
    }
}

/// A `bulk` component: given μ_s, μ_a (1/mm, per bin) and HG anisotropy g.
pub fn bulk(
    label: &str,
    mu_s_per_mm: Vec<f64>,
    anisotropy: f64,
    mu_a_per_mm: Vec<f64>,
    fluorescence: Option<Fluorescence>,
    key: &str,
) -> Result<ComponentOptics, MediumError> {
    check_anisotropy(anisotropy).map_err(|message| MediumError::Key {
        key: format!("{key}.anisotropy"),
        message,
    })?;
    for (name, v) in [
        ("scattering_per_mm", &mu_s_per_mm),
        ("absorption_per_mm", &mu_a_per_mm),
    ] {
        if v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(MediumError::Key {
                key: format!("{key}.{name}"),
                message: "coefficients must be finite and ≥ 0 (1/mm)".into(),
            });
        }
    }
    let phase = if anisotropy == 0.0 {
        PhaseFunction::Isotropic
    } else {
        PhaseFunction::HenyeyGreenstein { g: anisotropy }
    };
    Ok(ComponentOptics {
        label: label.to_string(),
        extinction: Extinction::Bulk {
            mu_s_per_mm: mu_s_per_mm.clone(),
            mu_a_per_mm,
        },
        phase: vec![phase; mu_s_per_mm.len()],
        fluorescence,
    })
}
