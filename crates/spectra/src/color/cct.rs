//! Correlated colour temperature and distance from the Planckian locus.
//!
//! The locus is built here from Planck's law (CODATA h, c, k) and the CIE
//! 1931 2° CMFs over their full 360–830 nm range at 1 nm:
//! (X, Y, Z)(T) = Σ_λ B_λ(λ, T) (x̄, ȳ, z̄)(λ), then CIE 1960 (u, v).
//! We do not use the `colorimetry` crate's 380–780 nm locus (off by up to
//! ~6 K against 360–830 nm references such as colour-science, as we measured).
//!
//! - [`cct_duv_ohno`]: Ohno, Y. (2014) "Practical use and calculation of CCT
//!   and Duv", LEUKOS 10(1):47–55 ("Ohno 2013"): nearest point of a
//!   Planckian table in CIE 1960 (u, v), refined by the triangular solution
//!   (|Duv| < 0.002) or the parabolic solution. Our table is geometric in T
//!   with 0.1 % steps from 1000 K to 100 000 K (the colour-science default).
//!   Duv is positive above the locus (ANSI C78.377 / colour-science sign).
//! - [`cct_robertson`]: Robertson, A. R. (1968) JOSA 58:1528, interpolation
//!   between the 31 published isotemperature lines (1667 K … ∞).

use std::sync::OnceLock;

use super::data;
use crate::analytic::planck_radiance_w_per_sr_m2_nm;
use crate::SpectraError;

/// CIE 1960 (u, v) of a blackbody at `t_k` over 360–830 nm.
fn planck_uv_1960(t_k: f64) -> (f64, f64) {
    let c = data::cmf_1931();
    let (mut x, mut y, mut z) = (0.0, 0.0, 0.0);
    for (j, &l) in c.lambda_nm.iter().enumerate() {
        let b = planck_radiance_w_per_sr_m2_nm(l, t_k);
        x += b * c.x_bar.values()[j];
        y += b * c.y_bar.values()[j];
        z += b * c.z_bar.values()[j];
    }
    let d = x + 15.0 * y + 3.0 * z;
    (4.0 * x / d, 6.0 * y / d)
}

/// Planckian locus point (CIE 1976 u′, v′) at `cct_k`, over 360–830 nm.
pub fn planck_uv_prime(cct_k: f64) -> (f64, f64) {
    let (u, v) = planck_uv_1960(cct_k);
    (u, 1.5 * v)
}

const OHNO_START_K: f64 = 1000.0;
const OHNO_END_K: f64 = 100_000.0;
const OHNO_SPACING: f64 = 1.001;

/// (T, u, v) of the Ohno Planckian table.
fn ohno_table() -> &'static [(f64, f64, f64)] {
    static T: OnceLock<Vec<(f64, f64, f64)>> = OnceLock::new();
    T.get_or_init(|| {
        let mut out = Vec::new();
        let mut t = OHNO_START_K;
        while t <= OHNO_END_K * (1.0 + 1e-12) {
            let (u, v) = planck_uv_1960(t);
            out.push((t, u, v));
            t *= OHNO_SPACING;
        }
        out
    })
}

/// The distance in (u, v) from table point `k`.
#[inline]
fn ohno_distance(table: &[(f64, f64, f64)], k: usize, u: f64, v: f64) -> f64 {
    ((table[k].1 - u).powi(2) + (table[k].2 - v).powi(2)).sqrt()
}

/// The nearest point of the Ohno table to (u, v) (CIE 1960), the first of
/// equals, and its distance. The block whose bounding box is nearest is
/// scanned first; then every block whose box is not farther than the best
/// so far. The distance to a box is a lower bound of every distance in it,
/// in floating point too (subtraction, squares, sum and sqrt are
/// monotone), and equal distances go to the lower index, so this finds
/// exactly the point a full scan in table order finds.
fn ohno_nearest(u: f64, v: f64) -> (usize, f64) {
    let table = ohno_table();
    let blocks = ohno_blocks();
    let bound = |bx: &OhnoBlock| {
        let du = (bx.u_min - u).max(u - bx.u_max).max(0.0);
        let dv = (bx.v_min - v).max(v - bx.v_max).max(0.0);
        (du.powi(2) + dv.powi(2)).sqrt()
    };
    let mut best = usize::MAX;
    let mut best_d = f64::INFINITY;
    let scan = |b: usize, best: &mut usize, best_d: &mut f64| {
        for k in b * OHNO_BLOCK..((b + 1) * OHNO_BLOCK).min(table.len()) {
            let d = ohno_distance(table, k, u, v);
            if d < *best_d || (d == *best_d && k < *best) {
                *best_d = d;
                *best = k;
            }
        }
    };
    let first = (0..blocks.len())
        .min_by(|&a, &b| bound(&blocks[a]).total_cmp(&bound(&blocks[b])))
        .unwrap_or(0);
    scan(first, &mut best, &mut best_d);
    for (b, bx) in blocks.iter().enumerate() {
        if b != first && !(bound(bx) > best_d) {
            scan(b, &mut best, &mut best_d);
        }
    }
    if best == usize::MAX {
        best = 0; // no finite distance (not reached: inputs are finite)
    }
    (best, best_d)
}

/// Points of the Ohno table per block of [`ohno_blocks`].
const OHNO_BLOCK: usize = 64;

/// The bounding box in (u, v) of a block of the Ohno table.
struct OhnoBlock {
    u_min: f64,
    u_max: f64,
    v_min: f64,
    v_max: f64,
}

/// The bounding boxes of the Ohno table's consecutive blocks of [`OHNO_BLOCK`] points.
fn ohno_blocks() -> &'static [OhnoBlock] {
    static B: OnceLock<Vec<OhnoBlock>> = OnceLock::new();
    B.get_or_init(|| {
        ohno_table()
            .chunks(OHNO_BLOCK)
            .map(|c| OhnoBlock {
                u_min: c.iter().map(|p| p.1).fold(f64::INFINITY, f64::min),
                u_max: c.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max),
                v_min: c.iter().map(|p| p.2).fold(f64::INFINITY, f64::min),
                v_max: c.iter().map(|p| p.2).fold(f64::NEG_INFINITY, f64::max),
            })
            .collect()
    })
}

/// CCT (K) and Duv by Ohno (2013/2014) from CIE 1976 (u′, v′). Errors when the
/// nearest locus point is at the end of the 1000–100 000 K table (CCT undefined,
/// e.g. a saturated blue) or the input is not finite.
pub fn cct_duv_ohno(u_prime: f64, v_prime: f64) -> Result<(f64, f64), SpectraError> {
    if !(u_prime.is_finite() && v_prime.is_finite()) {
        return Err(SpectraError::Color(format!(
            "CCT of a non-finite chromaticity u'={u_prime}, v'={v_prime}"
        )));
    }
    let (u, v) = (u_prime, v_prime * 2.0 / 3.0);
    let table = ohno_table();
    let dist = |k: usize| ohno_distance(table, k, u, v);
    let (best, best_d) = ohno_nearest(u, v);
    if best == 0 || best == table.len() - 1 {
        return Err(SpectraError::Color(format!(
            "chromaticity u'={u_prime:.5}, v'={v_prime:.5} is nearest to the end of the Planckian locus \
             ({OHNO_START_K}–{OHNO_END_K} K): its CCT is undefined"
        )));
    }
    let (tp, up, vp) = table[best - 1];
    let (ti, _, _) = table[best];
    let (tn, un, vn) = table[best + 1];
    let (dp, di, dn) = (dist(best - 1), best_d, dist(best + 1));
    // Triangular solution.
    let l = ((un - up).powi(2) + (vn - vp).powi(2)).sqrt();
    let x = (dp * dp - dn * dn + l * l) / (2.0 * l);
    let t_t = tp + (tn - tp) * (x / l);
    let vtx = vp + (vn - vp) * (x / l);
    let sign = if v - vtx >= 0.0 { 1.0 } else { -1.0 };
    let duv_t = (dp * dp - x * x).max(0.0).sqrt() * sign;
    if duv_t.abs() < 0.002 {
        return Ok((t_t, duv_t));
    }
    // Parabolic solution through the three distances.
    let xx = (tn - ti) * (tp - tn) * (ti - tp);
    let a = (tp * (dn - di) + ti * (dp - dn) + tn * (di - dp)) / xx;
    let b = -(tp * tp * (dn - di) + ti * ti * (dp - dn) + tn * tn * (di - dp)) / xx;
    let c = -(dp * (tn - ti) * ti * tn + di * (tp - tn) * tp * tn + dn * (ti - tp) * tp * ti) / xx;
    let t_p = -b / (2.0 * a);
    let duv_p = (a * t_p * t_p + b * t_p + c) * sign;
    Ok((t_p, duv_p))
}

/// Signed distance in CIE 1960 (u, v) from (u′, v′) to the locus point at
/// `cct_k` (positive above the locus, i.e. at larger v).
pub fn duv_planck(u_prime: f64, v_prime: f64, cct_k: f64) -> f64 {
    let (u, v) = (u_prime, v_prime * 2.0 / 3.0);
    let (ul, vl) = planck_uv_1960(cct_k);
    let d = ((u - ul).powi(2) + (v - vl).powi(2)).sqrt();
    if v >= vl {
        d
    } else {
        -d
    }
}

/// CCT (K) by Robertson (1968) from CIE 1976 (u′, v′), interpolating between
/// the published isotemperature lines (mired 0 … 600, i.e. ∞ … 1667 K). Errors
/// outside that range.
pub fn cct_robertson(u_prime: f64, v_prime: f64) -> Result<f64, SpectraError> {
    if !(u_prime.is_finite() && v_prime.is_finite()) {
        return Err(SpectraError::Color(format!(
            "CCT of a non-finite chromaticity u'={u_prime}, v'={v_prime}"
        )));
    }
    let (u, v) = (u_prime, v_prime * 2.0 / 3.0);
    let lines = data::robertson_lines();
    // Signed distance to each isotemperature line (positive on the hotter side).
    let dt: Vec<f64> = lines
        .iter()
        .map(|&[_, ui, vi, t]| {
            let len = (1.0 + t * t).sqrt();
            (v - vi) / len - (u - ui) * t / len
        })
        .collect();
    if dt[0] <= 0.0 {
        return Err(SpectraError::Color(format!(
            "chromaticity u'={u_prime:.5}, v'={v_prime:.5} lies beyond the infinite-temperature isotherm (Robertson)"
        )));
    }
    for i in 1..lines.len() {
        if dt[i] <= 0.0 {
            let f = -dt[i] / (dt[i - 1] - dt[i]);
            let mired = lines[i - 1][0] * f + lines[i][0] * (1.0 - f);
            if mired <= 0.0 {
                return Err(SpectraError::Color("CCT is infinite (Robertson)".into()));
            }
            return Ok(1e6 / mired);
        }
    }
    Err(SpectraError::Color(format!(
        "chromaticity u'={u_prime:.5}, v'={v_prime:.5} is below 1667 K, outside Robertson's isotemperature lines"
    )))
}

/// The CIE 1976 (u′, v′) at `cct_k` and `duv`: the Planckian locus point
/// moved by `duv` along the locus normal in CIE 1960 (u, v), toward larger
/// v for a positive Duv (the sign of [`cct_duv_ohno`]). The inverse of
/// [`cct_duv_ohno`] to its accuracy; the normal is taken from the locus
/// tangent by central differences at ±0.01 % in T.
pub fn uv_prime_of_cct_duv(cct_k: f64, duv: f64) -> (f64, f64) {
    let (u, v) = planck_uv_1960(cct_k);
    let (u1, v1) = planck_uv_1960(cct_k * 1.0001);
    let (u0, v0) = planck_uv_1960(cct_k * 0.9999);
    let (tu, tv) = (u1 - u0, v1 - v0);
    let len = (tu * tu + tv * tv).sqrt();
    // Normal = tangent turned by 90°, oriented toward +v.
    let (mut nu, mut nv) = (-tv / len, tu / len);
    if nv < 0.0 {
        (nu, nv) = (-nu, -nv);
    }
    (u + duv * nu, 1.5 * (v + duv * nv))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locus_points_round_trip_through_ohno_and_robertson() {
        for t in [
            1500.0, 2000.0, 2856.0, 4000.0, 5000.0, 6504.0, 10_000.0, 20_000.0,
        ] {
            let (u, v) = planck_uv_prime(t);
            let (cct, duv) = cct_duv_ohno(u, v).unwrap();
            assert!((cct / t - 1.0).abs() < 1e-5, "{t}: {cct}");
            assert!(duv.abs() < 1e-6, "{t}: duv {duv}");
            if t >= 1700.0 {
                let r = cct_robertson(u, v).unwrap();
                // Robertson's table was computed with 1968 CMF/c2 and linear isotherm interpolation
                assert!((r / t - 1.0).abs() < 2e-3, "{t}: robertson {r}");
            }
        }
    }

    #[test]
    fn off_locus_points_have_the_right_duv_sign_and_size() {
        // move 0.01 along the normal of the locus at 3000 K, in CIE 1960
        let t = 3000.0;
        let (u0, v0) = planck_uv_1960(t);
        let (u1, v1) = planck_uv_1960(t * 1.0001);
        let (tu, tv) = (u1 - u0, v1 - v0);
        let n = (tu * tu + tv * tv).sqrt();
        let (nu, nv) = (tv / n, -tu / n); // normal pointing to larger v (above the locus)
        assert!(nv > 0.0);
        for duv in [0.001, 0.01, -0.01, 0.02] {
            let (u, v) = (u0 + duv * nu, v0 + duv * nv);
            let (cct, d) = cct_duv_ohno(u, 1.5 * v).unwrap();
            assert!((d - duv).abs() < 2e-5, "duv {duv}: {d}");
            assert!((cct / t - 1.0).abs() < 2e-3, "duv {duv}: cct {cct}");
            assert!((duv_planck(u, 1.5 * v, cct) - d).abs() < 1e-4);
        }
    }

    #[test]
    fn cct_out_of_range_is_an_error() {
        // a 450 nm-ish saturated blue
        assert!(cct_duv_ohno(0.2, 0.05).is_err());
        // The block scan finds the point a full scan finds (index and
        // distance, bit for bit) over the whole chromaticity diagram, near
        // the locus and on it.
        let table = ohno_table();
        let full = |u: f64, v: f64| {
            let (mut best, mut best_d) = (0, f64::INFINITY);
            for k in 0..table.len() {
                let d = ohno_distance(table, k, u, v);
                if d < best_d {
                    best_d = d;
                    best = k;
                }
            }
            (best, best_d)
        };
        let mut points: Vec<(f64, f64)> = (0..=150)
            .flat_map(|i| (0..=150).map(move |j| (0.6 * i as f64 / 150.0, 0.45 * j as f64 / 150.0)))
            .collect();
        points.extend(table.iter().step_by(7).flat_map(|p| {
            [
                (p.1, p.2),
                (p.1 + 1e-3, p.2 - 2e-3),
                (p.1 - 3e-4, p.2 + 5e-3),
            ]
        }));
        for (u, v) in points {
            let (k, d) = ohno_nearest(u, v);
            let (k0, d0) = full(u, v);
            assert_eq!((k, d.to_bits()), (k0, d0.to_bits()), "({u}, {v})");
        }
        assert!(cct_robertson(0.2, 0.05).is_err());
        assert!(cct_duv_ohno(f64::NAN, 0.4).is_err());
    }

    #[test]
    fn cct_duv_points_round_trip() {
        for (t, duv) in [
            (2700.0, 0.0),
            (3000.0, 0.002),
            (4000.0, -0.003),
            (6500.0, 0.001),
        ] {
            let (u, v) = uv_prime_of_cct_duv(t, duv);
            let (t2, d2) = cct_duv_ohno(u, v).unwrap();
            assert!(
                (t2 - t).abs() < 0.5 && (d2 - duv).abs() < 2e-5,
                "{t} {duv}: {t2} {d2}"
            );
        }
    }
}
