//! CIE colorimetry on a wavelength grid: tristimulus values, chromaticity,
//! CCT and Duv, the CIE 13.3 colour rendering index, luminous efficacy,
//! linear sRGB and the paper's deviation from white d.
//!
//! The colour-matching functions (CIE 1931 2°, 360–830 nm at 1 nm, embedded
//! from `data/cie/`) are integrated over the bins of the grid exactly like
//! any other spectrum (piecewise-linear, zero outside 360–830 nm), so a
//! spectrum given as **power per bin** P_i has X = Σ_i P_i x̄_i with x̄_i the
//! bin average of x̄ — the discrete form of X = ∫ φ(λ) x̄(λ) dλ.
//!
//! CCT and the Planckian locus are always computed over the full 360–830 nm
//! CMF range, whatever the spectrum's grid: the locus is a property of the
//! observer, not of the spectrum (a 380–780 nm locus moves CCT by up to ~6 K).

pub mod ansi;
pub mod cct;
pub mod cri;
pub mod data;
pub mod tm30;

pub use ansi::{
    ansi_c78377_bin, ansi_c78377_quadrangle_named, ansi_c78377_quadrangles, ansi_c78377_steps,
    AnsiQuadrangle,
};
pub use cct::{cct_duv_ohno, cct_robertson, duv_planck, planck_uv_prime, uv_prime_of_cct_duv};
pub use cri::{color_rendering_index, Cri};
pub use tm30::{tm30, Tm30};

use crate::WavelengthGrid;

/// Maximum luminous efficacy of photopic vision K_m (lm/W) (CIE 15:2004:
/// 683 lm/W at 540 × 10¹² Hz, i.e. 683.002 lm/W at the peak of V(λ), 555 nm).
pub const KM_LM_PER_W: f64 = 683.002;

/// The CIE 1931 2° colour-matching functions integrated over the bins of one grid.
#[derive(Debug, Clone)]
pub struct Colorimetry {
    grid: WavelengthGrid,
    x_bar: Vec<f64>,
    y_bar: Vec<f64>,
    z_bar: Vec<f64>,
}

impl Colorimetry {
    /// Bin averages of x̄, ȳ, z̄ on `grid` (zero outside 360–830 nm).
    pub fn new(grid: &WavelengthGrid) -> Self {
        let c = data::cmf_1931();
        Self {
            grid: grid.clone(),
            x_bar: c.x_bar.bin_averages(grid),
            y_bar: c.y_bar.bin_averages(grid),
            z_bar: c.z_bar.bin_averages(grid),
        }
    }

    /// The grid the CMFs were averaged on.
    pub fn grid(&self) -> &WavelengthGrid {
        &self.grid
    }

    /// x̄ averaged over each bin.
    pub fn x_bar(&self) -> &[f64] {
        &self.x_bar
    }

    /// ȳ = V(λ) averaged over each bin.
    pub fn y_bar(&self) -> &[f64] {
        &self.y_bar
    }

    /// z̄ averaged over each bin.
    pub fn z_bar(&self) -> &[f64] {
        &self.z_bar
    }

    /// XYZ of a spectral power distribution given as power per bin (any unit):
    /// X = Σ_i P_i · x̄_i where x̄_i is x̄ averaged over bin i. Unnormalised;
    /// Y·683 = lumens if P is in W.
    ///
    /// # Panics
    /// If `power_per_bin` does not have one value per bin of the grid (a
    /// programming error, not bad input).
    pub fn xyz(&self, power_per_bin: &[f64]) -> Xyz {
        assert_eq!(
            power_per_bin.len(),
            self.grid.len(),
            "power_per_bin must have one value per grid bin"
        );
        let mut s = [0.0; 3];
        for (i, &p) in power_per_bin.iter().enumerate() {
            s[0] += p * self.x_bar[i];
            s[1] += p * self.y_bar[i];
            s[2] += p * self.z_bar[i];
        }
        Xyz {
            x: s[0],
            y: s[1],
            z: s[2],
        }
    }
}

/// CIE 1931 tristimulus values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Xyz {
    /// X = Σ_i P_i x̄_i, in the unit of the power per bin (unnormalised).
    pub x: f64,
    /// Y = Σ_i P_i ȳ_i, the luminance-like component: Y·683.002 = lm if P is in W.
    pub y: f64,
    /// Z = Σ_i P_i z̄_i, same unit as X.
    pub z: f64,
}

impl Xyz {
    /// (x, y) = (X, Y) / (X + Y + Z); NaN for black.
    pub fn chromaticity_xy(&self) -> (f64, f64) {
        let s = self.x + self.y + self.z;
        (self.x / s, self.y / s)
    }

    /// CIE 1976 UCS (u′, v′) = (4X, 9Y) / (X + 15Y + 3Z); NaN for black.
    pub fn uv_prime(&self) -> (f64, f64) {
        let d = self.x + 15.0 * self.y + 3.0 * self.z;
        (4.0 * self.x / d, 9.0 * self.y / d)
    }

    /// CIE 1960 UCS (u, v) = (u′, 2v′/3).
    pub fn uv_1960(&self) -> (f64, f64) {
        let (u, v) = self.uv_prime();
        (u, v * 2.0 / 3.0)
    }

    /// The same colour scaled so that Y = `y` (e.g. 100 or 1).
    pub fn scaled_to_y(&self, y: f64) -> Xyz {
        let k = y / self.y;
        Xyz {
            x: self.x * k,
            y: self.y * k,
            z: self.z * k,
        }
    }
}

/// Linear sRGB from XYZ (IEC 61966-2-1:1999 matrix, D65 white, no chromatic
/// adaptation): XYZ with Y = 1 for the white gives R = G = B ≈ 1 for D65.
pub fn linear_srgb_from_xyz(xyz: Xyz) -> [f64; 3] {
    let (x, y, z) = (xyz.x, xyz.y, xyz.z);
    [
        3.2406 * x - 1.5372 * y - 0.4986 * z,
        -0.9689 * x + 1.8758 * y + 0.0415 * z,
        0.0557 * x - 0.2040 * y + 1.0570 * z,
    ]
}

/// The sRGB transfer curve (IEC 61966-2-1), for PNGs: input clamped to [0, 1],
/// 12.92·c below 0.0031308, else 1.055·c^(1/2.4) − 0.055.
pub fn srgb_encode(linear: f64) -> f64 {
    let c = if linear.is_nan() {
        0.0
    } else {
        linear.clamp(0.0, 1.0)
    };
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// Deviation from white (physics §3 finding 4): d = √(Σ_c (c − W)²) / W with
/// W = (R + G + B)/3 of linear sRGB values. Scale-free; NaN if W ≤ 0.
pub fn deviation_from_white(rgb: [f64; 3]) -> f64 {
    let w = (rgb[0] + rgb[1] + rgb[2]) / 3.0;
    if w.is_nan() || w <= 0.0 {
        return f64::NAN;
    }
    rgb.iter().map(|c| (c - w) * (c - w)).sum::<f64>().sqrt() / w
}

/// Luminous efficacy of radiation (lm/W): K_m Σ P_i V_i / Σ P_i.
pub fn luminous_efficacy_lm_per_w(c: &Colorimetry, power_per_bin: &[f64]) -> f64 {
    let total: f64 = power_per_bin.iter().sum();
    KM_LM_PER_W * c.xyz(power_per_bin).y / total
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::density_to_per_bin;

    fn d65_on(grid: &WavelengthGrid) -> Vec<f64> {
        density_to_per_bin(grid, &data::illuminant_d65().bin_averages(grid))
    }

    #[test]
    fn d65_and_a_have_their_published_white_points() {
        // CIE 15:2004 Table T.3: D65 x = 0.31272, y = 0.32903; A x = 0.44757, y = 0.40745
        let g = WavelengthGrid::uniform(300.0, 830.0, 1.0).unwrap();
        let c = Colorimetry::new(&g);
        let (x, y) = c.xyz(&d65_on(&g)).chromaticity_xy();
        assert!(
            (x - 0.31272).abs() < 5e-5 && (y - 0.32903).abs() < 5e-5,
            "{x} {y}"
        );
        let a = density_to_per_bin(&g, &data::illuminant_a().bin_averages(&g));
        let (x, y) = c.xyz(&a).chromaticity_xy();
        assert!(
            (x - 0.44757).abs() < 5e-5 && (y - 0.40745).abs() < 5e-5,
            "{x} {y}"
        );
        // D65 in linear sRGB is white: R = G = B to the 4-digit matrix's precision
        let rgb = linear_srgb_from_xyz(c.xyz(&d65_on(&g)).scaled_to_y(1.0));
        for v in rgb {
            assert!((v - 1.0).abs() < 2e-3, "{rgb:?}");
        }
        assert!(deviation_from_white(rgb) < 2e-3);
    }

    #[test]
    fn xyz_is_grid_independent_for_a_smooth_spectrum() {
        let fine = WavelengthGrid::uniform(380.0, 780.0, 1.0).unwrap();
        let coarse = WavelengthGrid::uniform(380.0, 780.0, 5.0).unwrap();
        let a = Colorimetry::new(&fine)
            .xyz(&d65_on(&fine))
            .chromaticity_xy();
        let b = Colorimetry::new(&coarse)
            .xyz(&d65_on(&coarse))
            .chromaticity_xy();
        assert!(
            (a.0 - b.0).abs() < 3e-4 && (a.1 - b.1).abs() < 3e-4,
            "{a:?} {b:?}"
        );
    }

    #[test]
    fn srgb_curve_and_deviation() {
        assert_eq!(srgb_encode(0.0), 0.0);
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-12);
        assert!((srgb_encode(0.0031308) - 0.04045).abs() < 1e-5);
        assert!((srgb_encode(0.5) - 0.735_356_983).abs() < 1e-8);
        assert_eq!(deviation_from_white([2.0, 2.0, 2.0]), 0.0);
        // (1, 0, 0): W = 1/3, √((2/3)² + 2(1/3)²)/(1/3) = √6
        assert!((deviation_from_white([1.0, 0.0, 0.0]) - 6f64.sqrt()).abs() < 1e-12);
        assert!(deviation_from_white([0.0, 0.0, 0.0]).is_nan());
    }

    #[test]
    fn efficacy_of_a_555_nm_line_is_km() {
        let g = WavelengthGrid::uniform(360.0, 830.0, 1.0).unwrap();
        let c = Colorimetry::new(&g);
        let mut p = vec![0.0; g.len()];
        p[195] = 1.0; // 555 nm bin: ȳ averaged over 554.5–555.5 ≈ 1 − tiny curvature
        let ler = luminous_efficacy_lm_per_w(&c, &p);
        assert!((ler / KM_LM_PER_W - 1.0).abs() < 1e-4, "{ler}");
    }
}
