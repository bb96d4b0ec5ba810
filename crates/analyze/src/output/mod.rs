//! The analyze crate's one I/O module: every file `stokes analyze` and
//! `stokes report` write (and the few they read back), each written to a
//! temporary file in the target directory and renamed, so no reader (or
//! make) ever sees half a file.
//!
//! # Format
//! - `metrics.json`: [`crate::metrics::Metrics`] as pretty JSON (NaN → null).
//! - `spectra.csv`: header `wavelength_nm,top,side,bottom,top_w_per_nm,
//!   side_w_per_nm,bottom_w_per_nm`, one row per grid bin: `top`, `side`,
//!   `bottom` are photons per nm per launched photon leaving each face, the
//!   `*_w_per_nm` columns the same light as power, W/nm per W of source
//!   power (see [`spectra_csv`]).
//! - `angular.csv`: header `theta_min_deg,theta_max_deg,power_w,x,y,u_prime,
//!   v_prime,cct_k,duv,delta_uv_prime`, one row per polar-angle bin of the
//!   escaping light (θ against +z, 0–180°); power-weighted colour per bin;
//!   `duv` is the signed distance to the Planckian locus (CIE 1960 uv),
//!   `delta_uv_prime` the Δu′v′ from the chromaticity of all light into
//!   θ < 90° (the LM-79 colour-over-angle spread). Empty fields where a bin
//!   has no light. A tally with spot blocks adds the columns
//!   `power_w_stderr … delta_uv_prime_stderr` after them ([`angular_csv`]).
//! - `image.exr`: see [`exr`]. `image.png`: see [`png`].
//! - With a far-field: `farfield.csv`, `color_over_angle.csv`,
//!   `farfield.ies`, `farfield.ldt` ([`FARFIELD_FILES`]): see [`photometry`].

pub mod curve;
pub mod exr;
pub mod photometry;
pub mod plot;
pub mod png;
pub mod report;

use std::path::{Path, PathBuf};

use crate::metrics::Analysis;
use crate::AnalyzeError;

fn io_err(path: &Path, e: impl std::fmt::Display) -> AnalyzeError {
    AnalyzeError::Io {
        path: path.display().to_string(),
        msg: e.to_string(),
    }
}

/// Writes `bytes` to `path` atomically (temp file in the same directory,
/// fsync, rename): the project's one atomic writer,
/// `tally::write_atomic`, with our error type.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<(), AnalyzeError> {
    tally::write_atomic(path, bytes).map_err(|e| io_err(path, format!("cannot write: {e}")))
}

/// A float for CSV: empty when not finite.
fn csv_f(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.9e}")
    } else {
        String::new()
    }
}

/// `spectra.csv` text: the photon columns `top,side,bottom` (photons per nm
/// per launched photon, as they always were) and beside them the power
/// columns `*_w_per_nm` (W/nm per W of source power): a bin's photons carry
/// E(λ) = hc/λ each against the source's mean photon energy ⟨E⟩, so
/// power = photons · E(λ)/⟨E⟩ — the scale `top.radiant_w` is computed on.
pub fn spectra_csv(a: &Analysis) -> String {
    let mean_e = a.metrics.power.mean_source_photon_energy_j;
    let mut s =
        String::from("wavelength_nm,top,side,bottom,top_w_per_nm,side_w_per_nm,bottom_w_per_nm\n");
    for (k, &l) in a.wavelengths_nm.iter().enumerate() {
        let photons = [0, 1, 2].map(|f| a.face_spectra_per_nm[f][k]);
        let w_per_photon = crate::cie::photon_energy_j(l) / mean_e;
        s += &format!(
            "{l},{},{},{},{},{},{}\n",
            csv_f(photons[0]),
            csv_f(photons[1]),
            csv_f(photons[2]),
            csv_f(photons[0] * w_per_photon),
            csv_f(photons[1] * w_per_photon),
            csv_f(photons[2] * w_per_photon)
        );
    }
    s
}

/// `angular.csv` text. With spot blocks in the tally, every value column
/// from `power_w` on gets a `<name>_stderr` column, after the values (in
/// [`crate::spot_errors::ANGULAR_VALUES`] order); without, the file is
/// exactly what it was before those columns existed.
pub fn angular_csv(a: &Analysis) -> String {
    let with_errors = a.angular.iter().any(|r| r.stderr.is_some());
    let mut s = String::from(
        "theta_min_deg,theta_max_deg,power_w,x,y,u_prime,v_prime,cct_k,duv,delta_uv_prime",
    );
    if with_errors {
        for name in crate::spot_errors::ANGULAR_VALUES {
            s += &format!(",{name}_stderr");
        }
    }
    s.push('\n');
    for r in &a.angular {
        let lit = r.power_w > 0.0;
        let c = |v: f64| if lit { csv_f(v) } else { String::new() };
        s += &format!(
            "{},{},{},{},{},{},{},{},{},{}",
            r.theta_min_deg,
            r.theta_max_deg,
            csv_f(r.power_w),
            c(r.x),
            c(r.y),
            c(r.u_prime),
            c(r.v_prime),
            c(r.cct_k),
            c(r.duv),
            c(r.delta_uv_prime)
        );
        if with_errors {
            let e = r.stderr.unwrap_or([f64::NAN; 8]);
            s += &format!(",{}", csv_f(e[0]));
            for v in &e[1..] {
                s += &format!(",{}", c(*v));
            }
        }
        s.push('\n');
    }
    s
}

/// `metrics.json` text.
pub fn metrics_json(a: &Analysis) -> String {
    let mut s = serde_json::to_string_pretty(&a.metrics).expect("metrics serialise");
    s.push('\n');
    s
}

/// The file names of [`write_analysis`], in the order they are renamed into
/// place (metrics.json last: its presence means the directory is complete).
pub const ANALYSIS_FILES: [&str; 5] = [
    "spectra.csv",
    "angular.csv",
    "image.exr",
    "image.png",
    "metrics.json",
];

/// The far-field files [`write_analysis`] adds for a tally with a
/// far-field (renamed into place before `metrics.json`).
pub const FARFIELD_FILES: [&str; 4] = [
    "farfield.csv",
    "color_over_angle.csv",
    "farfield.ies",
    "farfield.ldt",
];

/// Writes every `stokes analyze` output ([`ANALYSIS_FILES`]) into `dir`,
/// which must exist, all or nothing: every file is encoded and written to a
/// temporary file before the first is renamed into place, so a failure
/// never leaves new files mixed with an older run's. Returns the paths
/// written.
pub fn write_analysis(a: &Analysis, dir: &Path) -> Result<Vec<PathBuf>, AnalyzeError> {
    if !dir.is_dir() {
        return Err(io_err(
            dir,
            "the output directory does not exist (create it first)",
        ));
    }
    let [spectra, angular, exr_name, png_name, metrics] = ANALYSIS_FILES;
    let exr_bytes =
        exr::spectral_exr_bytes(&a.image).map_err(|e| io_err(&dir.join(exr_name), e))?;
    let png_bytes = png::png_bytes(
        &png::srgb8_normalised(&a.image.rgb, a.image.pixels, None),
        a.image.pixels,
        a.image.pixels,
    )?;
    let mut files = vec![
        (dir.join(spectra), spectra_csv(a).into_bytes()),
        (dir.join(angular), angular_csv(a).into_bytes()),
        (dir.join(exr_name), exr_bytes),
        (dir.join(png_name), png_bytes),
    ];
    if let Some(f) = &a.farfield {
        let [csv, color, ies, ldt] = FARFIELD_FILES;
        files.push((dir.join(csv), photometry::farfield_csv(f).into_bytes()));
        files.push((
            dir.join(color),
            photometry::color_over_angle_csv(f).into_bytes(),
        ));
        files.push((dir.join(ies), photometry::farfield_ies(a, f).into_bytes()));
        files.push((dir.join(ldt), photometry::farfield_ldt(a, f).into_bytes()));
    }
    files.push((dir.join(metrics), metrics_json(a).into_bytes()));
    tally::write_atomic_set(&files).map_err(|e| io_err(dir, format!("cannot write: {e}")))?;
    Ok(files.into_iter().map(|(p, _)| p).collect())
}
