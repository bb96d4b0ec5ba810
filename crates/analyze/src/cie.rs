//! Private adapter onto the colorimetry of `spectra::color` (owned by the
//! spectra crate: CIE 1931 2° CMFs over 360–830 nm, Ohno 2013 CCT/Duv,
//! IEC 61966-2-1 sRGB). Everything colour-related in this crate goes through
//! these names, so this is the one place that knows where they come from.

pub use spectra::color::{
    color_rendering_index, deviation_from_white, linear_srgb_from_xyz, planck_uv_prime,
    srgb_encode, tm30, Colorimetry, Xyz, KM_LM_PER_W,
};
pub use spectra::photon_energy_j;

/// (CCT in K, Duv) by Ohno 2013, with the error as text.
pub fn cct_duv_ohno(u_prime: f64, v_prime: f64) -> Result<(f64, f64), String> {
    spectra::color::cct_duv_ohno(u_prime, v_prime).map_err(|e| e.to_string())
}
