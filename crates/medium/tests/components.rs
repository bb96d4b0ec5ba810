//! Particle components: the reference phosphor (its published-order Mie values), the
//! Percus–Yevick correction, size distributions, volume-fraction rescaling.

use medium::component::{
    bulk, particle_bins, particles, DependentScattering, ParticleModel, PhaseModel,
};
use medium::optics::Extinction;
use medium::size::SizeDistribution;
use spectra::WavelengthGrid;

fn reference_model(dep: DependentScattering, phase: PhaseModel) -> ParticleModel {
    ParticleModel {
        size: SizeDistribution::Monodisperse { diameter_um: 15.0 },
        volume_fraction: 0.12,
        dependent_scattering: dep,
        phase,
    }
}

/// Expected values: a = 7.5 µm, m = 2.0/1.5 → Q_sca ≈ 2.1, g ≈ 0.86–0.88 over
/// 450–600 nm, μ_s ≈ 25 /mm and μ_s(1−g) ≈ 3–3.6 /mm at 12 %.
#[test]
fn reference_phosphor_matches_the_field_notes() {
    let grid = WavelengthGrid::uniform(450.0, 600.0, 10.0).unwrap();
    let n = grid.len();
    let bins = particle_bins(
        &grid,
        &reference_model(DependentScattering::None, PhaseModel::Mie),
        &vec![2.0; n],
        &vec![0.0; n],
        &vec![1.5; n],
        "p",
    )
    .unwrap();
    let area = std::f64::consts::PI * 0.0075f64.powi(2);
    let n_per_mm3 = 0.12 / bins.mean_particle_volume_mm3;
    for b in 0..n {
        let qsca = bins.sigma_sca_mm2[b] / area;
        let mu_s = n_per_mm3 * bins.sigma_sca_mm2[b];
        let red = mu_s * (1.0 - bins.g[b]);
        assert!(
            (qsca - 2.1).abs() < 0.1,
            "{} nm: Q_sca = {qsca}",
            grid.centers_nm()[b]
        );
        assert!(
            (0.855..=0.885).contains(&bins.g[b]),
            "{} nm: g = {}",
            grid.centers_nm()[b],
            bins.g[b]
        );
        assert!((23.5..=26.5).contains(&mu_s), "μ_s = {mu_s}");
        assert!((2.9..=3.7).contains(&red), "μ_s(1−g) = {red}");
    }
}

/// Percus–Yevick at 12 %, 15 µm: μ_s drops (the diffraction peak, where
/// q d is small and S < 1, is suppressed) while the transport coefficient
/// μ_s(1−g) changes much less.
#[test]
fn percus_yevick_reduces_mu_s_but_not_the_transport_coefficient() {
    let grid = WavelengthGrid::uniform(450.0, 600.0, 50.0).unwrap();
    let n = grid.len();
    let run = |dep| {
        let m = reference_model(dep, PhaseModel::Mie);
        let b = particle_bins(&grid, &m, &vec![2.0; n], &vec![0.0; n], &vec![1.5; n], "p").unwrap();
        let nd = 0.12 / b.mean_particle_volume_mm3;
        (0..n)
            .map(|i| {
                (
                    nd * b.sigma_sca_mm2[i],
                    nd * b.sigma_sca_mm2[i] * (1.0 - b.g[i]),
                )
            })
            .collect::<Vec<_>>()
    };
    let ind = run(DependentScattering::None);
    let py = run(DependentScattering::PercusYevick);
    for i in 0..n {
        let (s0, t0) = ind[i];
        let (s1, t1) = py[i];
        eprintln!(
            "{} nm: mu_s {s0:.3} -> {s1:.3} /mm ({:+.1} %), mu_s(1-g) {t0:.4} -> {t1:.4} /mm ({:+.1} %)",
            grid.centers_nm()[i],
            100.0 * (s1 / s0 - 1.0),
            100.0 * (t1 / t0 - 1.0)
        );
        assert!(
            s1 < 0.9 * s0,
            "μ_s must drop by more than 10 %: {s0} → {s1}"
        );
        assert!(
            (t1 / t0 - 1.0).abs() < 0.05,
            "μ_s(1−g) must change by less than 5 %: {t0} → {t1}"
        );
    }
}

#[test]
fn set_volume_fraction_rescales_and_guards_percus_yevick() {
    let grid = WavelengthGrid::uniform(450.0, 460.0, 10.0).unwrap();
    let n = grid.len();
    for dep in [DependentScattering::None, DependentScattering::PercusYevick] {
        let m = reference_model(dep, PhaseModel::HenyeyGreenstein);
        let b =
            particle_bins(&grid, &m, &vec![2.0; n], &vec![1e-4; n], &vec![1.5; n], "p").unwrap();
        let mut c = particles("particles #0", b, &m, None);
        let mu0 = c.extinction.mu_s_per_mm();
        match dep {
            DependentScattering::None => {
                c.set_volume_fraction(0.06).unwrap();
                let mu1 = c.extinction.mu_s_per_mm();
                assert!((mu1[0] / mu0[0] - 0.5).abs() < 1e-12);
            }
            DependentScattering::PercusYevick => {
                let e = c.set_volume_fraction(0.06).unwrap_err().to_string();
                assert!(
                    e.contains("stokes spectra") && e.contains("--concentration 0.06"),
                    "{e}"
                );
                c.set_volume_fraction(0.12).unwrap();
            }
        }
        assert!(matches!(c.extinction, Extinction::Particles { .. }));
    }
    let mut b = bulk(
        "bulk #1",
        vec![1.0; n],
        0.5,
        vec![0.0; n],
        None,
        "cap.components[1]",
    )
    .unwrap();
    assert!(b.set_volume_fraction(0.1).is_err());
}

#[test]
fn lognormal_ensemble_is_sigma_sca_weighted() {
    // Narrow lognormal ≈ monodisperse; a wide one smooths but keeps Q ≈ 2.
    let grid = WavelengthGrid::uniform(500.0, 510.0, 10.0).unwrap();
    let n = grid.len();
    let mk = |size| ParticleModel {
        size,
        volume_fraction: 0.1,
        dependent_scattering: DependentScattering::None,
        phase: PhaseModel::Mie,
    };
    let mono = particle_bins(
        &grid,
        &mk(SizeDistribution::Monodisperse { diameter_um: 2.0 }),
        &vec![1.6; n],
        &vec![0.0; n],
        &vec![1.5; n],
        "p",
    )
    .unwrap();
    let narrow = particle_bins(
        &grid,
        &mk(SizeDistribution::Lognormal {
            median_um: 2.0,
            sigma: 1e-4,
        }),
        &vec![1.6; n],
        &vec![0.0; n],
        &vec![1.5; n],
        "p",
    )
    .unwrap();
    assert!((narrow.sigma_sca_mm2[0] / mono.sigma_sca_mm2[0] - 1.0).abs() < 1e-5);
    assert!((narrow.g[0] - mono.g[0]).abs() < 1e-5);
    // The table g equals the σ_sca-weighted g of the sizes.
    let wide = particle_bins(
        &grid,
        &mk(SizeDistribution::Lognormal {
            median_um: 2.0,
            sigma: 0.4,
        }),
        &vec![1.6; n],
        &vec![0.0; n],
        &vec![1.5; n],
        "p",
    )
    .unwrap();
    let tg = wide.phase[0].mean_cosine();
    assert!(
        (tg - wide.g[0]).abs() < 2e-3,
        "table g {tg} vs ensemble g {}",
        wide.g[0]
    );
}

/// The component's table for the reference particle follows the Mie series
/// (forward peak value, L1 distance over the sphere, g).
#[test]
fn component_tables_follow_mie_for_the_reference_particle() {
    use medium::complex::C64;
    let grid = WavelengthGrid::uniform(380.0, 390.0, 10.0).unwrap();
    let bins = particle_bins(
        &grid,
        &reference_model(DependentScattering::None, PhaseModel::Mie),
        &[2.0; 2],
        &[0.0; 2],
        &[1.5; 2],
        "p",
    )
    .unwrap();
    let x = medium::mie::size_parameter(15.0, 1.5, 380.0);
    let c = medium::mie::mie(x, C64::new(2.0 / 1.5, 0.0)).unwrap();
    let e = c.efficiencies();
    let p = &bins.phase[0];
    assert!(
        (p.pdf(1.0) / c.phase_function(1.0, e.qsca) - 1.0).abs() < 2e-3,
        "forward peak"
    );
    assert!((p.mean_cosine() - e.g).abs() < 1e-3);
    let panels = 200_000;
    let h = std::f64::consts::PI / panels as f64;
    let mut l1 = 0.0;
    for j in 0..panels {
        let t = (j as f64 + 0.5) * h;
        l1 += (p.pdf(t.cos()) - c.phase_function(t.cos(), e.qsca)).abs() * t.sin() * h;
    }
    l1 *= 2.0 * std::f64::consts::PI;
    assert!(l1 < 2e-3, "L1 = {l1}");
}
