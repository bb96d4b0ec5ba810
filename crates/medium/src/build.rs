//! The optics builder: a scene's spectra on its grid → [`OpticalData`].
//!
//! The CLI resolves every spectrum of the scene onto the grid (the spectra
//! crate's resolver, which reads the CSV files) and parses the EEM and
//! size-histogram files; this module does the rest, values in and values
//! out: the source's photon distribution, the reflectances, the binder, and
//! every component with its fluorescence.
//!
//! Source (physics §2.1): the power density φ_i (bin averages, any scale)
//! gives the power per bin P_i = φ_i Δλ_i and the photons per bin
//! N_i = P_i / E(λ_i) ([`spectra::power_to_photons`]); the photon pdf is
//! N_i / Σ N and the mean photon energy Σ P / Σ N.

use spectra::{density_to_per_bin, power_to_photons, WavelengthGrid};

use crate::component::{bulk, particle_bins, particles, ParticleModel};
use crate::fluorescence::{kasha, Eem};
use crate::optics::{ComponentOptics, Fluorescence, OpticalData};
use crate::phosphor::{excitation_efficiency, ThermalQuenching};
use crate::MediumError;

/// Every optical input of a scene, resolved onto its grid.
#[derive(Debug, Clone)]
pub struct OpticsInput {
    /// The scene's wavelength grid; every vector here has one value per bin.
    pub grid: WavelengthGrid,
    /// Source spectral power density per nm (bin averages; only its shape matters).
    pub source_power_density: Vec<f64>,
    /// Diffuse reflectance of the die top per bin; None = no die (0).
    pub die_reflectance: Option<Vec<f64>>,
    /// Diffuse reflectance of the substrate per bin; None = no substrate.
    pub substrate_reflectance: Option<Vec<f64>>,
    /// Real refractive index of the binder per bin.
    pub cap_index: Vec<f64>,
    /// Absorption coefficient of the binder per bin, 1/mm.
    pub cap_absorption_per_mm: Vec<f64>,
    /// The components, in scene order.
    pub components: Vec<ComponentInput>,
    /// The package's operating temperature, K (`[operating] temperature_c`):
    /// the temperature of every thermal quenching.
    pub operating_temperature_k: f64,
}

/// One component of the cap medium, resolved onto the grid.
#[derive(Debug, Clone)]
pub enum ComponentInput {
    /// Spheres: size distribution, fraction and options, and the particle
    /// index n + i k per bin.
    Particles {
        /// Size distribution, volume fraction and options.
        model: ParticleModel,
        /// Real part n_p of the particles' refractive index per bin (absolute, not relative to the
        /// binder).
        index: Vec<f64>,
        /// Imaginary part k_p of the particles' refractive index per bin.
        k: Vec<f64>,
        /// The component's re-emission, if it fluoresces.
        fluorescence: Option<FluorescenceInput>,
    },
    /// Given coefficients per bin (1/mm) and a Henyey–Greenstein g.
    Bulk {
        /// Scattering coefficient μ_s per bin, 1/mm.
        scattering_per_mm: Vec<f64>,
        /// Henyey–Greenstein asymmetry g ∈ (−1, 1).
        anisotropy: f64,
        /// Absorption coefficient μ_a per bin, 1/mm.
        absorption_per_mm: Vec<f64>,
        /// The component's re-emission, if it fluoresces.
        fluorescence: Option<FluorescenceInput>,
    },
}

/// The re-emission of a component.
#[derive(Debug, Clone)]
pub enum FluorescenceInput {
    /// A measured excitation–emission matrix.
    Eem {
        /// The matrix as read from its CSV.
        eem: Eem,
        /// Allow emission at wavelengths below the excitation (otherwise refused).
        anti_stokes: bool,
        /// Thermal quenching of every row's yield at the operating temperature.
        quenching: Option<ThermalQuenching>,
    },
    /// Kasha's rule: one emission spectrum (density per nm, bin averages)
    /// and a quantum yield per excitation bin.
    Kasha {
        /// Emission spectrum per bin (density per nm, bin averages, any scale).
        emission: Vec<f64>,
        /// Photon quantum yield per excitation bin, in [0, 1].
        quantum_yield: Vec<f64>,
        /// Allow emission at wavelengths below the excitation (otherwise refused).
        anti_stokes: bool,
        /// Relative excitation spectrum (bin averages, any scale):
        /// QY(λx) ← QY(λx) · exc(λx) / max exc.
        excitation: Option<Vec<f64>>,
        /// Thermal quenching at the operating temperature.
        quenching: Option<ThermalQuenching>,
    },
}

/// The optical data of a scene, plus notes for the user (absorbing bins an
/// EEM does not cover). Component `i` is named `cap.components[i]` in errors.
pub fn build_optics(input: OpticsInput) -> Result<(OpticalData, Vec<String>), MediumError> {
    let grid = input.grid;
    let power = density_to_per_bin(&grid, &input.source_power_density);
    let photons = power_to_photons(&grid, &power);
    let total_photons: f64 = photons.iter().sum();
    if !(total_photons > 0.0) {
        return Err(MediumError::Key {
            key: "source.spectrum".into(),
            message: format!(
                "zero over the grid {}–{} nm: nothing to emit",
                grid.min_nm(),
                grid.max_nm()
            ),
        });
    }
    let source_photon_pdf: Vec<f64> = photons.iter().map(|p| p / total_photons).collect();
    let source_mean_photon_energy_j = power.iter().sum::<f64>() / total_photons;

    let mut components = Vec::with_capacity(input.components.len());
    let mut notes = Vec::new();
    for (i, c) in input.components.into_iter().enumerate() {
        let key = format!("cap.components[{i}]");
        let comp: ComponentOptics = match c {
            ComponentInput::Particles {
                model,
                index,
                k,
                fluorescence,
            } => {
                let bins = particle_bins(&grid, &model, &index, &k, &input.cap_index, &key)?;
                let fl = fluorescence
                    .map(|f| {
                        component_fluorescence(
                            &grid,
                            f,
                            &bins.sigma_abs_mm2,
                            input.operating_temperature_k,
                            &key,
                            &mut notes,
                        )
                    })
                    .transpose()?;
                particles(&format!("particles #{i}"), bins, &model, fl)
            }
            ComponentInput::Bulk {
                scattering_per_mm,
                anisotropy,
                absorption_per_mm,
                fluorescence,
            } => {
                let fl = fluorescence
                    .map(|f| {
                        component_fluorescence(
                            &grid,
                            f,
                            &absorption_per_mm,
                            input.operating_temperature_k,
                            &key,
                            &mut notes,
                        )
                    })
                    .transpose()?;
                bulk(
                    &format!("bulk #{i}"),
                    scattering_per_mm,
                    anisotropy,
                    absorption_per_mm,
                    fl,
                    &key,
                )?
            }
        };
        components.push(comp);
    }
    let n = grid.len();
    let optics = OpticalData {
        grid,
        source_photon_pdf,
        source_mean_photon_energy_j,
        die_reflectance: input.die_reflectance.unwrap_or_else(|| vec![0.0; n]),
        substrate_reflectance: input.substrate_reflectance,
        cap_index: input.cap_index,
        cap_absorption_per_mm: input.cap_absorption_per_mm,
        components,
    };
    Ok((optics, notes))
}

/// The fluorescence of one component; `absorption` per bin (σ_abs or μ_a);
/// quenching at `temperature_k`.
fn component_fluorescence(
    grid: &WavelengthGrid,
    f: FluorescenceInput,
    absorption: &[f64],
    temperature_k: f64,
    key: &str,
    notes: &mut Vec<String>,
) -> Result<Fluorescence, MediumError> {
    let fkey = format!("{key}.fluorescence");
    let (mut fl, quenching) = match f {
        FluorescenceInput::Eem {
            eem,
            anti_stokes,
            quenching,
        } => {
            let (fl, note) = eem.to_fluorescence(grid, absorption, anti_stokes, key)?;
            notes.extend(note);
            (fl, quenching)
        }
        FluorescenceInput::Kasha {
            emission,
            mut quantum_yield,
            anti_stokes,
            excitation,
            quenching,
        } => {
            if let Some(exc) = excitation {
                let w = excitation_efficiency(
                    &exc,
                    absorption,
                    grid.centers_nm(),
                    &format!("{fkey}.excitation"),
                )?;
                for (q, w) in quantum_yield.iter_mut().zip(w) {
                    *q *= w;
                }
            }
            let fl = kasha(
                grid,
                &emission,
                &quantum_yield,
                absorption,
                anti_stokes,
                &fkey,
            )?;
            (fl, quenching)
        }
    };
    if let Some(q) = quenching {
        q.validate(&format!("{fkey}.quenching"))?;
        let factor = q.factor(temperature_k);
        for y in fl.quantum_yield.iter_mut() {
            *y *= factor;
        }
    }
    Ok(fl)
}

#[cfg(test)]
mod tests {
    use super::*;
    use spectra::photon_energy_j;

    fn input(source: Vec<f64>) -> OpticsInput {
        let grid = WavelengthGrid::uniform(400.0, 700.0, 100.0).unwrap();
        OpticsInput {
            source_power_density: source,
            die_reflectance: None,
            substrate_reflectance: Some(vec![0.5; 4]),
            cap_index: vec![1.5; 4],
            cap_absorption_per_mm: vec![0.0; 4],
            components: vec![ComponentInput::Bulk {
                scattering_per_mm: vec![1.0; 4],
                anisotropy: 0.0,
                absorption_per_mm: vec![0.0; 4],
                fluorescence: None,
            }],
            grid,
            operating_temperature_k: 298.15,
        }
    }

    #[test]
    fn the_source_is_counted_in_photons() {
        // Equal power density on bins of widths 50, 100, 100, 50 nm: the
        // photons per bin are P_i λ_i / hc, so the pdf ∝ Δλ_i λ_i.
        let (o, notes) = build_optics(input(vec![2.0; 4])).unwrap();
        assert!(notes.is_empty());
        let w = [50.0 * 400.0, 100.0 * 500.0, 100.0 * 600.0, 50.0 * 700.0];
        let total: f64 = w.iter().sum();
        for (p, w) in o.source_photon_pdf.iter().zip(w) {
            assert!((p - w / total).abs() < 1e-15, "{p} vs {}", w / total);
        }
        // ⟨E⟩ = Σ P / Σ N.
        let power: f64 = 2.0 * 300.0;
        let photons: f64 = [50.0, 100.0, 100.0, 50.0]
            .iter()
            .zip([400.0, 500.0, 600.0, 700.0])
            .map(|(dl, l)| 2.0 * dl / photon_energy_j(l))
            .sum();
        assert!((o.source_mean_photon_energy_j / (power / photons) - 1.0).abs() < 1e-14);
        assert_eq!(o.die_reflectance, vec![0.0; 4]);
        assert_eq!(o.components[0].label, "bulk #0");
    }

    #[test]
    fn a_dark_source_and_a_bad_component_name_their_key() {
        let e = build_optics(input(vec![0.0; 4])).unwrap_err().to_string();
        assert!(
            e.contains("source.spectrum") && e.contains("nothing to emit"),
            "{e}"
        );
        let mut i = input(vec![1.0; 4]);
        i.components[0] = ComponentInput::Bulk {
            scattering_per_mm: vec![1.0; 4],
            anisotropy: 1.0,
            absorption_per_mm: vec![0.0; 4],
            fluorescence: None,
        };
        let e = build_optics(i).unwrap_err().to_string();
        assert!(e.contains("cap.components[0].anisotropy"), "{e}");
    }
}
