//! Benchmark (run on demand): time to compute the reference study's Mie data
//! — 81 bins (380–780 nm, 5 nm), 15 µm spheres, n = 2.0 + i k(λ) in n = 1.5,
//! cross-sections and adaptive phase tables — on one core.
//!
//! `cargo test --release -p medium --test bench_reference_mie -- --ignored --nocapture`

use std::time::Instant;

use medium::component::{particle_bins, DependentScattering, ParticleModel, PhaseModel};
use medium::size::SizeDistribution;
use spectra::WavelengthGrid;

#[test]
#[ignore]
fn bench_reference_study_mie() {
    let grid = WavelengthGrid::uniform(380.0, 780.0, 5.0).unwrap();
    let n = grid.len();
    let sigma = 60.0 / (2.0 * (2.0f64 * 2.0f64.ln()).sqrt());
    let k: Vec<f64> = grid
        .centers_nm()
        .iter()
        .map(|l| 2e-4 * (-(l - 455.0) * (l - 455.0) / (2.0 * sigma * sigma)).exp())
        .collect();
    for (label, dep, phase) in [
        ("Mie tables", DependentScattering::None, PhaseModel::Mie),
        (
            "HG (no tables)",
            DependentScattering::None,
            PhaseModel::HenyeyGreenstein,
        ),
        (
            "Mie tables + Percus-Yevick",
            DependentScattering::PercusYevick,
            PhaseModel::Mie,
        ),
    ] {
        let model = ParticleModel {
            size: SizeDistribution::Monodisperse { diameter_um: 15.0 },
            volume_fraction: 0.12,
            dependent_scattering: dep,
            phase,
        };
        let mut best = f64::INFINITY;
        let mut nodes = 0;
        for _ in 0..3 {
            let t = Instant::now();
            let b = particle_bins(&grid, &model, &vec![2.0; n], &k, &vec![1.5; n], "p").unwrap();
            best = best.min(t.elapsed().as_secs_f64());
            nodes = b
                .phase
                .iter()
                .map(|p| match p {
                    medium::PhaseFunction::Tabulated(t) => t.cos_theta().len(),
                    _ => 0,
                })
                .sum();
        }
        println!("reference Mie data, {label}: {:.3} s (best of 3, one core), {nodes} table nodes in total", best);
    }
    // A lognormal (median 15 µm, σ = 0.35) on 9 bins (380–780 nm every 50 nm).
    let g9 = WavelengthGrid::uniform(380.0, 780.0, 50.0).unwrap();
    let model = ParticleModel {
        size: SizeDistribution::Lognormal {
            median_um: 15.0,
            sigma: 0.35,
        },
        volume_fraction: 0.12,
        dependent_scattering: DependentScattering::None,
        phase: PhaseModel::Mie,
    };
    let t = Instant::now();
    particle_bins(&g9, &model, &[2.0; 9], &[1e-4; 9], &[1.5; 9], "p").unwrap();
    println!(
        "lognormal σ = 0.35, Mie tables: {:.3} s per bin",
        t.elapsed().as_secs_f64() / 9.0
    );
}
