//! Dependent scattering in dense suspensions: the Percus–Yevick hard-sphere
//! structure factor S(q).
//!
//! In a dense suspension the far fields of neighbouring particles interfere;
//! for identical hard spheres without long-range order the scattered
//! intensity per particle becomes i(θ) S(q), q = 2k sin(θ/2), with k the
//! wavenumber in the host. S(q) follows from the Percus–Yevick closure of the
//! Ornstein–Zernike equation (M. S. Wertheim, Phys. Rev. Lett. 10, 321
//! (1963); N. W. Ashcroft & J. Lekner, Phys. Rev. 145, 83 (1966)):
//!
//! S(q) = 1 / (1 + 24 f I(u)), u = q d,
//! I(u) = ∫₀¹ x² (α + βx + γx³) sin(ux)/(ux) dx,
//! α = (1+2f)²/(1−f)⁴, β = −6f(1+f/2)²/(1−f)⁴, γ = f α / 2,
//!
//! so S(0) = (1−f)⁴/(1+2f)² (the PY compressibility).
//!
//! Validity: monodisperse (or narrowly distributed) hard spheres in
//! equilibrium, volume fractions up to ≈ 0.5 (PY is accurate to a few per
//! cent in S for f ≲ 0.4), particles that do not touch optically (no
//! near-field coupling: the correction only acts on the far-field
//! interference, which is the regime of x ≫ 1 phosphor particles where it
//! mainly suppresses the forward diffraction peak). Not valid for clustered,
//! sintered or strongly polydisperse powders.

/// Percus–Yevick S(q d) for hard spheres of diameter d at volume fraction f ∈ [0, 0.6).
pub fn percus_yevick(qd: f64, f: f64) -> f64 {
    if f <= 0.0 {
        return 1.0;
    }
    let one_f4 = (1.0 - f).powi(4);
    let alpha = (1.0 + 2.0 * f).powi(2) / one_f4;
    let beta = -6.0 * f * (1.0 + 0.5 * f).powi(2) / one_f4;
    let gamma = 0.5 * f * alpha;
    let u = qd.abs();
    let i = if u < 0.2 {
        // Series of sin(ux)/(ux) = Σ (−1)^j (ux)^{2j}/(2j+1)!, moments ∫ x^{2+2j}, x^{3+2j}, x^{5+2j}.
        let u2 = u * u;
        let mut sum = 0.0;
        let mut term = 1.0; // (−u²)^j/(2j+1)!
        for j in 0..6 {
            let jf = j as f64;
            sum += term
                * (alpha / (2.0 * jf + 3.0) + beta / (2.0 * jf + 4.0) + gamma / (2.0 * jf + 6.0));
            term *= -u2 / ((2.0 * jf + 2.0) * (2.0 * jf + 3.0));
        }
        sum
    } else {
        let (s, c) = u.sin_cos();
        let u2 = u * u;
        let i2 = (s - u * c) / (u2 * u);
        let i3 = (2.0 * u * s + (2.0 - u2) * c - 2.0) / (u2 * u2);
        let i5 = (-u2 * u2 * c + 4.0 * ((3.0 * u2 - 6.0) * c + (u2 * u - 6.0 * u) * s + 6.0))
            / (u2 * u2 * u2);
        alpha * i2 + beta * i3 + gamma * i5
    };
    1.0 / (1.0 + 24.0 * f * i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_wavelength_limit_is_the_py_compressibility() {
        for f in [0.01f64, 0.12, 0.3, 0.5] {
            let s0 = (1.0 - f).powi(4) / (1.0 + 2.0 * f).powi(2);
            assert!(
                (percus_yevick(0.0, f) - s0).abs() < 1e-14 * s0.max(1.0),
                "f={f}"
            );
            assert!((percus_yevick(1e-3, f) - s0).abs() < 1e-6, "f={f}");
        }
    }

    #[test]
    fn series_and_closed_form_agree_at_the_switch() {
        for f in [0.05, 0.12, 0.4] {
            let a = percus_yevick(0.2 - 1e-12, f);
            let b = percus_yevick(0.2 + 1e-12, f);
            assert!((a - b).abs() < 1e-10, "f={f}: {a} vs {b}");
        }
    }

    #[test]
    fn large_q_tends_to_one_and_peak_near_2pi() {
        let f = 0.4;
        assert!((percus_yevick(200.0, f) - 1.0).abs() < 0.02);
        // The main peak of S near q d ≈ 2π exceeds 1 in a dense liquid.
        let peak = (50..90)
            .map(|i| percus_yevick(i as f64 * 0.1, f))
            .fold(0.0, f64::max);
        assert!(peak > 1.5, "peak {peak}");
    }
}
