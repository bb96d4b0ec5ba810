//! ANSI/IES TM-30-18 colour fidelity Rf (= CIE 224:2017 R_f) and gamut Rg.
//!
//! Method (CIE 224:2017; ANSI/IES TM-30-18; the same steps as colour-science's
//! `colour_fidelity_index_CIE2017` / `colour_fidelity_index_ANSIIESTM3018`):
//! 1. CCT of the test source by Ohno (2013) over 380–780 nm (CIE 1931 2°).
//! 2. Reference: Planck below 4000 K, CIE daylight above 5000 K, and in
//!    between the mixture (1 − m)·P/Y_P + m·D/Y_D with m = (T − 4000)/1000,
//!    both normalised to Y = 1 (2° observer) — at the test CCT, not fixed
//!    4000/5000 K spectra.
//! 3. The 99 CES under test and reference with the CIE 1964 10° observer
//!    (white Y = 100), CIECAM02 (CIE 159:2004) with L_A = 100 cd/m², Y_b = 20,
//!    average surround (F = 1, c = 0.69, N_c = 1), illuminant discounted
//!    (D = 1), then CAM02-UCS (Luo, Cui & Li 2006): J′ = 1.7J/(1 + 0.007J),
//!    M′ = ln(1 + 0.0228M)/0.0228, (a′, b′) = M′(cos h, sin h).
//! 4. ΔE_i = |J′a′b′_test − J′a′b′_ref|; R = 10 ln(exp((100 − 6.73 ΔE)/10) + 1);
//!    Rf from the mean ΔE of the 99 samples.
//! 5. Rg: the samples are put in 16 hue bins of 22.5° by their reference hue;
//!    Rg = 100 × area(test bin-mean a′b′ polygon) / area(reference polygon).
//!
//! Everything is computed on the caller's grid, with CMFs, CES and the
//! reference bin-averaged on it and the test spectrum windowed to 380–780 nm.

use super::{cct_duv_ohno, cri::daylight_bin_averages, data, Xyz};
use crate::analytic::Blackbody;
use crate::{SpectraError, Tabulated, WavelengthGrid};

/// TM-30-18 results.
#[derive(Debug, Clone, PartialEq)]
pub struct Tm30 {
    /// Fidelity index Rf (0–100).
    pub rf: f64,
    /// Gamut index Rg (100 = reference gamut).
    pub rg: f64,
    /// CCT (K) of the test source that chose the reference.
    pub cct_k: f64,
    /// Duv of the test source.
    pub duv: f64,
    /// Fidelity by hue bin, Rf,h1 … Rf,h16.
    pub rf_hue: [f64; 16],
    /// Local chroma shift by hue bin, Rcs,h1 … Rcs,h16 (percent).
    pub rcs_hue: [f64; 16],
}

const M_CAT02: [[f64; 3]; 3] = [
    [0.7328, 0.4296, -0.1624],
    [-0.7036, 1.6975, 0.0061],
    [0.0030, 0.0136, 0.9834],
];
const M_HPE: [[f64; 3]; 3] = [
    [0.38971, 0.68898, -0.07868],
    [-0.22981, 1.18340, 0.04641],
    [0.0, 0.0, 1.0],
];

fn mat_vec(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

fn mat_inv(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            let (a, b) = ((j + 1) % 3, (j + 2) % 3);
            let (c, d) = ((i + 1) % 3, (i + 2) % 3);
            *x = (m[a][c] * m[b][d] - m[a][d] * m[b][c]) / det;
        }
    }
    r
}

fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

/// CIECAM02 (CIE 159:2004) for one adapting white, illuminant discounted, average surround.
struct Ciecam02 {
    rgb_w: [f64; 3],
    y_w: f64,
    f_l: f64,
    n: f64,
    n_bb: f64,
    z: f64,
    a_w: f64,
    m_hpe_cat_inv: [[f64; 3]; 3],
}

const SURROUND_C: f64 = 0.69;
const SURROUND_NC: f64 = 1.0;

fn post_adaptation(x: f64, f_l: f64) -> f64 {
    let p = (f_l * x.abs() / 100.0).powf(0.42);
    x.signum() * 400.0 * p / (27.13 + p) + 0.1
}

impl Ciecam02 {
    fn new(white: Xyz, l_a: f64, y_b: f64) -> Self {
        let rgb_w = mat_vec(&M_CAT02, [white.x, white.y, white.z]);
        let k = 1.0 / (5.0 * l_a + 1.0);
        let k4 = k.powi(4);
        let f_l = 0.2 * k4 * (5.0 * l_a) + 0.1 * (1.0 - k4).powi(2) * (5.0 * l_a).cbrt();
        let n = y_b / white.y;
        let n_bb = 0.725 * (1.0 / n).powf(0.2);
        let z = 1.48 + n.sqrt();
        let m_hpe_cat_inv = mat_mul(&M_HPE, &mat_inv(&M_CAT02));
        let mut s = Self {
            rgb_w,
            y_w: white.y,
            f_l,
            n,
            n_bb,
            z,
            a_w: 0.0,
            m_hpe_cat_inv,
        };
        let rgb_a_w = s.adapted(rgb_w);
        s.a_w = (2.0 * rgb_a_w[0] + rgb_a_w[1] + rgb_a_w[2] / 20.0 - 0.305) * n_bb;
        s
    }

    /// Cone responses after chromatic adaptation (D = 1) and compression.
    fn adapted(&self, rgb: [f64; 3]) -> [f64; 3] {
        let rgb_c: [f64; 3] = std::array::from_fn(|i| self.y_w / self.rgb_w[i] * rgb[i]);
        let p = mat_vec(&self.m_hpe_cat_inv, rgb_c);
        p.map(|x| post_adaptation(x, self.f_l))
    }

    /// CAM02-UCS (J′, a′, b′) and the CIECAM02 hue h (degrees) of `xyz`.
    fn jab_ucs(&self, xyz: Xyz) -> ([f64; 3], f64) {
        let rgb = mat_vec(&M_CAT02, [xyz.x, xyz.y, xyz.z]);
        let [ra, ga, ba] = self.adapted(rgb);
        let a = ra - 12.0 * ga / 11.0 + ba / 11.0;
        let b = (ra + ga - 2.0 * ba) / 9.0;
        let h = b.atan2(a).to_degrees().rem_euclid(360.0);
        let e_t = 0.25 * ((h.to_radians() + 2.0).cos() + 3.8);
        let big_a = (2.0 * ra + ga + ba / 20.0 - 0.305) * self.n_bb;
        let j = 100.0 * (big_a / self.a_w).max(0.0).powf(SURROUND_C * self.z);
        let t = (50000.0 / 13.0 * SURROUND_NC * self.n_bb * e_t * a.hypot(b))
            / (ra + ga + 21.0 / 20.0 * ba);
        let c =
            t.max(0.0).powf(0.9) * (j / 100.0).sqrt() * (1.64 - 0.29f64.powf(self.n)).powf(0.73);
        let m = c * self.f_l.powf(0.25);
        let jp = 1.7 * j / (1.0 + 0.007 * j);
        let mp = (1.0 + 0.0228 * m).ln() / 0.0228;
        let hr = h.to_radians();
        ([jp, mp * hr.cos(), mp * hr.sin()], h)
    }
}

fn delta_e_to_r(de: f64) -> f64 {
    10.0 * ((100.0 - 6.73 * de) / 10.0).exp().ln_1p()
}

fn dot3(cmf: &[Vec<f64>; 3], p: &[f64]) -> Xyz {
    let s = |k: usize| cmf[k].iter().zip(p).map(|(c, p)| c * p).sum::<f64>();
    Xyz {
        x: s(0),
        y: s(1),
        z: s(2),
    }
}

fn polygon_area(pts: &[[f64; 2]]) -> f64 {
    let n = pts.len();
    (0..n)
        .map(|i| pts[i][0] * pts[(i + 1) % n][1] - pts[i][1] * pts[(i + 1) % n][0])
        .sum::<f64>()
        / 2.0
}

/// TM-30-18 Rf, Rg (and per-hue-bin Rf and Rcs) of a source given as power
/// per bin on `grid`. Errors if the source's CCT is undefined, or a hue bin
/// of the reference is empty (cannot happen for the 99 CES and a white source).
pub fn tm30(grid: &WavelengthGrid, power_per_bin: &[f64]) -> Result<Tm30, SpectraError> {
    if power_per_bin.len() != grid.len() {
        return Err(SpectraError::Color(format!(
            "TM-30: {} power values for a grid of {} bins",
            power_per_bin.len(),
            grid.len()
        )));
    }
    // 380–780 nm window (CIE 224 trims the test spectrum to it).
    let window = Tabulated::new(vec![380.0, 780.0], vec![1.0, 1.0])
        .expect("window")
        .bin_averages(grid);
    let test: Vec<f64> = power_per_bin
        .iter()
        .zip(&window)
        .map(|(p, w)| p * w)
        .collect();
    let c2 = data::cmf_1931();
    let cmf2 = [
        c2.x_bar.bin_averages(grid),
        c2.y_bar.bin_averages(grid),
        c2.z_bar.bin_averages(grid),
    ];
    let white2 = dot3(&cmf2, &test);
    if white2.y.is_nan() || white2.y <= 0.0 {
        return Err(SpectraError::Color(
            "TM-30 of a source with no luminous power in 380–780 nm".into(),
        ));
    }
    let (up, vp) = white2.uv_prime();
    let (cct, duv) = cct_duv_ohno(up, vp)?;
    let widths = grid.bin_widths_nm();
    let per_bin = |d: Vec<f64>| -> Vec<f64> {
        d.iter()
            .zip(&widths)
            .zip(&window)
            .map(|((d, w), m)| d * w * m)
            .collect()
    };
    let planck = || per_bin(Blackbody { temperature_k: cct }.bin_averages(grid));
    let daylight = || per_bin(daylight_bin_averages(grid, cct));
    let reference: Vec<f64> = if cct < 4000.0 {
        planck()
    } else if cct > 5000.0 {
        daylight()
    } else {
        let (p, d) = (planck(), daylight());
        let (yp, yd) = (dot3(&cmf2, &p).y, dot3(&cmf2, &d).y);
        let m = (cct - 4000.0) / 1000.0;
        p.iter()
            .zip(&d)
            .map(|(p, d)| (1.0 - m) * p / yp + m * d / yd)
            .collect()
    };

    let c10 = data::cmf_1964();
    let cmf10 = [
        c10[0].bin_averages(grid),
        c10[1].bin_averages(grid),
        c10[2].bin_averages(grid),
    ];
    let ces: Vec<Vec<f64>> = data::ces99().iter().map(|t| t.bin_averages(grid)).collect();
    let appearance = |illum: &[f64]| -> Vec<([f64; 3], f64)> {
        let w = dot3(&cmf10, illum);
        let k = 100.0 / w.y;
        let white = Xyz {
            x: w.x * k,
            y: 100.0,
            z: w.z * k,
        };
        let cam = Ciecam02::new(white, 100.0, 20.0);
        ces.iter()
            .map(|rho| {
                let p: Vec<f64> = illum.iter().zip(rho).map(|(s, r)| s * r * k).collect();
                cam.jab_ucs(dot3(&cmf10, &p))
            })
            .collect()
    };
    let t = appearance(&test);
    let r = appearance(&reference);
    let de: Vec<f64> = t
        .iter()
        .zip(&r)
        .map(|((a, _), (b, _))| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        })
        .collect();
    let rf = delta_e_to_r(de.iter().sum::<f64>() / de.len() as f64);

    let mut sum_t = [[0.0; 2]; 16];
    let mut sum_r = [[0.0; 2]; 16];
    let mut sum_de = [0.0; 16];
    let mut count = [0usize; 16];
    for i in 0..t.len() {
        let bin = ((r[i].1 / 22.5).floor() as usize).min(15);
        count[bin] += 1;
        sum_de[bin] += de[i];
        for k in 0..2 {
            sum_t[bin][k] += t[i].0[k + 1];
            sum_r[bin][k] += r[i].0[k + 1];
        }
    }
    if let Some(b) = count.iter().position(|&c| c == 0) {
        return Err(SpectraError::Color(format!(
            "TM-30: hue bin {} of the reference has no sample",
            b + 1
        )));
    }
    let avg = |s: &[[f64; 2]; 16]| -> Vec<[f64; 2]> {
        (0..16)
            .map(|b| [s[b][0] / count[b] as f64, s[b][1] / count[b] as f64])
            .collect()
    };
    let (at, ar) = (avg(&sum_t), avg(&sum_r));
    let rg = 100.0 * polygon_area(&at) / polygon_area(&ar);
    let rf_hue = std::array::from_fn(|b| delta_e_to_r(sum_de[b] / count[b] as f64));
    let rcs_hue = std::array::from_fn(|b| {
        let ang = (22.5 * b as f64 + 11.25).to_radians();
        let (da, db) = (at[b][0] - ar[b][0], at[b][1] - ar[b][1]);
        100.0 * (da * ang.cos() + db * ang.sin()) / ar[b][0].hypot(ar[b][1])
    });
    Ok(Tm30 {
        rf,
        rg,
        cct_k: cct,
        duv,
        rf_hue,
        rcs_hue,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::density_to_per_bin;

    #[test]
    fn matrix_inverse_is_an_inverse() {
        let i = mat_mul(&M_CAT02, &mat_inv(&M_CAT02));
        for (r, row) in i.iter().enumerate() {
            for (c, &x) in row.iter().enumerate() {
                assert!((x - if r == c { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn ciecam02_matches_the_cie_159_worked_example() {
        // CIE 159:2004 / Fairchild "Color Appearance Models" worked example:
        // XYZ = (19.31, 23.93, 10.14), white (98.88, 90, 32.03), L_A = 200, Y_b = 18,
        // average surround → J = 48.0314, h = 191.0452, M = 38.7789 (with D from F=1; here D = 1)
        // We check the achromatic part which D affects little: J within 1.
        let cam = Ciecam02::new(
            Xyz {
                x: 98.88,
                y: 90.0,
                z: 32.03,
            },
            200.0,
            18.0,
        );
        let (jab, h) = cam.jab_ucs(Xyz {
            x: 19.31,
            y: 23.93,
            z: 10.14,
        });
        let j = jab[0] / (1.7 - 0.007 * jab[0]); // invert J′
        assert!((j - 48.03).abs() < 1.0, "J = {j}");
        assert!((h - 191.05).abs() < 3.0, "h = {h}");
    }

    #[test]
    fn references_have_rf_100_and_rg_100() {
        let g = WavelengthGrid::uniform(380.0, 780.0, 1.0).unwrap();
        // below 4000 K a blackbody is its own reference
        let p = density_to_per_bin(
            &g,
            &Blackbody {
                temperature_k: 3000.0,
            }
            .bin_averages(&g),
        );
        let r = tm30(&g, &p).unwrap();
        assert!(
            (r.rf - 100.0).abs() < 0.01 && (r.rg - 100.0).abs() < 0.01,
            "{r:?}"
        );
        // at 4500 K the reference is a 50 % Planck/daylight mixture: a blackbody
        // is then close to, but not exactly, its reference
        let p = density_to_per_bin(
            &g,
            &Blackbody {
                temperature_k: 4500.0,
            }
            .bin_averages(&g),
        );
        let r = tm30(&g, &p).unwrap();
        assert!(r.rf > 95.0 && r.rf < 100.0, "{r:?}");
        // CIE daylight above 5000 K is its own reference
        let d = density_to_per_bin(&g, &daylight_bin_averages(&g, 6500.0));
        let r = tm30(&g, &d).unwrap();
        assert!(
            (r.rf - 100.0).abs() < 0.05 && (r.rg - 100.0).abs() < 0.05,
            "{r:?}"
        );
    }
}
