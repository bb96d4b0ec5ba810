//! Mie theory for a homogeneous sphere in a non-absorbing host.
//!
//! Conventions of Bohren & Huffman, *Absorption and Scattering of Light by
//! Small Particles* (Wiley 1983), ch. 4: time dependence e^{−iωt}, relative
//! index m = (n_p + i k_p)/n_host with k_p ≥ 0, size parameter
//! x = π d n_host / λ (λ in vacuum).
//!
//! Algorithm (Wiscombe, *Mie scattering calculations: advances in technique
//! and fast, vector-speed computer codes*, NCAR/TN-140+STR, 1979):
//! - number of terms N = x + 4x^{1/3} + 1 (x ≤ 8), x + 4.05x^{1/3} + 2
//!   (8 < x < 4200), x + 4x^{1/3} + 2 (x ≥ 4200), at least 4;
//! - logarithmic derivative D_n(mx) = ψ′_n(mx)/ψ_n(mx) by downward
//!   recurrence D_{n−1} = n/(mx) − 1/(D_n + n/(mx)) from
//!   n = max(N, |mx|) + 15|mx|^{1/3} + 16 with D = 0 (B&H eq. 4.89; the extra
//!   15|mx|^{1/3} damps the start error for large real mx);
//! - Riccati–Bessel ψ_n(x), χ_n(x) by upward recurrence
//!   f_n = (2n−1)/x f_{n−1} − f_{n−2} while n ≤ x; above x, where upward ψ
//!   loses digits, ψ_n = ψ_{n−1}/(D_n(x) + n/x) with the real D_n(x) from
//!   downward recurrence; ξ_n = ψ_n − iχ_n;
//! - a_n = [(D_n/m + n/x)ψ_n − ψ_{n−1}] / [(D_n/m + n/x)ξ_n − ξ_{n−1}],
//!   b_n = [(m D_n + n/x)ψ_n − ψ_{n−1}] / [(m D_n + n/x)ξ_n − ξ_{n−1}]
//!   (B&H eq. 4.88).
//!
//! Efficiencies (B&H eqs. 4.61, 4.62, 4.82):
//! Q_ext = 2/x² Σ (2n+1) Re(a_n + b_n), Q_sca = 2/x² Σ (2n+1)(|a_n|² + |b_n|²),
//! g Q_sca = 4/x² [Σ n(n+2)/(n+1) Re(a_n a*_{n+1} + b_n b*_{n+1})
//! + Σ (2n+1)/(n(n+1)) Re(a_n b*_n)], Q_back = |Σ (2n+1)(−1)^n (a_n − b_n)|²/x².
//!
//! Amplitudes S1, S2 (B&H eq. 4.74) with the angular functions π_n, τ_n
//! (eq. 4.47). The phase function per steradian, normalised over the sphere,
//! is p(θ) = (|S1|² + |S2|²) / (2π x² Q_sca), because
//! dσ_sca/dΩ = (|S1|² + |S2|²)/(2k²) and σ_sca = Q_sca π x²/k².

use crate::complex::C64;
use crate::MediumError;

/// Largest size parameter accepted (Wiscombe's tested range reaches 20 000).
pub const MAX_SIZE_PARAMETER: f64 = 20_000.0;

/// Mie series coefficients a_n, b_n (n = 1…N) of one sphere.
#[derive(Debug, Clone)]
pub struct MieCoefficients {
    /// Size parameter x.
    pub x: f64,
    /// Relative refractive index m = (n_p + i k_p)/n_host.
    pub m: C64,
    /// a_n for n = 1…N (index n−1).
    pub a: Vec<C64>,
    /// b_n for n = 1…N (index n−1).
    pub b: Vec<C64>,
}

/// Efficiencies and asymmetry of one sphere (dimensionless).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MieEfficiencies {
    /// Extinction efficiency Q_ext = Q_sca + Q_abs.
    pub qext: f64,
    /// Scattering efficiency Q_sca = σ_sca / (π d²/4).
    pub qsca: f64,
    /// Absorption efficiency Q_abs = max(Q_ext − Q_sca, 0).
    pub qabs: f64,
    /// Radar backscattering efficiency (B&H eq. 4.82).
    pub qback: f64,
    /// Asymmetry parameter g = ⟨cos θ⟩.
    pub g: f64,
}

/// Size parameter x = π d n_host / λ (d in µm, λ in nm).
pub fn size_parameter(diameter_um: f64, n_host: f64, lambda_nm: f64) -> f64 {
    std::f64::consts::PI * diameter_um * 1e3 * n_host / lambda_nm
}

/// Wiscombe's number of terms (at least 4).
pub fn wiscombe_terms(x: f64) -> usize {
    let c = x.cbrt();
    let n = if x <= 8.0 {
        x + 4.0 * c + 1.0
    } else if x < 4200.0 {
        x + 4.05 * c + 2.0
    } else {
        x + 4.0 * c + 2.0
    };
    // Floor of 4 terms: MIEV0 treats x ≲ 0.1 by a small-particle expansion;
    // with the plain series, 4 terms keep the truncation error of the
    // amplitudes below ~1e-10 relative for x ≤ 0.3 (3 terms leave ~1e-7).
    (n as usize).max(4)
}

/// Computes the Mie coefficients of a sphere with size parameter `x` and
/// relative index `m` (Re m > 0, Im m ≥ 0).
pub fn mie(x: f64, m: C64) -> Result<MieCoefficients, MediumError> {
    if !(x.is_finite() && x > 0.0 && x <= MAX_SIZE_PARAMETER) {
        return Err(MediumError::Invalid(format!(
            "Mie size parameter x = {x} is outside (0, {MAX_SIZE_PARAMETER}]"
        )));
    }
    if !(m.re.is_finite() && m.im.is_finite() && m.re > 0.0 && m.im >= 0.0) {
        return Err(MediumError::Invalid(format!(
            "Mie relative index m = {} + {}i must have a positive real part and a non-negative imaginary part",
            m.re, m.im
        )));
    }
    let nstop = wiscombe_terms(x);
    let mx = m * x;
    // Start far enough above the turning point |mx| that the arbitrary start
    // value D = 0 is damped below 1e-16 (the error shrinks like
    // (ψ_start/ψ_n)², Airy decay over |mx|^{1/3}-wide steps).
    let nmx = ((nstop as f64).max(mx.abs()) + 15.0 * mx.abs().cbrt()) as usize + 16;

    // D_n(mx), n = 0…nstop, by downward recurrence.
    let inv_mx = mx.recip();
    let mut d = vec![C64::ZERO; nstop + 1];
    let mut dn = C64::ZERO;
    for n in (1..=nmx).rev() {
        let nm = inv_mx * n as f64;
        dn = nm - (dn + nm).recip();
        if n - 1 <= nstop {
            d[n - 1] = dn;
        }
    }

    // Real D_n(x) for the ψ ratio above n > x.
    let n_up = (x.floor() as usize).min(nstop);
    let mut dx = vec![0.0; nstop + 1];
    if n_up < nstop {
        let mut v = 0.0;
        for n in (1..=nstop + 16 + (15.0 * x.cbrt()) as usize).rev() {
            let nx = n as f64 / x;
            v = nx - 1.0 / (v + nx);
            if n - 1 <= nstop {
                dx[n - 1] = v;
            }
        }
    }

    let (s, c) = x.sin_cos();
    let (mut psi_prev, mut psi) = (c, s); // ψ_{−1}, ψ_0
    let (mut chi_prev, mut chi) = (-s, c); // χ_{−1}, χ_0
    let mut a = Vec::with_capacity(nstop);
    let mut b = Vec::with_capacity(nstop);
    for n in 1..=nstop {
        let nf = n as f64;
        let psi_n = if n <= n_up {
            (2.0 * nf - 1.0) / x * psi - psi_prev
        } else {
            psi / (dx[n] + nf / x)
        };
        let chi_n = (2.0 * nf - 1.0) / x * chi - chi_prev;
        let xi_n = C64::new(psi_n, -chi_n);
        let xi_nm1 = C64::new(psi, -chi);
        let da = d[n] / m + nf / x;
        let db = m * d[n] + nf / x;
        a.push((da * psi_n - C64::from(psi)) / (da * xi_n - xi_nm1));
        b.push((db * psi_n - C64::from(psi)) / (db * xi_n - xi_nm1));
        psi_prev = psi;
        psi = psi_n;
        chi_prev = chi;
        chi = chi_n;
    }
    Ok(MieCoefficients { x, m, a, b })
}

impl MieCoefficients {
    /// Number of series terms N.
    pub fn terms(&self) -> usize {
        self.a.len()
    }

    /// Q_ext, Q_sca, Q_abs, Q_back and g (see the module doc for the sums).
    pub fn efficiencies(&self) -> MieEfficiencies {
        let x2 = self.x * self.x;
        let nt = self.a.len();
        let (mut ext, mut sca, mut g1, mut g2) = (0.0, 0.0, 0.0, 0.0);
        let mut back = C64::ZERO;
        for i in 0..nt {
            let n = (i + 1) as f64;
            let (an, bn) = (self.a[i], self.b[i]);
            let w = 2.0 * n + 1.0;
            ext += w * (an.re + bn.re);
            sca += w * (an.norm_sqr() + bn.norm_sqr());
            g2 += w / (n * (n + 1.0)) * (an * bn.conj()).re;
            if i + 1 < nt {
                let (an1, bn1) = (self.a[i + 1], self.b[i + 1]);
                g1 += n * (n + 2.0) / (n + 1.0) * ((an * an1.conj()).re + (bn * bn1.conj()).re);
            }
            let sign = if (i + 1) % 2 == 0 { 1.0 } else { -1.0 };
            back = back + (an - bn) * (w * sign);
        }
        let qext = 2.0 / x2 * ext;
        let qsca = 2.0 / x2 * sca;
        let g = if qsca > 0.0 {
            4.0 / x2 * (g1 + g2) / qsca
        } else {
            0.0
        };
        MieEfficiencies {
            qext,
            qsca,
            qabs: (qext - qsca).max(0.0),
            qback: back.norm_sqr() / x2,
            g,
        }
    }

    /// Scattering amplitudes S1(θ), S2(θ) at μ = cos θ (B&H eq. 4.74).
    pub fn amplitudes(&self, mu: f64) -> (C64, C64) {
        let (mut s1, mut s2) = (C64::ZERO, C64::ZERO);
        let (mut pi_prev, mut pi) = (0.0, 1.0); // π_0, π_1
        for i in 0..self.a.len() {
            let n = (i + 1) as f64;
            let tau = n * mu * pi - (n + 1.0) * pi_prev;
            let w = (2.0 * n + 1.0) / (n * (n + 1.0));
            let (an, bn) = (self.a[i], self.b[i]);
            s1 = s1 + (an * pi + bn * tau) * w;
            s2 = s2 + (an * tau + bn * pi) * w;
            let pi_next = ((2.0 * n + 1.0) * mu * pi - (n + 1.0) * pi_prev) / n;
            pi_prev = pi;
            pi = pi_next;
        }
        (s1, s2)
    }

    /// Unpolarised scattered intensity i(θ) = (|S1|² + |S2|²)/2; the
    /// differential cross-section is i/k².
    pub fn intensity(&self, mu: f64) -> f64 {
        let (s1, s2) = self.amplitudes(mu);
        0.5 * (s1.norm_sqr() + s2.norm_sqr())
    }

    /// i(μ) for many μ at once: the series runs over n outside and μ inside
    /// (structure of arrays), which the compiler vectorises.
    pub fn intensities(&self, mus: &[f64]) -> Vec<f64> {
        let k = mus.len();
        let (mut s1r, mut s1i, mut s2r, mut s2i) =
            (vec![0.0; k], vec![0.0; k], vec![0.0; k], vec![0.0; k]);
        let mut pi_prev = vec![0.0; k];
        let mut pi = vec![1.0; k];
        for i in 0..self.a.len() {
            let n = (i + 1) as f64;
            let w = (2.0 * n + 1.0) / (n * (n + 1.0));
            let (ar, ai, br, bi) = (
                self.a[i].re * w,
                self.a[i].im * w,
                self.b[i].re * w,
                self.b[i].im * w,
            );
            let (c1, c2, c3) = (n, n + 1.0, (2.0 * n + 1.0) / n);
            let c4 = (n + 1.0) / n;
            for j in 0..k {
                let (p, pp, mu) = (pi[j], pi_prev[j], mus[j]);
                let tau = c1 * mu * p - c2 * pp;
                s1r[j] += ar * p + br * tau;
                s1i[j] += ai * p + bi * tau;
                s2r[j] += ar * tau + br * p;
                s2i[j] += ai * tau + bi * p;
                pi_prev[j] = p;
                pi[j] = c3 * mu * p - c4 * pp;
            }
        }
        (0..k)
            .map(|j| 0.5 * (s1r[j] * s1r[j] + s1i[j] * s1i[j] + s2r[j] * s2r[j] + s2i[j] * s2i[j]))
            .collect()
    }

    /// Phase function per steradian, p = (|S1|² + |S2|²)/(2π x² Q_sca), ∫ p dΩ = 1.
    pub fn phase_function(&self, mu: f64, qsca: f64) -> f64 {
        self.intensity(mu) / (std::f64::consts::PI * self.x * self.x * qsca)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pi_recurrence_matches_legendre_derivatives() {
        // π_2 = 3μ, π_3 = (15μ² − 3)/2; check through S1 of a single fake term set.
        let mu: f64 = 0.3;
        let mut c = MieCoefficients {
            x: 1.0,
            m: C64::ONE,
            a: vec![C64::ZERO; 3],
            b: vec![C64::ZERO; 3],
        };
        c.a[2] = C64::ONE; // only a_3
        let (s1, _) = c.amplitudes(mu);
        let w = 7.0 / 12.0;
        assert!((s1.re - w * (15.0 * mu * mu - 3.0) / 2.0).abs() < 1e-14);
    }

    #[test]
    fn batch_intensities_match_scalar() {
        let c = mie(50.0, C64::new(1.33, 0.01)).unwrap();
        let mus: Vec<f64> = (0..101).map(|i| -1.0 + 0.02 * i as f64).collect();
        let b = c.intensities(&mus);
        for (mu, v) in mus.iter().zip(b) {
            let s = c.intensity(*mu);
            assert!(
                (v - s).abs() <= 1e-12 * s.abs().max(1e-300),
                "{mu}: {v} vs {s}"
            );
        }
    }
}
