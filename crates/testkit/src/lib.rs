//! # testkit — the statistics of the statistical tests
//!
//! One kit for every Monte Carlo test of the workspace (a dev-dependency
//! only; it depends on no workspace crate):
//!
//! - [`chi2_counts`]: Pearson's chi-square of observed counts against
//!   expected counts (cells expecting fewer than 5 pooled into one), with its
//!   p-value from the regularised upper incomplete gamma function.
//! - [`chi2_direction_test`]: the Mitsuba-style test of a direction sampler:
//!   the sampler returns a whole unit vector (so its azimuth is the code's
//!   under test, not the harness's), cells are θ bins × φ bins about an
//!   axis, expected counts integrate the claimed density per steradian.
//! - [`sidak_alpha`], [`normal_quantile`], [`student_t_quantile`]: the
//!   thresholds, from a false-alarm rate for a whole family of comparisons
//!   (Šidák: α = 1 − (1 − α_family)^{1/m}).
//! - [`Comparison`]: two Monte Carlo estimates compared by batch means
//!   (Welch's t with the Welch–Satterthwaite degrees of freedom), every
//!   comparison of a test in one family.
//! - [`seed`]: the fixed seeds of the statistical tests, shifted by the
//!   environment variable `STOKES_TEST_SEED_OFFSET` (`make test-seeds` runs
//!   the statistical tests under ten offsets, to show the thresholds hold
//!   for other random streams too and no seed was picked).
//! - [`percus_yevick`]: the PY hard-sphere S(q) by a second route (the
//!   direct correlation function, transformed numerically).

#![warn(missing_docs)]

pub mod percus_yevick;

use std::f64::consts::PI;

/// The environment variable that shifts every seed given to [`seed`].
pub const SEED_OFFSET_VAR: &str = "STOKES_TEST_SEED_OFFSET";

/// The seed a statistical test uses for its fixed seed `base`: `base` itself
/// unless `STOKES_TEST_SEED_OFFSET` = k ≠ 0, then `base` + k · (2⁶⁴/φ) (the
/// golden-ratio increment, so offsets never map one test's seed onto another
/// test's nearby base seed).
pub fn seed(base: u64) -> u64 {
    let k: u64 = std::env::var(SEED_OFFSET_VAR)
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(0);
    base.wrapping_add(k.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// SplitMix64 (Steele, Lea & Flood 2014): tiny, fast, deterministic; for
/// tests of samplers that take uniform numbers rather than a stream.
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The next 64 random bits.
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
pub fn ln_gamma(a: f64) -> f64 {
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
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + s.ln()
}

/// Regularised upper incomplete gamma Q(a, x) = Γ(a, x)/Γ(a): series below
/// a + 1, Lentz continued fraction above (the Numerical Recipes §6.2 method).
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

/// P(χ²_dof ≥ x).
pub fn chi2_sf(x: f64, dof: usize) -> f64 {
    gamma_q(dof as f64 / 2.0, x / 2.0)
}

/// P(|Z| ≥ z) for a standard normal Z: erfc(z/√2) = Q(1/2, z²/2).
pub fn normal_two_sided_p(z: f64) -> f64 {
    gamma_q(0.5, 0.5 * z * z)
}

/// The standard normal quantile Φ⁻¹(p), 0 < p < 1: Acklam's rational
/// approximation (relative error 1.15e-9) refined by one Halley step on
/// Φ(x) − p (Φ from [`gamma_q`]), so |error| < 1e-12 in the tails used here.
pub fn normal_quantile(p: f64) -> f64 {
    assert!(p > 0.0 && p < 1.0, "normal_quantile({p})");
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let lo = 0.024_25;
    let x = if p < lo {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - lo {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        let q = (-2.0 * (1.0 - p).ln()).sqrt();
        -(((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    // Φ(x) = 1 − ½ erfc(x/√2) for x ≥ 0, ½ erfc(−x/√2) below.
    let phi = if x >= 0.0 {
        1.0 - 0.5 * normal_two_sided_p(x)
    } else {
        0.5 * normal_two_sided_p(x)
    };
    let e = phi - p;
    let u = e * (2.0 * PI).sqrt() * (0.5 * x * x).exp();
    x - u / (1.0 + 0.5 * x * u)
}

/// The per-comparison false-alarm rate that gives `family_alpha` for `m`
/// independent comparisons (Šidák): 1 − (1 − α_family)^{1/m}.
pub fn sidak_alpha(family_alpha: f64, m: usize) -> f64 {
    assert!(m >= 1);
    -((-family_alpha).ln_1p() / m as f64).exp_m1()
}

/// The two-sided threshold |z| of a standard normal for per-comparison
/// rate `alpha`.
pub fn normal_threshold(alpha: f64) -> f64 {
    normal_quantile(1.0 - 0.5 * alpha)
}

/// The Student t quantile t_ν(p) for p > ½ by the Cornish–Fisher expansion
/// about the normal quantile (Abramowitz & Stegun 26.7.5, four terms;
/// relative error below 1e-3 for ν ≥ 10 and p ≤ 1 − 1e-7).
pub fn student_t_quantile(p: f64, dof: f64) -> f64 {
    let z = normal_quantile(p);
    let z2 = z * z;
    let g1 = (z2 + 1.0) * z / 4.0;
    let g2 = ((5.0 * z2 + 16.0) * z2 + 3.0) * z / 96.0;
    let g3 = (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) * z / 384.0;
    let g4 = ((((79.0 * z2 + 776.0) * z2 + 1482.0) * z2 - 1920.0) * z2 - 945.0) * z / 92_160.0;
    z + g1 / dof + g2 / dof.powi(2) + g3 / dof.powi(3) + g4 / dof.powi(4)
}

/// Mean and standard error of the mean of per-batch values (batch means).
pub fn batch_mean(values: &[f64]) -> (f64, f64) {
    let m = values.len() as f64;
    assert!(m >= 2.0, "batch means need at least two batches");
    let mean = values.iter().sum::<f64>() / m;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (m - 1.0);
    (mean, (var / m).sqrt())
}

/// Result of a chi-square test.
#[derive(Debug, Clone)]
pub struct Chi2Outcome {
    /// Pearson's X² = Σ (o − e)²/e over the cells after pooling.
    pub statistic: f64,
    /// Degrees of freedom: cells after pooling − 1.
    pub dof: usize,
    /// Probability of a statistic at least this large under the null hypothesis.
    pub p_value: f64,
    /// Cells that expected fewer than 5 counts, pooled into one.
    pub pooled_cells: usize,
    /// The cell with the largest (o − e)²/e: (index, observed, expected).
    pub worst_cell: (usize, f64, f64),
}

impl Chi2Outcome {
    /// Panics with the statistic, its p-value and the worst cell when the
    /// p-value is below `alpha`.
    pub fn assert_passes(&self, what: &str, alpha: f64) {
        eprintln!(
            "{what}: chi2 = {:.1}, dof = {}, p = {:.3e} (alpha {alpha:.2e}), worst cell {:?}",
            self.statistic, self.dof, self.p_value, self.worst_cell
        );
        assert!(
            self.p_value >= alpha,
            "{what}: rejected at alpha {alpha:.2e}: chi2 = {:.1} on {} dof, p = {:.3e}; worst cell #{} observed {} expected {:.1}",
            self.statistic,
            self.dof,
            self.p_value,
            self.worst_cell.0,
            self.worst_cell.1,
            self.worst_cell.2
        );
    }
}

/// Pearson's chi-square of `observed` counts against `expected` counts (the
/// same total, up to the probability outside all cells). Cells expecting
/// fewer than 5 are pooled into one cell; a count where the expectation is
/// 0 gives an infinite statistic (p = 0). dof = cells − 1.
pub fn chi2_counts(observed: &[u64], expected: &[f64]) -> Chi2Outcome {
    assert_eq!(observed.len(), expected.len());
    let (mut stat, mut cells) = (0.0, 0usize);
    let (mut pool_obs, mut pool_exp, mut pooled) = (0.0, 0.0, 0usize);
    let mut worst = (0usize, 0.0, 0.0, -1.0);
    for (i, (o, e)) in observed.iter().zip(expected).enumerate() {
        let o = *o as f64;
        if *e < 5.0 {
            pool_obs += o;
            pool_exp += e;
            pooled += 1;
        } else {
            let c = (o - e) * (o - e) / e;
            if c > worst.3 {
                worst = (i, o, *e, c);
            }
            stat += c;
            cells += 1;
        }
    }
    if pooled > 0 {
        if pool_exp > 0.0 {
            stat += (pool_obs - pool_exp) * (pool_obs - pool_exp) / pool_exp;
            cells += 1;
        } else if pool_obs > 0.0 {
            stat = f64::INFINITY;
        }
    }
    let dof = cells.saturating_sub(1).max(1);
    let p_value = if stat.is_finite() {
        chi2_sf(stat, dof)
    } else {
        0.0
    };
    Chi2Outcome {
        statistic: stat,
        dof,
        p_value,
        pooled_cells: pooled,
        worst_cell: (worst.0, worst.1, worst.2),
    }
}

/// Draws `n` samples of a discrete sampler (`draw` returns a cell index)
/// and tests them against the probabilities `p` (summing to 1).
pub fn chi2_discrete(mut draw: impl FnMut() -> usize, p: &[f64], n: usize) -> Chi2Outcome {
    let mut counts = vec![0u64; p.len()];
    for _ in 0..n {
        let i = draw();
        assert!(i < p.len(), "sampler returned cell {i} of {}", p.len());
        counts[i] += 1;
    }
    let expected: Vec<f64> = p.iter().map(|x| x * n as f64).collect();
    chi2_counts(&counts, &expected)
}

/// Two unit vectors perpendicular to `axis` (unit) and to each other: the
/// harness's own frame for measuring azimuths.
fn frame(axis: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let a = if axis[0].abs() < 0.6 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let d = a[0] * axis[0] + a[1] * axis[1] + a[2] * axis[2];
    let mut e1 = [a[0] - d * axis[0], a[1] - d * axis[1], a[2] - d * axis[2]];
    let l = (e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]).sqrt();
    e1.iter_mut().for_each(|x| *x /= l);
    let e2 = [
        axis[1] * e1[2] - axis[2] * e1[1],
        axis[2] * e1[0] - axis[0] * e1[2],
        axis[0] * e1[1] - axis[1] * e1[0],
    ];
    (e1, e2)
}

/// Mitsuba-style chi-square test of a direction sampler against its
/// density per steradian `pdf(cos θ)` about the unit vector `axis`
/// (azimuthally symmetric about it).
///
/// `sample()` returns a unit direction: θ and φ are measured by the harness
/// in its own frame about `axis`, so the sampler's azimuth is under test as
/// well. Cells: θ bins with the given edges (radians, 0 … π) × `n_phi`
/// uniform φ bins; expected counts are `n` × the density integrated over
/// each cell (composite Simpson in θ, 512 panels per θ bin, of
/// p(cos θ) sin θ, times Δφ). Also checks every sample is a unit vector
/// (|1 − |d|| < 1e-9).
pub fn chi2_direction_test(
    mut sample: impl FnMut() -> [f64; 3],
    axis: [f64; 3],
    pdf: impl Fn(f64) -> f64,
    theta_edges: &[f64],
    n_phi: usize,
    n: usize,
) -> Chi2Outcome {
    let nt = theta_edges.len() - 1;
    let (e1, e2) = frame(axis);
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let mut counts = vec![0u64; nt * n_phi];
    let two_pi = 2.0 * PI;
    for _ in 0..n {
        let d = sample();
        let len = dot(d, d).sqrt();
        assert!((len - 1.0).abs() < 1e-9, "not a unit vector: {d:?}");
        let mu = dot(d, axis).clamp(-1.0, 1.0);
        let theta = mu.acos();
        let phi = dot(d, e2).atan2(dot(d, e1)).rem_euclid(two_pi);
        let it = theta_edges.partition_point(|&e| e <= theta).clamp(1, nt) - 1;
        let ip = ((phi / two_pi * n_phi as f64) as usize).min(n_phi - 1);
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
    chi2_counts(&counts, &expected)
}

/// θ bin edges π (j/J)², finer towards the forward direction.
pub fn forward_biased_edges(j: usize) -> Vec<f64> {
    (0..=j)
        .map(|i| PI * (i as f64 / j as f64).powi(2))
        .collect()
}

/// θ bin edges of equal solid angle over [0, θ_max]: cos θ uniform.
pub fn equal_solid_angle_edges(j: usize, theta_max: f64) -> Vec<f64> {
    let c_max = theta_max.cos();
    (0..=j)
        .map(|i| {
            (1.0 - (1.0 - c_max) * i as f64 / j as f64)
                .clamp(-1.0, 1.0)
                .acos()
        })
        .collect()
}

/// A family of two-sample comparisons of Monte Carlo estimates by batch
/// means, with one family-wise false-alarm rate.
///
/// Each comparison gives Welch's t = (mean_b − mean_a) / √(se_a² + se_b²)
/// and the Welch–Satterthwaite degrees of freedom; it fails when |t|
/// exceeds the two-sided Student-t quantile at the Šidák per-comparison
/// rate for the family (so the whole test raises a false alarm with
/// probability `family_alpha`, the comparisons being close to independent).
/// Standard errors are floored at `floor` (one photon's worth of the
/// total), for observables so sparse that a run may see none.
pub struct Comparison {
    what: String,
    rows: Vec<(String, f64, f64, f64, f64, f64)>,
}

/// The result of one comparison: (name, mean a, se a, mean b, se b, dof).
impl Comparison {
    /// An empty family; `what` names the test in its messages.
    pub fn new(what: &str) -> Self {
        Self {
            what: what.to_string(),
            rows: Vec::new(),
        }
    }

    /// Adds the comparison of per-batch values `a` and `b` of one observable.
    pub fn add(&mut self, name: &str, a: &[f64], b: &[f64], floor_a: f64, floor_b: f64) {
        let (ma, sa) = batch_mean(a);
        let (mb, sb) = batch_mean(b);
        let (sa, sb) = (sa.max(floor_a), sb.max(floor_b));
        let (va, vb) = (sa * sa, sb * sb);
        let (na, nb) = (a.len() as f64 - 1.0, b.len() as f64 - 1.0);
        let dof = (va + vb).powi(2) / (va * va / na + vb * vb / nb);
        self.rows.push((name.to_string(), ma, sa, mb, sb, dof));
    }

    /// Number of comparisons added.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether no comparison was added.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The largest |t| of the family so far, in units of its threshold
    /// (a value above 1 fails).
    pub fn worst(&self, family_alpha: f64) -> f64 {
        let alpha = sidak_alpha(family_alpha, self.rows.len().max(1));
        self.rows
            .iter()
            .map(|(_, ma, sa, mb, sb, dof)| {
                let t = (mb - ma) / (sa * sa + sb * sb).sqrt();
                t.abs() / student_t_quantile(1.0 - 0.5 * alpha, *dof)
            })
            .fold(0.0, f64::max)
    }

    /// Prints every comparison and panics listing those beyond their
    /// threshold.
    pub fn assert_all(&self, family_alpha: f64) {
        let m = self.rows.len();
        let alpha = sidak_alpha(family_alpha, m);
        let mut failures = Vec::new();
        for (name, ma, sa, mb, sb, dof) in &self.rows {
            let t = (mb - ma) / (sa * sa + sb * sb).sqrt();
            let thr = student_t_quantile(1.0 - 0.5 * alpha, *dof);
            let line = format!(
                "{}: {name:>22}: {ma:.6} ± {sa:.1e} vs {mb:.6} ± {sb:.1e}, t = {t:+.2} (|t| < {thr:.2}, dof {dof:.0})",
                self.what
            );
            eprintln!("{line}");
            if !(t.abs() < thr) {
                failures.push(line);
            }
        }
        eprintln!(
            "{}: {m} comparisons, family false-alarm rate {family_alpha:.0e} (Šidák: {alpha:.2e} each)",
            self.what
        );
        assert!(
            failures.is_empty(),
            "{} comparison(s) beyond threshold:\n{}",
            failures.len(),
            failures.join("\n")
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_q_known_values() {
        // Q(1, x) = e^{−x}; Q(k/2, χ²/2) at the 5 % critical values of χ².
        assert!((gamma_q(1.0, 2.0) - (-2.0f64).exp()).abs() < 1e-13);
        assert!((gamma_q(0.5, 3.841_458_820_694_124 / 2.0) - 0.05).abs() < 1e-9);
        assert!((gamma_q(5.0, 18.307_038_053_275_146 / 2.0) - 0.05).abs() < 1e-9);
        assert!((gamma_q(50.0, 124.342_113_404_6 / 2.0) - 0.05).abs() < 1e-7);
    }

    #[test]
    fn normal_quantiles_match_tables() {
        // Φ⁻¹(0.975) = 1.959963984540054, Φ⁻¹(1 − 1e-6) = 4.753424308822899
        // (standard tables, e.g. R's qnorm).
        assert!((normal_quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-10);
        assert!((normal_quantile(1.0 - 1e-6) - 4.753_424_308_822_899).abs() < 1e-8);
        assert!((normal_quantile(0.025) + 1.959_963_984_540_054).abs() < 1e-10);
        assert!((normal_two_sided_p(1.959_963_984_540_054) - 0.05).abs() < 1e-12);
    }

    #[test]
    fn t_quantiles_match_tables() {
        // t_{0.975} for ν = 10, 30: 2.228139, 2.042272; t_{0.9995}, ν = 20: 3.849516.
        assert!((student_t_quantile(0.975, 10.0) - 2.228_139).abs() < 2e-3);
        assert!((student_t_quantile(0.975, 30.0) - 2.042_272).abs() < 2e-4);
        assert!((student_t_quantile(0.9995, 20.0) - 3.849_516).abs() < 4e-3);
    }

    #[test]
    fn sidak_is_the_exact_inverse() {
        let a = sidak_alpha(0.01, 96);
        assert!(((1.0 - a).powi(96) - 0.99).abs() < 1e-14);
    }

    #[test]
    fn chi2_accepts_a_fair_die_and_rejects_a_loaded_one() {
        let mut r = SplitMix64(1);
        let p = [1.0 / 6.0; 6];
        let fair = chi2_discrete(|| (r.next_f64() * 6.0) as usize, &p, 600_000);
        assert!(fair.p_value > 1e-3, "{fair:?}");
        // 2 % more mass on one face (taken from the others).
        let loaded = chi2_discrete(
            || {
                let u = r.next_f64();
                if u < 0.17 {
                    0
                } else {
                    1 + ((u - 0.17) / 0.83 * 5.0) as usize
                }
            },
            &p,
            600_000,
        );
        assert!(loaded.p_value < 1e-6, "{loaded:?}");
    }
}

/// The environment variable naming the file where [`skip`] records skips.
pub const SKIP_LOG_VAR: &str = "STOKES_TEST_SKIP_LOG";

/// Records that test `test` could not check anything on this machine
/// (Rust has no run-time skip: the test passes, so it must say so): prints
/// `SKIPPED: test: reason` and appends that line to the file named by
/// `STOKES_TEST_SKIP_LOG`, which `make test` counts and lists at the end.
pub fn skip(test: &str, reason: &str) {
    let line = format!("SKIPPED: {test}: {reason}");
    eprintln!("{line}");
    if let Ok(path) = std::env::var(SKIP_LOG_VAR) {
        use std::io::Write;
        if let Ok(mut f) = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
        {
            let _ = writeln!(f, "{line}");
        }
    }
}
