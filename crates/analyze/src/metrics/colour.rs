//! The colour numbers of one tally's spectra (module docs of [`super`],
//! "Absolute scales"): the central zone's R, G, B, W, d and the top face's
//! XYZ, chromaticity, CCT, Duv, radiant and luminous power, from photon
//! numbers per launched photon. One definition for `metrics.json` and for
//! every point of a reweighted curve ([`crate::curve`]).

use spectra::WavelengthGrid;
use tally::TallyHeader;

use crate::cie::{self, Colorimetry, Xyz};
use crate::AnalyzeError;

/// Number of [`ColourScale::top_values`].
pub(crate) const N_TOP: usize = 11;

/// What turns photon numbers of a tally into colour.
#[derive(Debug)]
pub(crate) struct ColourScale {
    pub col: Colorimetry,
    /// hc/λ_k / ⟨E⟩ · P_in: watts per (photon per launched photon) in bin k.
    pub w_per_photon_fraction: Vec<f64>,
    pub power_in_w: f64,
    pub zone_area_mm2: f64,
    pub mean_photon_energy_j: f64,
}

impl ColourScale {
    pub fn new(h: &TallyHeader, grid: &WavelengthGrid) -> Result<Self, AnalyzeError> {
        let mean_e = crate::farfield::mean_source_photon_energy_j(h)?;
        let zone = h.layout.central_zone_mm;
        Ok(Self {
            col: Colorimetry::new(grid),
            w_per_photon_fraction: crate::farfield::watts_per_photon_fraction(h)?,
            power_in_w: h.power_in_w,
            zone_area_mm2: zone[0] * zone[1],
            mean_photon_energy_j: mean_e,
        })
    }

    /// Watts per bin of photon numbers per launched photon.
    pub fn power_of(&self, s: &[f64]) -> Vec<f64> {
        s.iter()
            .zip(&self.w_per_photon_fraction)
            .map(|(v, w)| v * w)
            .collect()
    }

    /// XYZ of the central zone's mean exitance per watt of source power.
    pub fn center_xyz(&self, center: &[f64]) -> Xyz {
        let m: Vec<f64> = center
            .iter()
            .zip(&self.w_per_photon_fraction)
            .map(|(v, w)| v * w / self.power_in_w.max(f64::MIN_POSITIVE) / self.zone_area_mm2)
            .collect();
        self.col.xyz(&m)
    }

    /// R, G, B, W, d of the central-zone spectrum `center`.
    pub fn center_values(&self, center: &[f64], out: &mut [f64]) {
        let rgb = cie::linear_srgb_from_xyz(self.center_xyz(center));
        out[0] = rgb[0];
        out[1] = rgb[1];
        out[2] = rgb[2];
        out[3] = (rgb[0] + rgb[1] + rgb[2]) / 3.0;
        out[4] = cie::deviation_from_white(rgb);
    }

    /// X, Y, Z, x, y, u′, v′, CCT, Duv, radiant W, luminous lm of the top
    /// face's spectrum `top`.
    pub fn top_values(&self, top: &[f64], out: &mut [f64]) {
        let pw = self.power_of(top);
        let c = self.col.xyz(&pw);
        let (x, y) = c.chromaticity_xy();
        let (u, v) = c.uv_prime();
        let (cct, duv) = cie::cct_duv_ohno(u, v).unwrap_or((f64::NAN, f64::NAN));
        let vals = [
            c.x,
            c.y,
            c.z,
            x,
            y,
            u,
            v,
            cct,
            duv,
            pw.iter().sum(),
            cie::KM_LM_PER_W * c.y,
        ];
        out[..N_TOP].copy_from_slice(&vals);
    }
}
