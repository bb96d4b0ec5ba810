//! Mie against published reference values.
//!
//! Sources:
//! - W. J. Wiscombe, "Mie scattering calculations: advances in technique and
//!   fast, vector-speed computer codes", NCAR/TN-140+STR (1979, rev. 1996),
//!   the MIEV0 test cases (Q_sca, Q_ext, g to 6–7 digits, S11 at 0…180°);
//!   the values as restated in the test suites of miepython (S. Prahl) and
//!   MIEX-Python (Wolf & Voshchinnikov's MIEX), which reproduce Wiscombe's
//!   tables. Wiscombe writes m = n − ik; we write n + ik (Bohren & Huffman):
//!   efficiencies are the same, amplitudes are complex conjugates, so
//!   amplitudes are compared by modulus.
//! - C. F. Bohren & D. R. Huffman (1983), Appendix A: m = 1.55, x = 5.213
//!   (λ = 0.6328 µm, a = 0.525 µm): Q_ext = Q_sca = 3.10543, Q_back = 2.92534.

use medium::complex::C64;
use medium::mie::mie;

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

/// (x, n, k, qext, qsca, g) with the number of significant digits given.
struct Case {
    x: f64,
    n: f64,
    k: f64,
    qext: Option<f64>,
    qsca: Option<f64>,
    g: Option<f64>,
    /// Absolute tolerance implied by the printed digits (half a unit of the last digit, plus rounding).
    abs_tol: f64,
}

#[test]
fn wiscombe_miev0_test_cases() {
    let cases = [
        // MIEV0 cases with m = 1.5 (non-absorbing), appendix tables: Q_ext = Q_sca.
        Case {
            x: 10.0,
            n: 1.5,
            k: 0.0,
            qext: Some(2.881999),
            qsca: Some(2.881999),
            g: Some(0.742913),
            abs_tol: 1e-6,
        },
        Case {
            x: 100.0,
            n: 1.5,
            k: 0.0,
            qext: Some(2.094388),
            qsca: Some(2.094388),
            g: Some(0.818246),
            abs_tol: 1e-6,
        },
        Case {
            x: 1000.0,
            n: 1.5,
            k: 0.0,
            qext: Some(2.013945),
            qsca: Some(2.013945),
            g: Some(0.827882),
            abs_tol: 1e-6,
        },
        Case {
            x: 5000.0,
            n: 1.5,
            k: 0.0,
            qext: Some(2.008650),
            qsca: Some(2.008650),
            g: Some(0.829592),
            abs_tol: 1e-6,
        },
        // m = 1.5 + 0.1i (absorbing).
        Case {
            x: 10.0,
            n: 1.5,
            k: 0.1,
            qext: Some(2.459791),
            qsca: Some(1.235144),
            g: Some(0.922350),
            abs_tol: 1e-6,
        },
        Case {
            x: 100.0,
            n: 1.5,
            k: 0.1,
            qext: Some(2.089822),
            qsca: Some(1.132134),
            g: Some(0.950392),
            abs_tol: 1e-6,
        },
        Case {
            x: 1000.0,
            n: 1.5,
            k: 0.1,
            qext: Some(2.019703),
            qsca: Some(1.106932),
            g: Some(0.950880),
            abs_tol: 1e-6,
        },
        Case {
            x: 5000.0,
            n: 1.5,
            k: 0.1,
            qext: Some(2.006775),
            qsca: Some(1.099193),
            g: Some(0.950650),
            abs_tol: 1e-6,
        },
        // m = 0.75 (index below the host).
        Case {
            x: 10.0,
            n: 0.75,
            k: 0.0,
            qext: None,
            qsca: Some(2.232265),
            g: Some(0.896473),
            abs_tol: 1e-6,
        },
        Case {
            x: 1000.0,
            n: 0.75,
            k: 0.0,
            qext: None,
            qsca: Some(1.997908),
            g: Some(0.844944),
            abs_tol: 1e-6,
        },
        Case {
            x: 0.101,
            n: 0.75,
            k: 0.0,
            qext: None,
            qsca: Some(0.000008),
            g: Some(0.001507),
            abs_tol: 1e-6,
        },
        // m = 1.33 + 1e-5 i (water-like).
        Case {
            x: 1.0,
            n: 1.33,
            k: 1e-5,
            qext: None,
            qsca: Some(0.093923),
            g: Some(0.184517),
            abs_tol: 1e-6,
        },
        Case {
            x: 100.0,
            n: 1.33,
            k: 1e-5,
            qext: None,
            qsca: Some(2.096594),
            g: Some(0.868959),
            abs_tol: 1e-6,
        },
        Case {
            x: 10000.0,
            n: 1.33,
            k: 1e-5,
            qext: None,
            qsca: Some(1.723857),
            g: Some(0.907840),
            abs_tol: 1e-6,
        },
        // m = 1.5 + 1i (strongly absorbing).
        Case {
            x: 0.055,
            n: 1.5,
            k: 1.0,
            qext: Some(0.101491),
            qsca: Some(0.000011),
            g: Some(0.000491),
            abs_tol: 1e-6,
        },
        Case {
            x: 1.0,
            n: 1.5,
            k: 1.0,
            qext: None,
            qsca: Some(0.6634538),
            g: Some(0.192136),
            abs_tol: 1e-6,
        },
        Case {
            x: 10000.0,
            n: 1.5,
            k: 1.0,
            qext: Some(2.004368),
            qsca: Some(1.236575),
            g: Some(0.846309),
            abs_tol: 1e-6,
        },
        // m = 10 + 10i (metal-like).
        Case {
            x: 1.0,
            n: 10.0,
            k: 10.0,
            qext: None,
            qsca: Some(2.049405),
            g: Some(-0.110664),
            abs_tol: 1e-6,
        },
        Case {
            x: 100.0,
            n: 10.0,
            k: 10.0,
            qext: None,
            qsca: Some(1.836785),
            g: Some(0.556215),
            abs_tol: 1e-6,
        },
        Case {
            x: 10000.0,
            n: 10.0,
            k: 10.0,
            qext: None,
            qsca: Some(1.795393),
            g: Some(0.548194),
            abs_tol: 1e-6,
        },
    ];
    let mut failures = Vec::new();
    for c in &cases {
        let e = mie(c.x, C64::new(c.n, c.k)).unwrap().efficiencies();
        let checks = [
            ("qext", c.qext, e.qext),
            ("qsca", c.qsca, e.qsca),
            ("g", c.g, e.g),
        ];
        for (name, want, got) in checks {
            if let Some(w) = want {
                // Six printed decimals: agreement to 1e-6 absolute (≤ 1e-6 relative
                // where the value is ≥ 1, as in most of these cases).
                if (got - w).abs() > c.abs_tol {
                    failures.push(format!(
                        "x={} m={}+{}i {name}: got {got:.9}, reference {w}",
                        c.x, c.n, c.k
                    ));
                }
            }
        }
        assert!((e.qext - e.qsca - e.qabs).abs() <= 1e-12 * e.qext.max(1e-300) || c.k == 0.0);
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn bohren_huffman_appendix_a() {
    let x = 2.0 * std::f64::consts::PI * 0.525 / 0.6328;
    let e = mie(x, C64::new(1.55, 0.0)).unwrap().efficiencies();
    assert!((e.qext - 3.10543).abs() < 1e-5, "{e:?}");
    assert!((e.qsca - 3.10543).abs() < 1e-5, "{e:?}");
    assert!((e.qback - 2.92534).abs() < 1e-5, "{e:?}");
    assert!((e.g - 0.63314).abs() < 1e-5, "{e:?}");
}

/// S11 = (|S1|² + |S2|²)/2 from Wiscombe's MIEV0 tables at 0°, 90°, 180°
/// (m = 1.5, x = 10, 100, 1000; m = 1.5 + 0.1i, x = 100), 6 digits.
#[test]
fn wiscombe_s11_at_selected_angles() {
    let cases: [(f64, f64, [f64; 3]); 4] = [
        (10.0, 0.0, [0.520856e04, f64::NAN, 0.423766e02]),
        (100.0, 0.0, [0.275508e08, f64::NAN, 0.434048e04]),
        (1000.0, 0.0, [0.253568e12, f64::NAN, 0.257577e07]),
        (100.0, 0.1, [0.273645e08, f64::NAN, 0.103837e03]),
    ];
    for (x, k, want) in cases {
        let c = mie(x, C64::new(1.5, k)).unwrap();
        for (mu, w) in [(1.0, want[0]), (-1.0, want[2])] {
            let got = c.intensity(mu);
            assert!(rel(got, w) < 1e-5, "x={x} k={k} mu={mu}: S11 {got} vs {w}");
        }
    }
}

/// MIEV0 case 14 (m = 1.5 ∓ 1i, x = 1): |S1|, |S2| at 0, 30, …, 180°.
#[test]
fn wiscombe_amplitudes_case_14() {
    let c = mie(1.0, C64::new(1.5, 1.0)).unwrap();
    let s1 = [
        (0.584080, 0.190515),
        (0.565702, 0.187200),
        (0.517525, 0.178443),
        (0.456340, 0.167167),
        (0.400212, 0.156643),
        (0.362157, 0.149391),
        (0.348844, 0.146829),
    ];
    let s2 = [
        (0.584080, 0.190515),
        (0.500161, 0.145611),
        (0.287964, 0.041054),
        (0.0362285, -0.0618265),
        (-0.174875, -0.122959),
        (-0.305682, -0.143846),
        (-0.348844, -0.146829),
    ];
    for i in 0..7 {
        let mu = (i as f64 * 30.0_f64).to_radians().cos();
        let (a1, a2) = c.amplitudes(mu);
        let w1 = f64::hypot(s1[i].0, s1[i].1);
        let w2 = f64::hypot(s2[i].0, s2[i].1);
        assert!(
            (a1.abs() - w1).abs() < 2e-6,
            "θ={} |S1| {} vs {w1}",
            i * 30,
            a1.abs()
        );
        assert!(
            (a2.abs() - w2).abs() < 2e-6,
            "θ={} |S2| {} vs {w2}",
            i * 30,
            a2.abs()
        );
    }
}

/// Rayleigh limit (B&H eqs. 5.8, 5.11): Q_sca = 8/3 x⁴ |(m²−1)/(m²+2)|²,
/// Q_abs = 4x Im[(m²−1)/(m²+2)], g → 0.
#[test]
fn rayleigh_limit() {
    for (n, k) in [(1.5, 0.0), (2.0, 0.01), (1.33, 0.5)] {
        let m = C64::new(n, k);
        let m2 = m * m;
        let pol = (m2 - C64::ONE) / (m2 + 2.0);
        for x in [0.01, 0.001] {
            let e = mie(x, m).unwrap().efficiencies();
            let qsca = 8.0 / 3.0 * x.powi(4) * pol.norm_sqr();
            let qabs = 4.0 * x * pol.im;
            // Leading corrections are O(x²) relative.
            assert!(
                rel(e.qsca, qsca) < 5.0 * x * x,
                "m={n}+{k}i x={x}: {} vs {qsca}",
                e.qsca
            );
            if k > 0.0 {
                assert!(
                    rel(e.qabs, qabs) < 5.0 * x * x,
                    "m={n}+{k}i x={x}: {} vs {qabs}",
                    e.qabs
                );
            }
            assert!(e.g.abs() < 2.0 * x * x, "g = {}", e.g);
        }
    }
}

/// Extinction paradox: Q_ext → 2 for x → ∞, and Q_ext = Q_sca + Q_abs.
#[test]
fn large_x_extinction_tends_to_two() {
    // (|m − 1| x ≫ 1 is needed: m = 1.0001 at x = 5000 is still in the anomalous-diffraction regime.)
    for (n, k) in [(1.5, 0.0), (2.0 / 1.5, 1e-3), (1.05, 0.0), (3.0, 1.0)] {
        let e = mie(5000.0, C64::new(n, k)).unwrap().efficiencies();
        assert!(
            (e.qext - 2.0).abs() < 0.02,
            "m={n}+{k}i: Q_ext = {}",
            e.qext
        );
        assert!((e.qext - e.qsca - e.qabs).abs() < 1e-12 * e.qext);
        assert!(e.g > 0.0 && e.g < 1.0);
    }
}

/// Stability across the whole claimed range: finite, physical values.
#[test]
fn stable_over_the_claimed_range() {
    for &x in &[0.01, 0.1, 1.0, 10.0, 100.0, 1000.0, 5000.0] {
        for &(n, k) in &[
            (1.0001, 0.0),
            (1.0001, 1.0),
            (1.5, 1e-6),
            (2.0, 0.5),
            (3.0, 0.0),
            (3.0, 1.0),
        ] {
            let c = mie(x, C64::new(n, k)).unwrap();
            let e = c.efficiencies();
            assert!(
                e.qext.is_finite() && e.qsca.is_finite() && e.g.is_finite(),
                "x={x} m={n}+{k}i {e:?}"
            );
            assert!(
                e.qsca >= 0.0 && e.qext >= e.qsca * (1.0 - 1e-9),
                "x={x} m={n}+{k}i {e:?}"
            );
            assert!(e.g > -1.0 && e.g < 1.0, "x={x} m={n}+{k}i {e:?}");
            assert!(c.intensity(1.0).is_finite() && c.intensity(-1.0).is_finite());
        }
    }
}
