//! Mie phase functions: normalisation ∫ p dΩ = 1 of the analytic p, and the
//! adaptive tables' fidelity to it (including the x ≈ 160 diffraction peak).

use medium::complex::C64;
use medium::mie::mie;
use medium::phase::TabulatedPhase;

/// Composite Simpson in θ of f(cos θ) sin θ over [0, π], times 2π.
fn sphere_integral(f: impl Fn(f64) -> f64, panels: usize) -> f64 {
    let h = std::f64::consts::PI / panels as f64;
    let g = |t: f64| f(t.cos()) * t.sin();
    let mut s = g(0.0) + g(std::f64::consts::PI);
    for j in 1..panels {
        s += g(j as f64 * h) * if j % 2 == 1 { 4.0 } else { 2.0 };
    }
    2.0 * std::f64::consts::PI * s * h / 3.0
}

#[test]
fn mie_phase_function_is_normalised_over_the_sphere() {
    for (x, n, k) in [
        (0.5, 1.5, 0.0),
        (1.0, 2.0 / 1.5, 1e-3),
        (30.0, 2.0 / 1.5, 0.0),
        (160.0, 2.0 / 1.5, 1e-4),
        (100.0, 1.5, 0.1),
    ] {
        let c = mie(x, C64::new(n, k)).unwrap();
        let e = c.efficiencies();
        let panels = (200.0 * x).max(2000.0) as usize & !1;
        let total = sphere_integral(|mu| c.phase_function(mu, e.qsca), panels);
        assert!((total - 1.0).abs() < 1e-6, "x={x}: ∫p dΩ = {total}");
        let mean_cos = sphere_integral(|mu| mu * c.phase_function(mu, e.qsca), panels);
        assert!(
            (mean_cos - e.g).abs() < 1e-6,
            "x={x}: ∫μ p dΩ = {mean_cos} vs g = {}",
            e.g
        );
    }
}

#[test]
fn adaptive_tables_follow_mie_including_the_diffraction_peak() {
    for x in [1.0, 30.0, 160.0, 400.0] {
        let c = mie(x, C64::new(2.0 / 1.5, 1e-4)).unwrap();
        let e = c.efficiencies();
        let t = TabulatedPhase::adaptive(|mu| c.intensity(mu), x).unwrap();
        // g of the table vs the Mie series.
        assert!(
            (t.g() - e.g).abs() < 1e-3,
            "x={x}: table g {} vs Mie {}",
            t.g(),
            e.g
        );
        // L1 distance between table and analytic p over the sphere.
        let panels = (400.0 * x).max(4000.0) as usize & !1;
        let l1 = sphere_integral(
            |mu| (t.pdf(mu) - c.phase_function(mu, e.qsca)).abs(),
            panels,
        );
        assert!(l1 < 2e-3, "x={x}: ∫|p_table − p| dΩ = {l1}");
        // The forward peak value itself.
        let p0 = c.phase_function(1.0, e.qsca);
        assert!(
            (t.pdf(1.0) / p0 - 1.0).abs() < 2e-3,
            "x={x}: p(0°) table {} vs {p0}",
            t.pdf(1.0)
        );
        eprintln!(
            "x = {x}: {} nodes, g table {:.6} vs Mie {:.6}, L1 {l1:.2e}",
            t.cos_theta().len(),
            t.g(),
            e.g
        );
    }
}
