//! Percus–Yevick S(q) (`medium::dense::percus_yevick`) against what is
//! published about it, computed here by other routes than the closed form:
//!
//! 1. **The direct correlation function.** The PY closure of the
//!    Ornstein–Zernike equation for hard spheres has the published solution
//!    (Wertheim, Phys. Rev. Lett. 10, 321 (1963); Thiele, J. Chem. Phys. 39,
//!    474 (1963)) c(x) = −λ₁ − 6η λ₂ x − ½ η λ₁ x³ inside the core
//!    (x = r/d < 1) and 0 outside, λ₁ = (1+2η)²/(1−η)⁴,
//!    λ₂ = −(1+η/2)²/(1−η)⁴. Then S(Q) = 1/(1 − 24η ∫₀¹ c(x) x² j₀(Qx) dx),
//!    Q = q d. `testkit::percus_yevick` integrates that numerically (composite Simpson),
//!    so an error in the closed form's algebra (the three moment integrals
//!    or the series below Q = 0.2) shows up; tolerance 1e-9 absolute, far
//!    above Simpson's error (≲ 1e-12 at these Q with 4000 panels) and far
//!    below any coefficient slip.
//! 2. **The pair distribution.** Transforming S back,
//!    h(r) = 1/(12πη x) ∫₀^∞ Q (S(Q) − 1) sin(Qx) dQ, must give the hard
//!    core g(r) = 1 + h = 0 for r < d — a property of the closure, not an
//!    input of the formula — and the published PY contact value (virial
//!    route, same references) g(d⁺) = (1 + η/2)/(1 − η)². A Gaussian
//!    window exp(−(Q/Q_c)²) makes the transform converge; it smooths g over
//!    ≈ 1/Q_c, so the core is checked at 0.35 ≤ x ≤ 0.85 (|g| < 1e-6; the
//!    run shows ≈ 3e-14) and the contact value by extrapolating g from
//!    outside the smoothed jump (within 0.2 %; the run shows ≲ 1e-4),
//!    while an error of 10 % in any of λ₁, λ₂ or the cubic term breaks the
//!    core or the contact value by far more — checked below.
//! 3. **Compressibility.** S(0) = (1−η)⁴/(1+2η)² is checked in the unit
//!    tests of `dense.rs`; here the numerical S(0) of route 1 agrees too.

use medium::dense::percus_yevick;
use testkit::percus_yevick::{py_structure_factor, structure_factor};

/// S(Q) by the direct correlation function, with optional relative errors
/// planted in its three terms (for the sensitivity check).
fn s_numeric(q: f64, eta: f64, planted: [f64; 3]) -> f64 {
    let d = (1.0 - eta).powi(4);
    let (l1, l2) = (
        (1.0 + 2.0 * eta).powi(2) / d,
        -(1.0 + 0.5 * eta).powi(2) / d,
    );
    if planted == [0.0; 3] {
        return py_structure_factor(q, eta);
    }
    let c = |x: f64| {
        -l1 * (1.0 + planted[0])
            - 6.0 * eta * l2 * x * (1.0 + planted[1])
            - 0.5 * eta * l1 * x.powi(3) * (1.0 + planted[2])
    };
    structure_factor(q, eta, &c)
}

#[test]
fn closed_form_matches_the_direct_correlation_function() {
    for eta in [0.05, 0.12, 0.3, 0.45, 0.55] {
        let mut worst: f64 = 0.0;
        for i in 0..=400 {
            let q = i as f64 * 0.15; // 0 … 60: past the third peak
            let a = percus_yevick(q, eta);
            let b = s_numeric(q, eta, [0.0; 3]);
            worst = worst.max((a - b).abs());
        }
        assert!(
            worst < 1e-9,
            "η = {eta}: closed form and Simpson differ by up to {worst:e}"
        );
        let s0 = (1.0 - eta).powi(4) / (1.0 + 2.0 * eta).powi(2);
        assert!(
            (s_numeric(0.0, eta, [0.0; 3]) - s0).abs() < 1e-10,
            "η = {eta}: numeric S(0)"
        );
    }
}

const Q_CUT: f64 = 150.0;
const DQ: f64 = 0.01;

/// S on the transform's grid Q = 0, DQ, … 6 Q_c (an even number of steps).
fn on_grid(s: &dyn Fn(f64) -> f64) -> Vec<f64> {
    let n = (6.0 * Q_CUT / DQ) as usize;
    (0..=n + n % 2).map(|i| s(i as f64 * DQ)).collect()
}

/// g(x) = 1 + h(x) from S (on the grid of [`on_grid`]) by the windowed sine
/// transform, Simpson's rule.
fn pair_distribution(s: &[f64], eta: f64, x: f64) -> f64 {
    let n = s.len() - 1;
    let f = |i: usize| {
        let q = i as f64 * DQ;
        q * (s[i] - 1.0) * (q * x).sin() * (-(q / Q_CUT).powi(2)).exp()
    };
    let mut sum = f(0) + f(n);
    for i in 1..n {
        sum += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i);
    }
    let integral = sum * DQ / 3.0;
    1.0 + integral / (12.0 * std::f64::consts::PI * eta * x)
}

/// The largest |g| inside the core and the extrapolated contact value.
fn core_and_contact(s: &dyn Fn(f64) -> f64, eta: f64) -> (f64, f64) {
    let s = on_grid(s);
    let core = (1..=11)
        .map(|i| 0.3 + 0.05 * i as f64) // 0.35 … 0.85
        .map(|x| pair_distribution(&s, eta, x).abs())
        .fold(0.0, f64::max);
    // Outside the smoothed jump (width ≈ 1/Q_c ≈ 0.007): a quadratic
    // through three points, extrapolated to x = 1.
    let xs = [1.04, 1.06, 1.08];
    let g: Vec<f64> = xs.iter().map(|&x| pair_distribution(&s, eta, x)).collect();
    let l = |j: usize, x: f64| {
        (0..3)
            .filter(|&k| k != j)
            .map(|k| (x - xs[k]) / (xs[j] - xs[k]))
            .product::<f64>()
    };
    let contact = (0..3).map(|j| g[j] * l(j, 1.0)).sum();
    (core, contact)
}

#[test]
fn pair_distribution_has_the_hard_core_and_the_published_contact_value() {
    for eta in [0.12, 0.3, 0.45] {
        let s = |q: f64| percus_yevick(q, eta);
        let (core, contact) = core_and_contact(&s, eta);
        let published = (1.0 + 0.5 * eta) / (1.0 - eta).powi(2);
        eprintln!(
            "η = {eta}: max |g| in the core {core:.2e}, g(d+) {contact:.4} vs {published:.4}"
        );
        assert!(core < 1e-6, "η = {eta}: g(r < d) reaches {core}, want 0");
        assert!(
            (contact / published - 1.0).abs() < 0.002,
            "η = {eta}: contact value {contact} vs published {published}"
        );
    }
}

/// The check above can fail: a 10 % error in any one term of c(r) breaks
/// the hard core or the contact value.
#[test]
fn a_wrong_coefficient_breaks_the_core_or_the_contact_value() {
    let eta: f64 = 0.3;
    let published = (1.0 + 0.5 * eta) / (1.0 - eta).powi(2);
    for planted in [[0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]] {
        let s = |q: f64| s_numeric(q, eta, planted);
        let (core, contact) = core_and_contact(&s, eta);
        let caught = core >= 1e-6 || (contact / published - 1.0).abs() >= 0.002;
        assert!(
            caught,
            "planted {planted:?}: core {core:e}, contact {contact} — not caught"
        );
    }
}
