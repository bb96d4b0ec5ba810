//! CIE 13.3-1995 colour rendering index: the general index Ra and the special
//! indices R1–R14.
//!
//! Method (CIE 13.3-1995 §5; the same steps as colour-science's "CIE 1995"):
//! 1. CCT of the test source by Robertson (1968) in CIE 1960 (u, v).
//! 2. Reference illuminant at that CCT: Planck's law below 5000 K, else CIE
//!    daylight S(λ) = S0 + M1 S1 + M2 S2 with the CIE D-series chromaticity
//!    x_D(T) and M1, M2 rounded to 3 decimals (CIE 15:2004 §3.1).
//! 3. For each TCS j: XYZ under test and reference (Y of the illuminant = 100),
//!    CIE 1960 (u, v); von Kries adaptation of the test samples in (c, d)
//!    coordinates, c = (4 − u − 10v)/v, d = (1.708v + 0.404 − 1.481u)/v;
//!    CIE 1964 U*V*W*: W* = 25 Y^(1/3) − 17, U* = 13 W* (u − u_r),
//!    V* = 13 W* (v − v_r) with (u_r, v_r) the reference white.
//! 4. R_j = 100 − 4.6 ΔE_j; Ra = mean of R1–R8.
//!
//! All integrals are sums over the grid's bins with the TCS reflectances,
//! the reference illuminant and the CMFs each bin-averaged on the grid.

use super::{cct_robertson, data, Colorimetry, Xyz};
use crate::analytic::Blackbody;
use crate::{SpectraError, WavelengthGrid};

/// CIE 13.3 colour rendering: general index Ra and special indices R1..R14 (`r[0]` = R1, `r[8]` = R9).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cri {
    /// General colour rendering index Ra: the mean of R1..R8.
    pub ra: f64,
    /// Special indices R1..R14: `r[i]` is R(i+1).
    pub r: [f64; 14],
    /// The Robertson CCT that chose the reference illuminant (K).
    pub reference_cct_k: f64,
}

/// The CIE D-series chromaticity (x_D, y_D) at CCT `t_k` (CIE 15:2004 eq. 3.3/3.4).
pub fn daylight_xy(t_k: f64) -> (f64, f64) {
    let (t, t2, t3) = (t_k, t_k * t_k, t_k * t_k * t_k);
    let x = if t <= 7000.0 {
        -4.6070e9 / t3 + 2.9678e6 / t2 + 0.09911e3 / t + 0.244063
    } else {
        -2.0064e9 / t3 + 1.9018e6 / t2 + 0.24748e3 / t + 0.237040
    };
    (x, -3.000 * x * x + 2.870 * x - 0.275)
}

/// CIE daylight at CCT `t_k` as bin averages of S0 + M1 S1 + M2 S2 on `grid`.
pub fn daylight_bin_averages(grid: &WavelengthGrid, t_k: f64) -> Vec<f64> {
    let (x, y) = daylight_xy(t_k);
    let m = 0.0241 + 0.2562 * x - 0.7341 * y;
    let m1 = ((-1.3515 - 1.7703 * x + 5.9114 * y) / m * 1000.0).round() / 1000.0;
    let m2 = ((0.0300 - 31.4424 * x + 30.0717 * y) / m * 1000.0).round() / 1000.0;
    let b = data::d_series_basis();
    let (s0, s1, s2) = (
        b[0].bin_averages(grid),
        b[1].bin_averages(grid),
        b[2].bin_averages(grid),
    );
    (0..grid.len())
        .map(|i| s0[i] + m1 * s1[i] + m2 * s2[i])
        .collect()
}

fn uv(xyz: Xyz) -> (f64, f64) {
    xyz.uv_1960()
}

/// XYZ of each TCS under `illum` (power per bin), scaled so the illuminant has Y = 100.
fn tcs_xyz(c: &Colorimetry, tcs: &[Vec<f64>], illum: &[f64]) -> Vec<Xyz> {
    let k = 100.0 / c.xyz(illum).y;
    tcs.iter()
        .map(|rho| {
            let p: Vec<f64> = illum.iter().zip(rho).map(|(s, r)| s * r).collect();
            let x = c.xyz(&p);
            Xyz {
                x: x.x * k,
                y: x.y * k,
                z: x.z * k,
            }
        })
        .collect()
}

/// CIE 13.3 Ra and R1–R14 of a source given as power per bin on `grid`.
/// Errors if the source has no power or its CCT is outside Robertson's range
/// (the index is then undefined).
pub fn color_rendering_index(
    grid: &WavelengthGrid,
    power_per_bin: &[f64],
) -> Result<Cri, SpectraError> {
    if power_per_bin.len() != grid.len() {
        return Err(SpectraError::Color(format!(
            "CRI: {} power values for a grid of {} bins",
            power_per_bin.len(),
            grid.len()
        )));
    }
    let c = Colorimetry::new(grid);
    let white_t = c.xyz(power_per_bin);
    if white_t.y.is_nan() || white_t.y <= 0.0 {
        return Err(SpectraError::Color(
            "CRI of a source with no luminous power".into(),
        ));
    }
    let (up, vp) = white_t.uv_prime();
    let cct = cct_robertson(up, vp)?;
    let widths = grid.bin_widths_nm();
    let ref_density = if cct < 5000.0 {
        Blackbody { temperature_k: cct }.bin_averages(grid)
    } else {
        daylight_bin_averages(grid, cct)
    };
    let reference: Vec<f64> = ref_density
        .iter()
        .zip(&widths)
        .map(|(d, w)| d * w)
        .collect();
    let tcs: Vec<Vec<f64>> = data::tcs_13_3()
        .iter()
        .map(|t| t.bin_averages(grid))
        .collect();

    let (u_t, v_t) = uv(white_t);
    let (u_r, v_r) = uv(c.xyz(&reference));
    let cf = |u: f64, v: f64| (4.0 - u - 10.0 * v) / v;
    let df = |u: f64, v: f64| (1.708 * v + 0.404 - 1.481 * u) / v;
    let (c_t, d_t, c_r, d_r) = (cf(u_t, v_t), df(u_t, v_t), cf(u_r, v_r), df(u_r, v_r));

    let uvw = |xyz: Xyz, adapt: bool| -> [f64; 3] {
        let (mut u, mut v) = uv(xyz);
        if adapt {
            let (ci, di) = (cf(u, v), df(u, v));
            let den = 16.518 + 1.481 * (c_r / c_t) * ci - (d_r / d_t) * di;
            u = (10.872 + 0.404 * (c_r / c_t) * ci - 4.0 * (d_r / d_t) * di) / den;
            v = 5.52 / den;
        }
        let w = 25.0 * xyz.y.cbrt() - 17.0;
        [13.0 * w * (u - u_r), 13.0 * w * (v - v_r), w]
    };
    let test = tcs_xyz(&c, &tcs, power_per_bin);
    let refr = tcs_xyz(&c, &tcs, &reference);
    let mut r = [0.0; 14];
    for j in 0..14 {
        let a = uvw(test[j], true);
        let b = uvw(refr[j], false);
        let de = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        r[j] = 100.0 - 4.6 * de;
    }
    let ra = r[..8].iter().sum::<f64>() / 8.0;
    Ok(Cri {
        ra,
        r,
        reference_cct_k: cct,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::density_to_per_bin;

    #[test]
    fn references_render_perfectly() {
        // A blackbody below 5000 K and D65 (CCT ≈ 6504 K) are their own references: Ra = 100.
        let g = WavelengthGrid::uniform(360.0, 780.0, 1.0).unwrap();
        let bb = density_to_per_bin(
            &g,
            &Blackbody {
                temperature_k: 3000.0,
            }
            .bin_averages(&g),
        );
        let cri = color_rendering_index(&g, &bb).unwrap();
        assert!((cri.ra - 100.0).abs() < 0.05, "{cri:?}");
        assert!(cri.r.iter().all(|r| (r - 100.0).abs() < 0.1), "{cri:?}");
        let d = density_to_per_bin(&g, &daylight_bin_averages(&g, 6500.0));
        let cri = color_rendering_index(&g, &d).unwrap();
        assert!(cri.r.iter().all(|r| (r - 100.0).abs() < 0.1), "{cri:?}");
    }

    #[test]
    fn daylight_chromaticity_matches_cie() {
        // CIE 15:2004: D65 (T = 6504 K) has x_D = 0.3127, y_D = 0.3291
        let (x, y) = daylight_xy(6504.0);
        assert!(
            (x - 0.3127).abs() < 1e-4 && (y - 0.3291).abs() < 1e-4,
            "{x} {y}"
        );
    }

    #[test]
    fn a_narrow_blue_line_is_out_of_domain() {
        let g = WavelengthGrid::uniform(380.0, 780.0, 5.0).unwrap();
        let mut p = vec![0.0; g.len()];
        p[14] = 1.0;
        assert!(color_rendering_index(&g, &p).is_err());
        assert!(color_rendering_index(&g, &vec![0.0; g.len()]).is_err());
    }
}
