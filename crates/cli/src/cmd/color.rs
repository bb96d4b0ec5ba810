//! `stokes color SPECTRUM.csv [--column NAME] [--unit power|photons]
//! [--grid MIN:MAX:STEP]` — the colorimetry engine as a calculator
//! (reference: `docs/reference.md`, "stokes color").
//!
//! Reads a spectrum CSV (a header line, then `wavelength_nm,value,…` rows with
//! strictly increasing wavelengths; the two-column form is `spectra::io`'s):
//! - `--column NAME` picks the value column of a file with more than two
//!   columns, e.g. `top_w_per_nm` of `stokes analyze`'s `spectra.csv`;
//! - `--unit` says what the values are: `power` (spectral power per nm, any
//!   scale) or `photons` (photons per nm, e.g. `spectra.csv`'s `top`, `side`,
//!   `bottom`), converted to power per bin by E = hc/λ at each bin centre
//!   (`spectra::photons_to_power`). A column named `*_w_per_nm` is power and a
//!   two-column file is power unless `--unit` says otherwise; any other column
//!   needs `--unit`, so photon counts are never taken for power by accident.
//!
//! Without `--grid` the file's values are the bin averages on the grid whose
//! bin centres are the file's wavelengths (no resampling: our own
//! `spectra.csv` gives back exactly the colour of the run). With `--grid` the
//! spectrum is resampled by bin integration of its piecewise-linear
//! interpolant (zero outside the file; a note on stderr says so). It prints
//! one JSON object:
//!
//! | key | meaning |
//! |---|---|
//! | `file`, `column`, `unit` | what was read, and as what |
//! | `X, Y, Z` | CIE 1931 2° tristimulus values scaled so Y = 100 |
//! | `x, y`, `u_prime, v_prime` | CIE 1931 xy and CIE 1976 u′v′ chromaticity |
//! | `cct_k, duv` | CCT (K) and Duv by Ohno (2013) on the 360–830 nm Planckian locus (null if undefined) |
//! | `cct_robertson_k` | CCT by Robertson (1968) (null if undefined) |
//! | `delta_uv_planck` | signed CIE 1960 distance to the locus point at `cct_k` |
//! | `R, G, B` | linear sRGB (IEC 61966-2-1) of XYZ scaled so Y = 1 |
//! | `d` | deviation from white √Σ(c−W)²/W, W = (R+G+B)/3 |
//! | `ler_lm_per_w` | luminous efficacy of radiation, 683.002 Σ P V / Σ P |
//! | `ra, r9, r` | CIE 13.3 Ra, R9 and R1–R14 (null if the CCT is undefined) |
//! | `r_labelled` | the same R1–R14 by name: `{"R1": …, …, "R14": …}` |
//! | `ansi_quadrangle` | the ANSI C78.377-2017 quadrangle holding (x, y): "2200K" … "6500K" (as `bin.ansi` of metrics.json), or null |
//! | `tm30_rf, tm30_rg` | ANSI/IES TM-30-18 fidelity and gamut indices (null if the CCT is undefined) |
//! | `tm30_rf_hue, tm30_rcs_hue` | TM-30 Rf and chroma shift Rcs (%) in the 16 hue bins |
//! | `grid` | `{min_nm, max_nm, bins}` used |

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde_json::{json, Value};
use spectra::color::{self, Colorimetry};
use spectra::{density_to_per_bin, photons_to_power, Tabulated, ValueRules, WavelengthGrid};

/// What the values of the chosen column are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Unit {
    /// Spectral power per nm (any scale), e.g. `top_w_per_nm` (W/nm per W of source).
    Power,
    /// Photons per nm (any scale), e.g. `spectra.csv`'s `top`, `side`, `bottom`.
    Photons,
}

impl Unit {
    fn as_str(self) -> &'static str {
        match self {
            Unit::Power => "power",
            Unit::Photons => "photons",
        }
    }
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Spectrum CSV: a header line, then `wavelength_nm,value[,…]` rows with strictly increasing wavelengths.
    pub spectrum: PathBuf,
    /// The value column to read (by its header name), e.g. `top_w_per_nm` of
    /// `stokes analyze`'s spectra.csv; needed when the file has more than two columns.
    #[arg(long, value_name = "NAME")]
    pub column: Option<String>,
    /// What the values are: power (per nm) or photons (per nm, converted by
    /// E = hc/λ). Default: power for a `*_w_per_nm` column or a two-column
    /// file; any other column must say.
    #[arg(long, value_enum, value_name = "UNIT")]
    pub unit: Option<Unit>,
    /// Resample onto the uniform grid MIN:MAX:STEP in nm (e.g. 380:780:5);
    /// default: the file's own wavelengths as bin centres, values taken as they are.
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

/// The header names of a CSV (its first non-blank, non-comment line).
fn header_of(text: &str) -> Option<(usize, Vec<String>)> {
    text.lines().enumerate().find_map(|(i, raw)| {
        let line = raw.trim().trim_start_matches('\u{feff}');
        (!line.is_empty() && !line.starts_with('#'))
            .then(|| (i, line.split(',').map(|f| f.trim().to_string()).collect()))
    })
}

/// Reads column `column` (or the only value column) of a spectrum CSV, and
/// the unit it is in. The column is cut out line by line (comment and blank
/// lines kept), so `spectra::io`'s checks and its line numbers apply.
fn read_column(
    path: &Path,
    column: Option<&str>,
    unit: Option<Unit>,
    rules: &ValueRules,
) -> Result<(Tabulated, String, Unit)> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {shown}"))?;
    let Some((header_line, names)) = header_of(&text) else {
        // Empty file: let the reader say so in its words.
        return Err(spectra::io::parse_spectrum_csv(&text, path, rules)
            .unwrap_err()
            .into());
    };
    let is_number = names[0].parse::<f64>().is_ok();
    let index = match column {
        _ if is_number || names.len() < 2 => None,
        Some(c) => Some(
            names
                .iter()
                .skip(1)
                .position(|n| n == c)
                .map(|i| i + 1)
                .with_context(|| {
                    format!(
                        "{shown}: no column `{c}`; the header has {}",
                        names[1..]
                            .iter()
                            .map(|n| format!("`{n}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                })?,
        ),
        None if names.len() == 2 => Some(1),
        None => bail!(
            "{shown} has {} value columns ({}): choose one with --column NAME \
             (for stokes analyze's spectra.csv: --column top_w_per_nm)",
            names.len() - 1,
            names[1..]
                .iter()
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let tab = match index {
        // A header the reader will refuse (data first, one column): its message.
        None => spectra::io::parse_spectrum_csv(&text, path, rules)?,
        Some(j) => {
            let mut cut = String::with_capacity(text.len() / 2);
            for (i, raw) in text.lines().enumerate() {
                let line = raw.trim();
                if i < header_line || line.is_empty() || line.starts_with('#') {
                    cut.push_str(line);
                } else {
                    let fields: Vec<&str> = line.split(',').collect();
                    if fields.len() != names.len() {
                        bail!(
                            "{shown}:{}: {} fields, but the header has {} columns",
                            i + 1,
                            fields.len(),
                            names.len()
                        );
                    }
                    cut.push_str(fields[0]);
                    cut.push(',');
                    cut.push_str(fields[j]);
                }
                cut.push('\n');
            }
            spectra::io::parse_spectrum_csv(&cut, path, rules)?
        }
    };
    let name = names.get(index.unwrap_or(1)).cloned().unwrap_or_default();
    let says_power = name.ends_with("_w_per_nm");
    let unit = match unit {
        Some(Unit::Photons) if says_power => bail!(
            "{shown}: column `{name}` is a power (W/nm) by its name, but --unit photons was given; \
             drop --unit or choose a photon column"
        ),
        Some(u) => u,
        None if says_power || names.len() == 2 => Unit::Power,
        None => bail!(
            "{shown}: column `{name}` does not say whether it holds power or photons: give --unit power \
             or --unit photons (stokes analyze's `top`, `side`, `bottom` are photons per nm; \
             `top_w_per_nm` … are power)"
        ),
    };
    Ok((tab, name, unit))
}

/// Everything `stokes color` prints, as a JSON object.
pub fn color_json(
    path: &Path,
    column: Option<&str>,
    unit: Option<Unit>,
    grid: Option<(f64, f64, f64)>,
) -> Result<Value> {
    let shown = path.display().to_string();
    let rules = ValueRules::non_negative();
    // A bad --grid is refused before the file is read.
    let asked = match grid {
        Some((lo, hi, step)) => Some(WavelengthGrid::uniform(lo, hi, step).with_context(|| {
            format!("--grid {lo}:{hi}:{step}: fix MIN < MAX and a STEP that divides MAX − MIN")
        })?),
        None => None,
    };
    let (tab, column, unit) = read_column(path, column, unit, &rules)?;
    let (grid, density) = match asked {
        Some(grid) => {
            if !tab.covers(grid.min_nm(), grid.max_nm()) {
                eprintln!(
                    "note: {shown} covers {}–{} nm; the grid {}–{} nm is taken as zero outside it",
                    tab.min_nm(),
                    tab.max_nm(),
                    grid.min_nm(),
                    grid.max_nm()
                );
            }
            let d = tab.bin_averages(&grid);
            (grid, d)
        }
        None => (
            WavelengthGrid::from_centers(tab.lambda_nm().to_vec())
                .with_context(|| format!("{shown}: sample wavelengths"))?,
            tab.values().to_vec(),
        ),
    };
    let per_bin = density_to_per_bin(&grid, &density);
    let power = match unit {
        Unit::Power => per_bin,
        Unit::Photons => photons_to_power(&grid, &per_bin),
    };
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
    let quadrangle = color::ansi_c78377_bin(x, y).map(|q| q.name);
    Ok(json!({
        "file": shown,
        "column": column,
        "unit": unit.as_str(),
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
        "r_labelled": cri
            .map(|c| {
                Value::Object(c.r.iter().enumerate().map(|(i, v)| (format!("R{}", i + 1), json!(v))).collect())
            })
            .unwrap_or(Value::Null),
        "ansi_quadrangle": quadrangle,
        "tm30_rf": opt(tm30.as_ref().map(|t| t.rf)),
        "tm30_rg": opt(tm30.as_ref().map(|t| t.rg)),
        "tm30_rf_hue": tm30.as_ref().map(|t| json!(t.rf_hue)).unwrap_or(Value::Null),
        "tm30_rcs_hue": tm30.as_ref().map(|t| json!(t.rcs_hue)).unwrap_or(Value::Null),
    }))
}

pub fn run(args: Args) -> Result<()> {
    let v = color_json(&args.spectrum, args.column.as_deref(), args.unit, args.grid)?;
    outln!("{}", serde_json::to_string_pretty(&v)?)?;
    Ok(())
}
