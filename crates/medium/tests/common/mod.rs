//! Shared test helpers: a small deterministic RNG and the Mitsuba-style
//! chi-square test for direction samplers.
#![allow(dead_code)]

/// SplitMix64 (Steele, Lea & Flood 2014): tiny, fast, deterministic.
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// ln Γ(a) (Lanczos, g = 7, n = 9; |error| < 1e-13 for a > 0).
fn ln_gamma(a: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    let x = a - 1.0;
    let mut s = C[0];
    for (i, c) in C.iter().enumerate().skip(1) {
        s += c / (x + i as f64);
    }
    let t = x + 7.5;
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + s.ln()
}

/// Regularised upper incomplete gamma Q(a, x) = Γ(a, x)/Γ(a): series below
/// a + 1, Lentz continued fraction above (Numerical Recipes §6.2 method).
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let lg = ln_gamma(a);
    if x < a + 1.0 {
        let (mut sum, mut del, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * (-x + a * x.ln() - lg).exp()
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (-x + a * x.ln() - lg).exp() * h
    }
}

/// Result of a chi-square test.
#[derive(Debug)]
pub struct Chi2Outcome {
    pub statistic: f64,
    pub dof: usize,
    pub p_value: f64,
    pub pooled_cells: usize,
}

/// Mitsuba-style chi-square test of a direction sampler against its pdf.
///
/// Cells: θ bins with the given edges (radians, 0 … π) × `n_phi` uniform φ
/// bins. `sample(rng)` returns (cos θ, φ); `pdf(cos θ)` is the claimed
/// density per steradian (azimuthally symmetric). Expected counts are
/// `n` × the pdf integrated over each cell (composite Simpson in θ, 512
/// panels per θ bin, of p(cos θ) sin θ, times Δφ). Cells expecting fewer
/// than 5 samples are pooled into one. The sampler is rejected when the
/// p-value of the statistic (dof = cells − 1) is below `alpha`.
pub fn chi2_direction_test(
    mut sample: impl FnMut(&mut SplitMix64) -> (f64, f64),
    pdf: impl Fn(f64) -> f64,
    theta_edges: &[f64],
    n_phi: usize,
    n: usize,
    seed: u64,
) -> Chi2Outcome {
    let nt = theta_edges.len() - 1;
    let mut counts = vec![0u64; nt * n_phi];
    let mut rng = SplitMix64(seed);
    let two_pi = 2.0 * std::f64::consts::PI;
    for _ in 0..n {
        let (mu, phi) = sample(&mut rng);
        let theta = mu.clamp(-1.0, 1.0).acos();
        let it = theta_edges.partition_point(|&e| e <= theta).clamp(1, nt) - 1;
        let ip = ((phi.rem_euclid(two_pi) / two_pi * n_phi as f64) as usize).min(n_phi - 1);
        counts[it * n_phi + ip] += 1;
    }
    let panels = 512;
    let mut expected = vec![0.0; nt * n_phi];
    for it in 0..nt {
        let (a, b) = (theta_edges[it], theta_edges[it + 1]);
        let h = (b - a) / panels as f64;
        let f = |t: f64| pdf(t.cos()) * t.sin();
        let mut s = f(a) + f(b);
        for j in 1..panels {
            s += f(a + j as f64 * h) * if j % 2 == 1 { 4.0 } else { 2.0 };
        }
        let integral = s * h / 3.0 * (two_pi / n_phi as f64);
        for ip in 0..n_phi {
            expected[it * n_phi + ip] = integral * n as f64;
        }
    }
    let (mut stat, mut cells) = (0.0, 0usize);
    let (mut pool_obs, mut pool_exp, mut pooled) = (0.0, 0.0, 0usize);
    for (o, e) in counts.iter().zip(&expected) {
        let o = *o as f64;
        if *e < 5.0 {
            pool_obs += o;
            pool_exp += e;
            pooled += 1;
        } else {
            stat += (o - e) * (o - e) / e;
            cells += 1;
        }
    }
    if pooled > 0 {
        if pool_exp > 0.0 {
            stat += (pool_obs - pool_exp) * (pool_obs - pool_exp) / pool_exp;
            cells += 1;
        } else if pool_obs > 0.0 {
            stat = f64::INFINITY; // samples where the pdf says none can be
        }
    }
    let dof = cells.saturating_sub(1).max(1);
    let p_value = if stat.is_finite() {
        gamma_q(dof as f64 / 2.0, stat / 2.0)
    } else {
        0.0
    };
    Chi2Outcome {
        statistic: stat,
        dof,
        p_value,
        pooled_cells: pooled,
    }
}

/// θ bin edges π (j/J)², finer towards the forward direction.
pub fn forward_biased_edges(j: usize) -> Vec<f64> {
    (0..=j)
        .map(|i| std::f64::consts::PI * (i as f64 / j as f64).powi(2))
        .collect()
}

#[test]
fn gamma_q_known_values() {
    // Q(1, x) = e^{−x}; Q(k/2, χ²/2) at the 5 % critical values of χ².
    assert!((gamma_q(1.0, 2.0) - (-2.0f64).exp()).abs() < 1e-13);
    assert!((gamma_q(0.5, 3.841_458_820_694_124 / 2.0) - 0.05).abs() < 1e-9);
    assert!((gamma_q(5.0, 18.307_038_053_275_146 / 2.0) - 0.05).abs() < 1e-9);
    assert!((gamma_q(50.0, 124.342_113_404_6 / 2.0) - 0.05).abs() < 1e-7);
}
