//! Reading a sweep's run directories and checking that they are one sweep.

use std::path::{Path, PathBuf};

use super::super::io_err;
use super::super::plot::polar::AngularValue;
use crate::metrics::Metrics;
use crate::AnalyzeError;

/// What one run directory provides.
#[derive(Debug, Clone)]
pub struct RunData {
    /// The run directory.
    pub dir: PathBuf,
    /// The directory's file name, the run's label in tables and legends.
    pub name: String,
    /// `metrics.json`, typed.
    pub metrics: Metrics,
    /// The same document as JSON, for the user's `--param` key path.
    pub metrics_json: serde_json::Value,
    /// The swept parameter's value (the first parameter's in a study).
    pub x: f64,
    /// Every parameter's value, in the order of the report's parameters
    /// (`[x]` for one parameter; see [`read_run_params`]).
    pub xs: Vec<f64>,
    /// (wavelength_nm, top photons per nm per launched photon).
    pub spectrum: Vec<(f64, f64)>,
    /// (θ centre in degrees, cct_k, power_w, cct_k_stderr or NaN when
    /// angular.csv has no standard errors).
    pub angular: Vec<(f64, f64, f64, f64)>,
    /// Top image (pixels, linear sRGB, tally row order) if readable.
    pub image: Option<(usize, Vec<[f64; 3]>)>,
}

/// A number at a dotted path of a JSON document (`center.d`; bucket keys
/// with dots are found by trying the longest key first).
pub fn json_number(v: &serde_json::Value, path: &str) -> Option<f64> {
    if path.is_empty() {
        return v.as_f64();
    }
    let obj = v.as_object()?;
    let parts: Vec<&str> = path.split('.').collect();
    for i in (1..=parts.len()).rev() {
        let key = parts[..i].join(".");
        if let Some(child) = obj.get(&key) {
            if let Some(x) = json_number(child, &parts[i..].join(".")) {
                return Some(x);
            }
        }
    }
    None
}

/// The swept parameter of a run: a metrics.json key path (`volume_fraction`,
/// `top.cct_k`) or a scene key path recorded in `scene_params`
/// (`cap.height_mm`).
pub fn param_value(metrics: &serde_json::Value, param: &str) -> Option<f64> {
    json_number(metrics, param).or_else(|| {
        metrics
            .get("scene_params")
            .and_then(|p| p.get(param))
            .and_then(|v| v.as_f64())
    })
}

/// The scene keys a sweep over `param` may vary: the key itself, and for the
/// volume fraction (`--concentration`) the components' volume fractions.
fn varies_with(param: &str, key: &str) -> bool {
    key == param
        || param.strip_prefix("scene_params.") == Some(key)
        || (param == "volume_fraction" && key.ends_with(".volume_fraction"))
}

/// Refuses runs that are not one sweep over `param`: runs of different
/// transport modes, and runs whose recorded scenes (`scene_params`) differ
/// in anything but `param` (or, for runs without recorded scenes, carry
/// different scene names). The message names the runs and the differences.
pub fn check_one_sweep(runs: &[RunData], param: &str) -> Result<(), AnalyzeError> {
    check_one_study(runs, &[param])
}

/// [`check_one_sweep`] for a design study over several parameters: the
/// recorded scenes may differ only in `params`.
pub fn check_one_study(runs: &[RunData], swept: &[&str]) -> Result<(), AnalyzeError> {
    let refuse = |msg: String| Err(AnalyzeError::Insufficient(msg));
    let group = |text: fn(&Metrics) -> &str| {
        let mut g: std::collections::BTreeMap<String, Vec<&str>> = Default::default();
        for r in runs {
            g.entry(text(&r.metrics).to_string())
                .or_default()
                .push(&r.name);
        }
        g
    };
    let list = |g: &std::collections::BTreeMap<String, Vec<&str>>| {
        g.iter()
            .map(|(k, v)| format!("{k}: {}", v.join(", ")))
            .collect::<Vec<_>>()
            .join("; ")
    };
    let modes = group(|m| &m.mode);
    if modes.len() > 1 {
        return refuse(format!(
            "the runs were traced in different transport modes ({}): a sweep compares one mode; report each mode separately",
            list(&modes)
        ));
    }
    let params: Vec<Option<&std::collections::BTreeMap<String, serde_json::Value>>> = runs
        .iter()
        .map(|r| r.metrics.scene_params.as_ref())
        .collect();
    if params.iter().all(Option::is_some) && !runs.is_empty() {
        let maps: Vec<_> = params.into_iter().flatten().collect();
        let mut keys: std::collections::BTreeSet<&String> = Default::default();
        maps.iter().for_each(|m| keys.extend(m.keys()));
        let differing: Vec<&String> = keys
            .into_iter()
            .filter(|k| maps.iter().any(|m| m.get(*k) != maps[0].get(*k)))
            .collect();
        let others: Vec<&&String> = differing
            .iter()
            .filter(|k| !swept.iter().any(|p| varies_with(p, k)))
            .collect();
        if !others.is_empty() {
            let show = |k: &str| {
                runs.iter()
                    .zip(&maps)
                    .map(|(r, m)| {
                        format!(
                            "{} = {}",
                            r.name,
                            m.get(k)
                                .map(|v| v.to_string())
                                .unwrap_or_else(|| "(absent)".into())
                        )
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let detail = others
                .iter()
                .take(4)
                .map(|k| format!("  {k}: {}", show(k)))
                .collect::<Vec<_>>()
                .join("\n");
            let more = if others.len() > 4 {
                format!("\n  … and {} more keys", others.len() - 4)
            } else {
                String::new()
            };
            let hint = if others.len() == 1 && !others[0].as_str().eq("name") && swept.len() == 1 {
                format!("this is a sweep over `{0}`: pass --param {0}", others[0])
            } else if others.iter().all(|k| k.as_str() != "name") && others.len() <= 3 {
                format!(
                    "if this is a design study over these keys too, pass {}",
                    others
                        .iter()
                        .map(|k| format!("--param {k}"))
                        .collect::<Vec<_>>()
                        .join(" ")
                )
            } else {
                "these are runs of different scenes: report each sweep separately".to_string()
            };
            let swept = match swept {
                [one] => format!("the swept parameter `{one}`"),
                _ => format!(
                    "the study's parameters {}",
                    swept
                        .iter()
                        .map(|p| format!("`{p}`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            };
            return refuse(format!(
                "the runs differ in more than {swept}:\n{detail}{more}\n{hint}"
            ));
        }
    } else {
        let names = group(|m| &m.scene);
        if names.len() > 1 {
            return refuse(format!(
                "the runs are of different scenes ({}): report each sweep separately",
                list(&names)
            ));
        }
    }
    Ok(())
}

/// The columns `names` of a CSV file with a header, by name (rows that do
/// not parse give NaN); an error names the file and the missing column.
pub(super) fn read_csv_columns<const N: usize>(
    path: &Path,
    names: [&str; N],
) -> Result<Vec<[f64; N]>, AnalyzeError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| io_err(path, format!("cannot read: {e}")))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(str::trim)
        .collect();
    let mut index = [0; N];
    for (slot, name) in index.iter_mut().zip(names) {
        *slot = header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| io_err(path, format!("has no column `{name}`")))?;
    }
    Ok(lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let fields: Vec<&str> = l.split(',').collect();
            index.map(|i| {
                fields
                    .get(i)
                    .and_then(|f| f.trim().parse().ok())
                    .unwrap_or(f64::NAN)
            })
        })
        .collect())
}

/// Reads one run directory (or a `metrics.json` path inside one). `param` is
/// the metrics.json path of the swept parameter.
pub fn read_run(path: &Path, param: &str) -> Result<RunData, AnalyzeError> {
    let dir = if path.is_dir() {
        path.to_path_buf()
    } else {
        if path.file_name().is_some_and(|n| n != "metrics.json") {
            return Err(io_err(
                path,
                "is neither a run directory nor a metrics.json: give the directory `stokes analyze` wrote",
            ));
        }
        path.parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."))
    };
    let mpath = dir.join("metrics.json");
    let text = std::fs::read_to_string(&mpath).map_err(|e| {
        io_err(
            &mpath,
            format!(
                "cannot read ({e}); run `stokes analyze TALLY -o {}` first",
                dir.display()
            ),
        )
    })?;
    let metrics = Metrics::from_json(&text).map_err(|e| {
        io_err(
            &mpath,
            format!("not a metrics.json written by `stokes analyze`: {e}"),
        )
    })?;
    let metrics_json: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| io_err(&mpath, format!("not a metrics.json: {e}")))?;
    let x = param_value(&metrics_json, param).unwrap_or(f64::NAN);
    let spectrum = read_csv_columns(&dir.join("spectra.csv"), ["wavelength_nm", "top"])
        .map(|rows| rows.into_iter().map(|[l, top]| (l, top)).collect())
        .unwrap_or_default();
    let angular = read_csv_columns(
        &dir.join("angular.csv"),
        ["theta_min_deg", "theta_max_deg", "cct_k", "power_w"],
    )
    .map(|rows| {
        rows.into_iter()
            .map(|[a, b, cct, p]| (0.5 * (a + b), cct, p, f64::NAN))
            .collect::<Vec<_>>()
    })
    .unwrap_or_default();
    // The CCT's standard error, when the tally had spot blocks.
    let mut angular = angular;
    if let Ok(errors) = read_csv_columns(&dir.join("angular.csv"), ["cct_k_stderr"]) {
        if errors.len() == angular.len() {
            for (row, [e]) in angular.iter_mut().zip(errors) {
                row.3 = e;
            }
        }
    }
    let image = super::super::exr::read_rgb(&dir.join("image.exr")).ok();
    let name = dir
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| dir.display().to_string());
    Ok(RunData {
        dir,
        name,
        metrics,
        metrics_json,
        x,
        xs: vec![x],
        spectrum,
        angular,
        image,
    })
}

/// [`read_run`] for a study over `params` (at least one): `x` is the
/// first parameter's value, `xs` every parameter's (NaN where absent).
pub fn read_run_params(path: &Path, params: &[&str]) -> Result<RunData, AnalyzeError> {
    let mut run = read_run(path, params.first().copied().unwrap_or("volume_fraction"))?;
    run.xs = params
        .iter()
        .map(|p| param_value(&run.metrics_json, p).unwrap_or(f64::NAN))
        .collect();
    Ok(run)
}

/// The far field of one run, as `stokes analyze` writes it
/// (`farfield.csv`, `color_over_angle.csv`), per polar-angle bin.
#[derive(Debug, Clone, Default)]
pub struct FarField {
    /// Luminous intensity (cd) averaged over the φ bins of the C0
    /// half-plane (φ centre in −90…90°), with its standard error.
    pub intensity_right: Vec<AngularValue>,
    /// The same over the C180 half-plane (φ centre in 90…270°).
    pub intensity_left: Vec<AngularValue>,
    /// Δu′v′ from the flux-weighted mean chromaticity.
    pub delta_uv: Vec<AngularValue>,
    /// CCT (K), when `color_over_angle.csv` has `cct_k` and `cct_k_stderr`.
    pub cct_k: Vec<AngularValue>,
}

/// The φ-bin-width weighted mean of intensities in one θ bin, with the
/// standard error of that mean (the bins' errors taken as independent).
fn phi_mean(bins: &[(f64, f64, f64)]) -> (f64, f64) {
    let w: f64 = bins.iter().map(|b| b.0).sum();
    let v = bins.iter().map(|b| b.0 * b.1).sum::<f64>() / w;
    let se = bins.iter().map(|b| (b.0 * b.2).powi(2)).sum::<f64>().sqrt() / w;
    (v, se)
}

/// Reads `farfield.csv` and `color_over_angle.csv` of a run directory by
/// column name: None when neither is there; an error naming the file and
/// the column when one is there without the columns of its format.
pub fn read_far_field(dir: &Path) -> Result<Option<FarField>, AnalyzeError> {
    let ff_path = dir.join("farfield.csv");
    let coa_path = dir.join("color_over_angle.csv");
    if !ff_path.exists() && !coa_path.exists() {
        return Ok(None);
    }
    let mut out = FarField::default();
    if ff_path.exists() {
        let rows = read_csv_columns(
            &ff_path,
            [
                "theta_min_deg",
                "theta_max_deg",
                "phi_min_deg",
                "phi_max_deg",
                "intensity_cd",
                "intensity_cd_stderr",
            ],
        )?;
        // θ bins in file order; per bin the (φ width, I, SE) of each half.
        let mut thetas: Vec<((f64, f64), Vec<(f64, f64, f64)>, Vec<(f64, f64, f64)>)> = Vec::new();
        for [t0, t1, p0, p1, i, se] in rows {
            if !(i.is_finite() && p1 > p0) {
                continue;
            }
            let slot = match thetas.iter().position(|t| t.0 == (t0, t1)) {
                Some(k) => k,
                None => {
                    thetas.push(((t0, t1), Vec::new(), Vec::new()));
                    thetas.len() - 1
                }
            };
            let bin = (p1 - p0, i, if se.is_finite() { se } else { 0.0 });
            let centre = (0.5 * (p0 + p1)).rem_euclid(360.0);
            if p1 - p0 >= 180.0 {
                thetas[slot].1.push(bin);
                thetas[slot].2.push(bin);
            } else if !(90.0..270.0).contains(&centre) {
                thetas[slot].1.push(bin);
            } else {
                thetas[slot].2.push(bin);
            }
        }
        for ((t0, t1), right, left) in thetas {
            for (half, dst) in [
                (right, &mut out.intensity_right),
                (left, &mut out.intensity_left),
            ] {
                if !half.is_empty() {
                    let (value, stderr) = phi_mean(&half);
                    dst.push(AngularValue {
                        theta_min_deg: t0,
                        theta_max_deg: t1,
                        value,
                        stderr,
                    });
                }
            }
        }
    }
    if coa_path.exists() {
        out.delta_uv = read_csv_columns(
            &coa_path,
            [
                "theta_min_deg",
                "theta_max_deg",
                "delta_uv",
                "delta_uv_stderr",
            ],
        )?
        .into_iter()
        .map(AngularValue::from)
        .collect();
        // CCT is optional in this file.
        if let Ok(rows) = read_csv_columns(
            &coa_path,
            ["theta_min_deg", "theta_max_deg", "cct_k", "cct_k_stderr"],
        ) {
            out.cct_k = rows.into_iter().map(AngularValue::from).collect();
        }
    }
    Ok(Some(out))
}
