//! `stokes color SPECTRUM.csv [--grid MIN:MAX:STEP]` — the colorimetry engine
//! as a calculator (SPEC §4).
//!
//! Reads a spectral power density CSV (`wavelength_nm,value`, see
//! `spectra::io`), resamples it by bin integration onto `--grid` (default:
//! the file's own wavelengths as bin centres; outside the file the spectrum
//! is taken as zero, and a note on stderr says so) and prints one JSON object:
//!
//! | key | meaning |
//! |---|---|
//! | `X, Y, Z` | CIE 1931 2° tristimulus values scaled so Y = 100 |
//! | `x, y`, `u_prime, v_prime` | CIE 1931 xy and CIE 1976 u′v′ chromaticity |
//! | `cct_k, duv` | CCT (K) and Duv by Ohno (2013) on the 360–830 nm Planckian locus (null if undefined) |
//! | `cct_robertson_k` | CCT by Robertson (1968) (null if undefined) |
//! | `delta_uv_planck` | signed CIE 1960 distance to the locus point at `cct_k` |
//! | `R, G, B` | linear sRGB (IEC 61966-2-1) of XYZ scaled so Y = 1 |
//! | `d` | deviation from white √Σ(c−W)²/W, W = (R+G+B)/3 (SPEC §3) |
//! | `ler_lm_per_w` | luminous efficacy of radiation, 683.002 Σ P V / Σ P |
//! | `ra, r9, r` | CIE 13.3 Ra, R9 and R1–R14 (null if the CCT is undefined) |
//! | `ansi_quadrangle` | ANSI C78.377 nominal CCT ("3000K", …) or null |
//! | `tm30_rf, tm30_rg` | ANSI/IES TM-30-18 fidelity and gamut indices (null if the CCT is undefined) |
//! | `tm30_rf_hue, tm30_rcs_hue` | TM-30 Rf and chroma shift Rcs (%) in the 16 hue bins |
//! | `grid` | `{min_nm, max_nm, bins}` used |

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde_json::{json, Value};
use spectra::color::{self, Colorimetry};
use spectra::{density_to_per_bin, SpectrumSpec, ValueRules, WavelengthGrid};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Spectral power density CSV: header `wavelength_nm,value`, strictly increasing wavelengths.
    pub spectrum: PathBuf,
    /// Resample onto the uniform grid MIN:MAX:STEP in nm (e.g. 380:780:5);
    /// default: the file's own wavelengths as bin centres.
    #[arg(long, value_name = "MIN:MAX:STEP", value_parser = parse_grid)]
    pub grid: Option<(f64, f64, f64)>,
}

fn parse_grid(s: &str) -> Result<(f64, f64, f64), String> {
    let parts: Vec<&str> = s.split(':').collect();
    if parts.len() != 3 {
        return Err(format!("`{s}` is not MIN:MAX:STEP (e.g. 380:780:5)"));
    }
    let num = |p: &str, what: &str| {
        p.trim()
            .parse::<f64>()
            .map_err(|_| format!("{what} `{p}` in `{s}` is not a number"))
    };
    Ok((
        num(parts[0], "MIN")?,
        num(parts[1], "MAX")?,
        num(parts[2], "STEP")?,
    ))
}

fn opt(v: Option<f64>) -> Value {
    match v {
        Some(x) if x.is_finite() => json!(x),
        _ => Value::Null,
    }
}

/// Everything `stokes color` prints, as a JSON object.
pub fn color_json(path: &Path, grid: Option<(f64, f64, f64)>) -> Result<Value> {
    let shown = path.display().to_string();
    let rules = ValueRules::non_negative();
    let grid = match grid {
        Some((lo, hi, step)) => WavelengthGrid::uniform(lo, hi, step).with_context(|| {
            format!("--grid {lo}:{hi}:{step}: fix MIN < MAX and a STEP that divides MAX − MIN")
        })?,
        None => {
            let tab = spectra::io::read_spectrum_csv(path, &rules)?;
            WavelengthGrid::from_centers(tab.lambda_nm().to_vec())
                .with_context(|| format!("{shown}: sample wavelengths"))?
        }
    };
    let spec = SpectrumSpec::File(path.to_string_lossy().into_owned());
    let resolved = spec.resolve_detailed(Path::new(""), &grid, "spectrum", rules.zero_extend())?;
    if let Some(note) = &resolved.note {
        eprintln!("note: {note}");
    }
    let power = density_to_per_bin(&grid, &resolved.values);
    let c = Colorimetry::new(&grid);
    let xyz = c.xyz(&power);
    if xyz.y.is_nan() || xyz.y <= 0.0 {
        bail!(
            "{shown}: the spectrum has no luminous power (Y = 0) on {}–{} nm; colorimetry needs light in 360–830 nm",
            grid.min_nm(),
            grid.max_nm()
        );
    }
    let xyz100 = xyz.scaled_to_y(100.0);
    let (x, y) = xyz.chromaticity_xy();
    let (up, vp) = xyz.uv_prime();
    let ohno = color::cct_duv_ohno(up, vp).ok();
    let robertson = color::cct_robertson(up, vp).ok();
    let rgb = color::linear_srgb_from_xyz(xyz.scaled_to_y(1.0));
    let cri = color::color_rendering_index(&grid, &power).ok();
    let tm30 = color::tm30(&grid, &power).ok();
    let quadrangle = ohno.and_then(|(t, d)| color::ansi_c78377_quadrangle(t, d));
    Ok(json!({
        "file": shown,
        "grid": { "min_nm": grid.min_nm(), "max_nm": grid.max_nm(), "bins": grid.len() },
        "X": xyz100.x, "Y": xyz100.y, "Z": xyz100.z,
        "x": x, "y": y,
        "u_prime": up, "v_prime": vp,
        "cct_k": opt(ohno.map(|o| o.0)),
        "duv": opt(ohno.map(|o| o.1)),
        "cct_robertson_k": opt(robertson),
        "delta_uv_planck": opt(ohno.map(|o| color::duv_planck(up, vp, o.0))),
        "R": rgb[0], "G": rgb[1], "B": rgb[2],
        "d": opt(Some(color::deviation_from_white(rgb))),
        "ler_lm_per_w": color::luminous_efficacy_lm_per_w(&c, &power),
        "ra": opt(cri.map(|c| c.ra)),
        "r9": opt(cri.map(|c| c.r[8])),
        "r": cri.map(|c| json!(c.r)).unwrap_or(Value::Null),
        "ansi_quadrangle": quadrangle,
        "tm30_rf": opt(tm30.as_ref().map(|t| t.rf)),
        "tm30_rg": opt(tm30.as_ref().map(|t| t.rg)),
        "tm30_rf_hue": tm30.as_ref().map(|t| json!(t.rf_hue)).unwrap_or(Value::Null),
        "tm30_rcs_hue": tm30.as_ref().map(|t| json!(t.rcs_hue)).unwrap_or(Value::Null),
    }))
}

pub fn run(args: Args) -> Result<()> {
    let v = color_json(&args.spectrum, args.grid)?;
    outln!("{}", serde_json::to_string_pretty(&v)?)?;
    Ok(())
}
