//! The reference EEM `data/scenes/white-led-eem.csv` (written by
//! `pipelines/make_eem.py`) against the physics §3 formula, and its resampling.

use medium::fluorescence::Eem;
use spectra::WavelengthGrid;

const CSV: &str = include_str!("../../../data/scenes/white-led-eem.csv");

#[test]
fn reference_eem_follows_the_spec_formula() {
    let e = Eem::parse_csv(CSV, "white-led-eem.csv", false).unwrap();
    assert_eq!(
        e.excitation_nm,
        (0..33).map(|i| 380.0 + 5.0 * i as f64).collect::<Vec<_>>()
    );
    assert_eq!(
        e.emission_nm,
        (0..81).map(|i| 380.0 + 5.0 * i as f64).collect::<Vec<_>>()
    );
    for (j, &lx) in e.excitation_nm.iter().enumerate() {
        let c = 545.0 + 0.5 * (lx - 400.0);
        let s = 45.0 + 0.25 * (lx - 400.0);
        // Shape: ratio to the Gaussian is one constant (the renormalisation) above λx, zero below.
        let mut scale = None;
        for (col, &le) in e.emission_nm.iter().enumerate() {
            let v = e.rows[j][col];
            if le < lx {
                assert_eq!(v, 0.0, "λx={lx} λe={le}");
                continue;
            }
            let gauss = (-0.5 * ((le - c) / s).powi(2)).exp();
            let r = v / gauss;
            let s0 = *scale.get_or_insert(r);
            assert!((r / s0 - 1.0).abs() < 2e-8, "λx={lx} λe={le}: {r} vs {s0}");
        }
        assert!(
            (e.row_yield(j) - 1.0).abs() < 1e-7,
            "λx={lx}: yield {}",
            e.row_yield(j)
        );
    }
}

#[test]
fn reference_eem_on_the_reference_grid() {
    let e = Eem::parse_csv(CSV, "white-led-eem.csv", false).unwrap();
    let grid = WavelengthGrid::uniform(380.0, 780.0, 5.0).unwrap();
    let n = grid.len();
    // Absorption only where the EEM has rows (380–540 nm).
    let absorption: Vec<f64> = grid
        .centers_nm()
        .iter()
        .map(|&l| if l <= 540.0 { 1.0 } else { 0.0 })
        .collect();
    let (f, note) = e
        .to_fluorescence(&grid, &absorption, false, "cap.components[0]")
        .unwrap();
    assert!(note.is_none());
    let mut last_mean = 0.0;
    for k in 0..n {
        if grid.centers_nm()[k] > 540.0 {
            assert_eq!(f.quantum_yield[k], 0.0);
            continue;
        }
        // Yield 1 (up to the 1e-7 rounding of the file), rows normalised, nothing below λx.
        assert!(
            (f.quantum_yield[k] - 1.0).abs() < 1e-6,
            "bin {k}: QY {}",
            f.quantum_yield[k]
        );
        let row = &f.emission_pdf[k * n..(k + 1) * n];
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(row[..k].iter().all(|v| *v == 0.0));
        // The emission moves to the red as λx grows.
        let mean: f64 = row.iter().zip(grid.centers_nm()).map(|(p, l)| p * l).sum();
        assert!(
            mean > last_mean,
            "bin {k}: mean emission {mean} ≤ {last_mean}"
        );
        last_mean = mean;
    }
}
