//! The top-face image: per-pixel spectral radiance, XYZ and linear sRGB, and
//! the shape of the bright spot (physics §3, finding 2: square at low
//! concentration, round at high).
//!
//! # Units
//! A pixel's spectral value is the **hemispherically averaged spectral
//! radiance** L_k = Φ_k / (A_pix · π · Δλ_k) in W·m⁻²·sr⁻¹·nm⁻¹ (per nm, not
//! per band): Φ_k is the radiant power in bin k leaving the pixel's area
//! A_pix \[m²\] into the whole hemisphere at the source power of the tally
//! header, Δλ_k the bin width. (For a Lambertian emitter this is its
//! radiance; in general, exitance / π.) X, Y, Z = K_m Σ_k L_k Δλ_k x̄_k …, so
//! Y is the luminance in cd/m²; R, G, B are linear sRGB of that XYZ
//! (IEC 61966-2-1, D65 white, no adaptation). Row 0 of the arrays is y = −h
//! (tally order); writers flip it so +y points up in pictures.

use serde::Serialize;

/// Top-face images on a pixels × pixels grid over [−hx, hx] × [−hy, hy] mm.
#[derive(Debug, Clone)]
pub struct TopImage {
    /// Pixels along each side (the image is square in pixels).
    pub pixels: usize,
    /// Half extents [hx, hy] of the imaged area, mm.
    pub half_extent_mm: [f64; 2],
    /// Bin centres, nm.
    pub wavelengths_nm: Vec<f64>,
    /// `spectral[(iy·pixels + ix)·n + k]`, W·m⁻²·sr⁻¹·nm⁻¹.
    pub spectral: Vec<f32>,
    /// Per pixel [X, Y, Z] (Y = luminance, cd/m²).
    pub xyz: Vec<[f64; 3]>,
    /// Per pixel linear sRGB [R, G, B] of `xyz`.
    pub rgb: Vec<[f64; 3]>,
}

impl TopImage {
    /// Pixel centre in mm.
    pub fn pixel_center_mm(&self, ix: usize, iy: usize) -> (f64, f64) {
        let [hx, hy] = self.half_extent_mm;
        let p = self.pixels as f64;
        (
            -hx + (ix as f64 + 0.5) * 2.0 * hx / p,
            -hy + (iy as f64 + 0.5) * 2.0 * hy / p,
        )
    }

    /// Pixel area in mm².
    pub fn pixel_area_mm2(&self) -> f64 {
        let p = self.pixels as f64;
        4.0 * self.half_extent_mm[0] * self.half_extent_mm[1] / (p * p)
    }

    /// Luminance (Y) per pixel.
    pub fn luminance(&self) -> Vec<f64> {
        self.xyz.iter().map(|c| c[1]).collect()
    }
}

/// Shape measures of the bright spot on the top face (finding 2).
///
/// For a distribution I(x, y) around its centroid and a direction φ, let
/// u = (x − x̄) cos φ + (y − ȳ) sin φ and K(φ) = E\[u⁴\] / E\[u²\]² (the
/// kurtosis of the projection). Second moments cannot tell a square from a
/// disk (both have isotropic covariance), fourth moments can: the ratio of K
/// along the diagonals to K along the axes,
/// κ = (K(45°) + K(135°)) / (K(0°) + K(90°)),
/// is exactly 1 for any rotationally symmetric spot and 4/3 for a uniform
/// axis-aligned square (K = 9/5 along an edge normal, 12/5 along a diagonal).
/// `squareness` = (κ_half − 1) / (1/3) maps the half-maximum region's κ onto
/// 0 (round) … 1 (square).
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct SpotShape {
    /// Luminance-weighted centroid, mm.
    #[serde(
        default = "crate::metrics::nan",
        deserialize_with = "crate::metrics::nullable_f64"
    )]
    pub centroid_x_mm: f64,
    /// Luminance-weighted centroid y, mm.
    #[serde(
        default = "crate::metrics::nan",
        deserialize_with = "crate::metrics::nullable_f64"
    )]
    pub centroid_y_mm: f64,
    /// √E\[r²\] of the luminance distribution, mm.
    #[serde(
        default = "crate::metrics::nan",
        deserialize_with = "crate::metrics::nullable_f64"
    )]
    pub rms_radius_mm: f64,
    /// κ of the luminance-weighted distribution over the whole top face.
    #[serde(
        default = "crate::metrics::nan",
        deserialize_with = "crate::metrics::nullable_f64"
    )]
    pub kurtosis_ratio: f64,
    /// κ of the region brighter than half the maximum (luminance smoothed
    /// over 3 × 3 pixels first), each pixel weighted 1.
    #[serde(
        default = "crate::metrics::nan",
        deserialize_with = "crate::metrics::nullable_f64"
    )]
    pub half_max_kurtosis_ratio: f64,
    /// Area of the half-maximum region, mm².
    #[serde(
        default = "crate::metrics::nan",
        deserialize_with = "crate::metrics::nullable_f64"
    )]
    pub half_max_area_mm2: f64,
    /// (half_max_kurtosis_ratio − 1) · 3: 0 round, 1 square.
    #[serde(
        default = "crate::metrics::nan",
        deserialize_with = "crate::metrics::nullable_f64"
    )]
    pub squareness: f64,
    /// "square" when squareness > 0.5, else "round".
    pub shape: String,
    /// Peak / mean luminance over the half-maximum region (flatness).
    #[serde(
        default = "crate::metrics::nan",
        deserialize_with = "crate::metrics::nullable_f64"
    )]
    pub peak_to_mean: f64,
    /// Standard error of `centroid_x_mm` (jackknife over the spot blocks); absent
    /// when the tally has no `SPOTBLKS` section.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub centroid_x_mm_stderr: Option<f64>,
    /// Standard error of `centroid_y_mm` (jackknife over the spot blocks); absent
    /// when the tally has no `SPOTBLKS` section.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub centroid_y_mm_stderr: Option<f64>,
    /// Standard error of `rms_radius_mm` (jackknife over the spot blocks); absent
    /// when the tally has no `SPOTBLKS` section.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rms_radius_mm_stderr: Option<f64>,
    /// Standard error of `kurtosis_ratio` (jackknife over the spot blocks); absent
    /// when the tally has no `SPOTBLKS` section.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kurtosis_ratio_stderr: Option<f64>,
    /// Standard error of `half_max_kurtosis_ratio` (jackknife over the spot blocks); absent
    /// when the tally has no `SPOTBLKS` section.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub half_max_kurtosis_ratio_stderr: Option<f64>,
    /// Standard error of `half_max_area_mm2` (jackknife over the spot blocks); absent
    /// when the tally has no `SPOTBLKS` section.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub half_max_area_mm2_stderr: Option<f64>,
    /// Standard error of `squareness` (jackknife over the spot blocks); absent
    /// when the tally has no `SPOTBLKS` section.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub squareness_stderr: Option<f64>,
    /// Standard error of `peak_to_mean` (jackknife over the spot blocks); absent
    /// when the tally has no `SPOTBLKS` section.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_to_mean_stderr: Option<f64>,
}

/// κ of a weighted set of points (see [`SpotShape`]).
fn kurtosis_ratio(points: &[(f64, f64, f64)]) -> (f64, f64, f64, f64) {
    let w: f64 = points.iter().map(|p| p.2).sum();
    if !(w > 0.0) {
        return (f64::NAN, f64::NAN, f64::NAN, f64::NAN);
    }
    let cx = points.iter().map(|p| p.0 * p.2).sum::<f64>() / w;
    let cy = points.iter().map(|p| p.1 * p.2).sum::<f64>() / w;
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let dirs = [(1.0, 0.0), (0.0, 1.0), (s, s), (-s, s)];
    let mut k = [0.0; 4];
    let mut r2 = 0.0;
    for (j, (c, sn)) in dirs.iter().enumerate() {
        let (mut m2, mut m4) = (0.0, 0.0);
        for &(x, y, wi) in points {
            let u = (x - cx) * c + (y - cy) * sn;
            m2 += wi * u * u;
            m4 += wi * u.powi(4);
        }
        m2 /= w;
        m4 /= w;
        if j < 2 {
            r2 += m2;
        }
        k[j] = m4 / (m2 * m2);
    }
    ((k[2] + k[3]) / (k[0] + k[1]), cx, cy, r2.sqrt())
}

/// Measures the spot of a luminance image (row-major, `pixels` × `pixels`).
pub fn spot_shape(img: &TopImage) -> SpotShape {
    spot_shape_of_luminance(img, &img.luminance())
}

/// The numeric spot figures, in [`SpotShape::values`] order (the
/// `metrics.json` keys `spot.<name>`).
pub const SPOT_VALUES: [&str; 8] = [
    "centroid_x_mm",
    "centroid_y_mm",
    "rms_radius_mm",
    "kurtosis_ratio",
    "half_max_kurtosis_ratio",
    "half_max_area_mm2",
    "squareness",
    "peak_to_mean",
];

impl SpotShape {
    /// The figures of [`SPOT_VALUES`], in order.
    pub fn values(&self) -> [f64; 8] {
        [
            self.centroid_x_mm,
            self.centroid_y_mm,
            self.rms_radius_mm,
            self.kurtosis_ratio,
            self.half_max_kurtosis_ratio,
            self.half_max_area_mm2,
            self.squareness,
            self.peak_to_mean,
        ]
    }

    /// Sets the standard errors of the figures of [`SPOT_VALUES`], in order.
    pub fn set_stderrs(&mut self, e: [f64; 8]) {
        self.centroid_x_mm_stderr = Some(e[0]);
        self.centroid_y_mm_stderr = Some(e[1]);
        self.rms_radius_mm_stderr = Some(e[2]);
        self.kurtosis_ratio_stderr = Some(e[3]);
        self.half_max_kurtosis_ratio_stderr = Some(e[4]);
        self.half_max_area_mm2_stderr = Some(e[5]);
        self.squareness_stderr = Some(e[6]);
        self.peak_to_mean_stderr = Some(e[7]);
    }
}

/// [`spot_shape`] of the luminance `lum` (any scale: every figure is
/// scale-free) on the pixel grid of `img`.
pub fn spot_shape_of_luminance(img: &TopImage, lum: &[f64]) -> SpotShape {
    let p = img.pixels;
    let mut weighted = Vec::with_capacity(p * p);
    for iy in 0..p {
        for ix in 0..p {
            let (x, y) = img.pixel_center_mm(ix, iy);
            let l = lum[iy * p + ix].max(0.0);
            if l > 0.0 {
                weighted.push((x, y, l));
            }
        }
    }
    let (kappa, cx, cy, rms) = kurtosis_ratio(&weighted);
    // 3 × 3 box smoothing against Monte Carlo noise, then the half-max region.
    let mut smooth = vec![0.0; p * p];
    for iy in 0..p {
        for ix in 0..p {
            let (mut s, mut c) = (0.0, 0.0);
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let (jx, jy) = (ix as i64 + dx, iy as i64 + dy);
                    if jx >= 0 && jy >= 0 && (jx as usize) < p && (jy as usize) < p {
                        s += lum[jy as usize * p + jx as usize].max(0.0);
                        c += 1.0;
                    }
                }
            }
            smooth[iy * p + ix] = s / c;
        }
    }
    let max = smooth.iter().cloned().fold(0.0, f64::max);
    let mut region = Vec::new();
    let mut region_sum = 0.0;
    for iy in 0..p {
        for ix in 0..p {
            let v = smooth[iy * p + ix];
            if max > 0.0 && v >= 0.5 * max {
                let (x, y) = img.pixel_center_mm(ix, iy);
                region.push((x, y, 1.0));
                region_sum += v;
            }
        }
    }
    let (kappa_half, _, _, _) = kurtosis_ratio(&region);
    let squareness = (kappa_half - 1.0) * 3.0;
    let mean_region = if region.is_empty() {
        f64::NAN
    } else {
        region_sum / region.len() as f64
    };
    SpotShape {
        centroid_x_mm: cx,
        centroid_y_mm: cy,
        rms_radius_mm: rms,
        kurtosis_ratio: kappa,
        half_max_kurtosis_ratio: kappa_half,
        half_max_area_mm2: region.len() as f64 * img.pixel_area_mm2(),
        squareness,
        shape: if squareness > 0.5 { "square" } else { "round" }.into(),
        peak_to_mean: max / mean_region,
        centroid_x_mm_stderr: None,
        centroid_y_mm_stderr: None,
        rms_radius_mm_stderr: None,
        kurtosis_ratio_stderr: None,
        half_max_kurtosis_ratio_stderr: None,
        half_max_area_mm2_stderr: None,
        squareness_stderr: None,
        peak_to_mean_stderr: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image_from(p: usize, f: impl Fn(f64, f64) -> f64) -> TopImage {
        let mut img = TopImage {
            pixels: p,
            half_extent_mm: [1.25, 1.25],
            wavelengths_nm: vec![550.0],
            spectral: vec![0.0; p * p],
            xyz: vec![[0.0; 3]; p * p],
            rgb: vec![[0.0; 3]; p * p],
        };
        for iy in 0..p {
            for ix in 0..p {
                let (x, y) = img.pixel_center_mm(ix, iy);
                img.xyz[iy * p + ix] = [0.0, f(x, y), 0.0];
            }
        }
        img
    }

    #[test]
    fn a_square_spot_is_square_and_a_disk_is_round() {
        let sq = spot_shape(&image_from(128, |x, y| {
            if x.abs() < 0.5 && y.abs() < 0.5 {
                1.0
            } else {
                0.0
            }
        }));
        // A pixelised uniform square: κ = 4/3 up to pixelisation.
        assert!(
            (sq.half_max_kurtosis_ratio - 4.0 / 3.0).abs() < 0.02,
            "{sq:?}"
        );
        assert!((sq.kurtosis_ratio - 4.0 / 3.0).abs() < 0.02, "{sq:?}");
        assert_eq!(sq.shape, "square");
        assert!((sq.half_max_area_mm2 - 1.0).abs() < 0.05, "{sq:?}");
        let disk = spot_shape(&image_from(128, |x, y| {
            (-(x * x + y * y) / 0.5).exp()
                * if x * x + y * y < 1.25f64.powi(2) {
                    1.0
                } else {
                    0.0
                }
        }));
        assert!((disk.kurtosis_ratio - 1.0).abs() < 0.01, "{disk:?}");
        assert!(
            (disk.half_max_kurtosis_ratio - 1.0).abs() < 0.03,
            "{disk:?}"
        );
        assert_eq!(disk.shape, "round");
        assert!(disk.centroid_x_mm.abs() < 1e-9 && disk.centroid_y_mm.abs() < 1e-9);
    }
}
