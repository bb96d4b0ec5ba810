//! Private adapter onto the colorimetry of `spectra::color` (owned by the
//! spectra crate). Everything colour-related in this crate goes through these
//! few names, so this is the one place that knows where they come from.
//!
//! TEMPORARY: until `spectra::color` lands, the bodies below use a crude
//! stand-in (the Wyman–Sloan–Shirley 2013 multi-lobe fit of the CIE 1931
//! CMFs, McCamy's CCT) only so that the pipeline can be exercised; they are
//! replaced by plain re-exports of `spectra::color` — not a second
//! colorimetry.

use spectra::WavelengthGrid;

/// Maximum luminous efficacy K_m, lm/W.
pub const KM_LM_PER_W: f64 = 683.002;

/// CIE XYZ tristimulus values (unnormalised).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Xyz {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Xyz {
    pub fn chromaticity_xy(&self) -> (f64, f64) {
        let s = self.x + self.y + self.z;
        (self.x / s, self.y / s)
    }
    pub fn uv_prime(&self) -> (f64, f64) {
        let den = self.x + 15.0 * self.y + 3.0 * self.z;
        (4.0 * self.x / den, 9.0 * self.y / den)
    }
}

/// The CMFs integrated over the bins of one grid.
pub struct Colorimetry {
    cmf: Vec<[f64; 3]>,
}

fn lobe(l: f64, mu: f64, s1: f64, s2: f64) -> f64 {
    let s = if l < mu { s1 } else { s2 };
    (-0.5 * ((l - mu) / s).powi(2)).exp()
}

fn cmf_fit(l: f64) -> [f64; 3] {
    [
        1.056 * lobe(l, 599.8, 37.9, 31.0) + 0.362 * lobe(l, 442.0, 16.0, 26.7) - 0.065 * lobe(l, 501.1, 20.4, 26.2),
        0.821 * lobe(l, 568.8, 46.9, 40.5) + 0.286 * lobe(l, 530.9, 16.3, 31.1),
        1.217 * lobe(l, 437.0, 11.8, 36.0) + 0.681 * lobe(l, 459.0, 26.0, 13.8),
    ]
}

impl Colorimetry {
    pub fn new(grid: &WavelengthGrid) -> Self {
        let e = grid.edges_nm();
        let cmf = e
            .windows(2)
            .map(|w| {
                let n = 20;
                let mut acc = [0.0; 3];
                for j in 0..n {
                    let l = w[0] + (j as f64 + 0.5) / n as f64 * (w[1] - w[0]);
                    let c = cmf_fit(l);
                    for i in 0..3 {
                        acc[i] += c[i] / n as f64;
                    }
                }
                acc
            })
            .collect();
        Self { cmf }
    }
    pub fn xyz(&self, power_per_bin: &[f64]) -> Xyz {
        let mut a = [0.0; 3];
        for (p, c) in power_per_bin.iter().zip(&self.cmf) {
            for i in 0..3 {
                a[i] += p * c[i];
            }
        }
        Xyz { x: a[0], y: a[1], z: a[2] }
    }
}

pub fn linear_srgb_from_xyz(c: Xyz) -> [f64; 3] {
    [
        3.2404542 * c.x - 1.5371385 * c.y - 0.4985314 * c.z,
        -0.9692660 * c.x + 1.8760108 * c.y + 0.0415560 * c.z,
        0.0556434 * c.x - 0.2040259 * c.y + 1.0572252 * c.z,
    ]
}

pub fn srgb_encode(v: f64) -> f64 {
    if v <= 0.0031308 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

pub fn deviation_from_white(rgb: [f64; 3]) -> f64 {
    let w = (rgb[0] + rgb[1] + rgb[2]) / 3.0;
    ((rgb[0] - w).powi(2) + (rgb[1] - w).powi(2) + (rgb[2] - w).powi(2)).sqrt() / w
}

pub fn planck_uv_prime(cct_k: f64) -> (f64, f64) {
    let grid = WavelengthGrid::uniform(360.0, 830.0, 1.0).expect("static grid");
    let c = Colorimetry::new(&grid);
    let p: Vec<f64> = grid
        .centers_nm()
        .iter()
        .map(|&l| {
            let m = l * 1e-9;
            1.0 / (m.powi(5) * ((1.438776877e-2 / (m * cct_k)).exp() - 1.0))
        })
        .collect();
    c.xyz(&p).uv_prime()
}

pub fn cct_duv_ohno(u_prime: f64, v_prime: f64) -> Result<(f64, f64), String> {
    let (u, v) = (u_prime, v_prime * 2.0 / 3.0);
    let x = 3.0 * u / (2.0 * u - 8.0 * v + 4.0);
    let y = 2.0 * v / (2.0 * u - 8.0 * v + 4.0);
    let n = (x - 0.3320) / (0.1858 - y);
    let t = 449.0 * n.powi(3) + 3525.0 * n.powi(2) + 6823.3 * n + 5520.33;
    if !(t.is_finite() && (1000.0..=1e5).contains(&t)) {
        return Err(format!("u'v' = ({u_prime:.4}, {v_prime:.4}) is too far from the Planckian locus for a CCT"));
    }
    let (pu, pv) = planck_uv_prime(t);
    let duv = ((u - pu).powi(2) + (v - pv * 2.0 / 3.0).powi(2)).sqrt() * if v > pv * 2.0 / 3.0 { 1.0 } else { -1.0 };
    Ok((t, duv))
}

/// Photon energy E = hc/λ in J.
pub use spectra::photon_energy_j;
