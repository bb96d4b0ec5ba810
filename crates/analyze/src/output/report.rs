//! `stokes report`: the analyses of a sweep (one directory per run, each
//! with `metrics.json`, `spectra.csv`, `angular.csv`, `image.exr`) → a table,
//! plots, montages and the optimum.
//!
//! # Format
//! - `sweep.csv`: one row per run, sorted by the swept parameter, header
//!   `run,<param>,R,R_stderr,G,G_stderr,B,B_stderr,d,d_stderr,x,y,cct_k,duv,
//!   luminous_lm,efficiency,photons` (`<param>` = `volume_fraction` unless
//!   `--param` says otherwise; R, G, B in the units of `metrics.json`'s
//!   `center.unit`; efficiency = power out / power in).
//! - `optimum.json`: `{ "param", "objective": "center.d", "channels":
//!   ["center.R", "center.G", "center.B"], "runs": [names in parameter
//!   order], "fit": Optimum }` (see [`crate::fit::Optimum`]; `fit.method` =
//!   `"objective_of_channel_fits"`: x* minimises d of weighted quadratic
//!   fits of R, G and B through the 5 runs around the smallest d — d is a
//!   norm, V-shaped at its minimum, so a parabola through d would be
//!   biased —, `fit.x_opt_stderr` by the delta method, `fit.curve` the
//!   fitted d, `fit.coefficients` null), or `"fit": null` and `"error"`
//!   when no minimum could be fitted. `fit.inside` is false when x* falls
//!   on the end of the fitted runs (the minimum may lie beyond the sweep);
//!   x* never leaves the runs' range.
//! - A design study over several parameters (`params.len() > 1`):
//!   `sweep.csv` has a column per parameter after `run`; `optimum.json` is
//!   `{ "params", "objective", "channels", "runs", "best": { "run", "x",
//!   "d", "d_stderr" } | null, "surface": GridOptimum | null,
//!   "surface_error" }` (see [`crate::fit::GridOptimum`], found by
//!   [`crate::fit::fit_channels_minimum_grid`]: d of weighted quadratic
//!   response surfaces of R, G, B through the runs within 2 grid values of
//!   the best in every parameter; every parameter needs ≥ 3 values); the
//!   plot `d` (d against the first parameter, a line per value of the
//!   others) replaces `rgbd`, and the runs are labelled by name. One
//!   parameter gives exactly the outputs above.
//! - the table on stdout: a run column, the parameter as in `sweep.csv`,
//!   every value rounded to its standard error, the units below it.
//! - The runs must be one sweep ([`check_one_sweep`]): one mode, and
//!   recorded scenes (`scene_params`) that differ only in the parameter.
//! - plots, each as `.svg` and `.png`: `rgbd` (R, G, B and d against the
//!   parameter with ±1 SE error bars, d of the R, G, B fits and the optimum),
//!   `spectra` (top-face spectra of all runs), `angular` (CCT over polar
//!   angle), `chromaticity` (the runs on the CIE 1976 u′v′ diagram with the
//!   spectral and Planckian loci).
//! - `montage.png`: the top-face images side by side, row 1 each normalised
//!   to its own maximum, row 2 on one absolute scale (the brightest pixel of
//!   all runs), so the fall of brightness with concentration shows.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::plot::{palette, Canvas, Plot, Series, Style};
use super::{atomic_write, io_err};
use crate::cie;
use crate::fit::{
    fit_channels_minimum, fit_channels_minimum_grid, ChannelSample, GridOptimum, GridSample,
    Optimum,
};
use crate::metrics::Metrics;
use crate::numfmt;
use crate::AnalyzeError;

/// What one run directory provides.
#[derive(Debug, Clone)]
pub struct RunData {
    /// The run directory.
    pub dir: PathBuf,
    /// The run's name in tables and plots: the directory's file name.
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
    /// (θ centre in degrees, cct_k, power_w).
    pub angular: Vec<(f64, f64, f64)>,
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
fn read_csv_columns<const N: usize>(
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
            .map(|[a, b, cct, p]| (0.5 * (a + b), cct, p))
            .collect()
    })
    .unwrap_or_default();
    let image = super::exr::read_rgb(&dir.join("image.exr")).ok();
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

#[derive(Debug, Clone, Serialize)]
struct OptimumDoc<'a> {
    param: &'a str,
    objective: &'static str,
    /// The smooth quantities fitted against the parameter.
    channels: [&'static str; 3],
    /// The runs, in the order of the parameter.
    runs: Vec<String>,
    fit: Option<Optimum>,
    error: Option<String>,
}

/// The report's outcome: the table rows and the optimum.
#[derive(Debug, Clone)]
pub struct Report {
    /// The table printed on stdout: every value rounded to its standard error.
    pub table: String,
    /// The fitted optimum, or why there is none.
    pub optimum: Result<Optimum, String>,
    /// The files written, in writing order.
    pub written: Vec<PathBuf>,
}

/// The channels whose fits give the optimum of d (their metrics.json keys),
/// with their values and standard errors.
const CHANNELS: [&str; 3] = ["center.R", "center.G", "center.B"];

fn channels(m: &Metrics) -> ([f64; 3], [f64; 3]) {
    let [(r, r_se), (g, g_se), (b, b_se)] = [CENTER_R, CENTER_G, CENTER_B].map(|c| c(m));
    ([r, g, b], [r_se, g_se, b_se])
}

/// A quantity of `metrics.json` with its standard error.
type Measured = fn(&Metrics) -> (f64, f64);
const CENTER_R: Measured = |m| (m.center.R, m.center.R_stderr);
const CENTER_G: Measured = |m| (m.center.G, m.center.G_stderr);
const CENTER_B: Measured = |m| (m.center.B, m.center.B_stderr);
const CENTER_D: Measured = |m| (m.center.d, m.center.d_stderr);
const TOP_CCT: Measured = |m| (m.top.cct_k, m.top.cct_k_stderr);
const TOP_DUV: Measured = |m| (m.top.duv, m.top.duv_stderr);
const TOP_FLUX: Measured = |m| (m.top.luminous_lm, m.top.luminous_lm_stderr);

/// The columns of `sweep.csv` after the parameter: header and value.
const ROW: [(&str, fn(&Metrics) -> f64); 15] = [
    ("R", |m| m.center.R),
    ("R_stderr", |m| m.center.R_stderr),
    ("G", |m| m.center.G),
    ("G_stderr", |m| m.center.G_stderr),
    ("B", |m| m.center.B),
    ("B_stderr", |m| m.center.B_stderr),
    ("d", |m| m.center.d),
    ("d_stderr", |m| m.center.d_stderr),
    ("x", |m| m.top.x),
    ("y", |m| m.top.y),
    ("cct_k", |m| m.top.cct_k),
    ("duv", |m| m.top.duv),
    ("luminous_lm", |m| m.top.luminous_lm),
    ("efficiency", |m| m.power.efficiency),
    ("photons", |m| m.photons as f64),
];

/// The best-d run of a design study, for `optimum.json`.
#[derive(Debug, Clone, Serialize)]
struct BestPoint {
    run: String,
    /// The parameters' values, in the order of `params`.
    x: Vec<f64>,
    d: f64,
    d_stderr: f64,
}

/// `optimum.json` of a design study over several parameters.
#[derive(Debug, Clone, Serialize)]
struct StudyOptimumDoc<'a> {
    params: &'a [&'a str],
    objective: &'static str,
    channels: [&'static str; 3],
    /// The runs, sorted by the parameters (the first varying slowest).
    runs: Vec<String>,
    best: Option<BestPoint>,
    surface: Option<GridOptimum>,
    surface_error: Option<String>,
}

/// Builds every report output into `out` for a sweep over `params[0]` or a
/// design study over all of `params` (runs' `xs`). `x_scale` multiplies the
/// first parameter for the plots' axis (100 for a volume fraction shown in %).
pub fn write_report(
    runs: &mut [RunData],
    params: &[&str],
    out: &Path,
    x_label: &str,
    x_scale: f64,
) -> Result<Report, AnalyzeError> {
    std::fs::create_dir_all(out)
        .map_err(|e| io_err(out, format!("cannot create the output directory: {e}")))?;
    let param = params.first().copied().unwrap_or("volume_fraction");
    let study = params.len() > 1;
    runs.sort_by(|a, b| {
        a.xs.iter()
            .zip(&b.xs)
            .map(|(x, y)| x.total_cmp(y))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let mut written = Vec::new();
    let put =
        |name: &str, bytes: Vec<u8>, written: &mut Vec<PathBuf>| -> Result<(), AnalyzeError> {
            let p = out.join(name);
            atomic_write(&p, &bytes)?;
            written.push(p);
            Ok(())
        };
    let fmt = |v: f64| {
        if v.is_finite() {
            format!("{v}")
        } else {
            String::new()
        }
    };

    // sweep.csv
    let mut csv = format!(
        "run,{},{}\n",
        params.join(","),
        ROW.iter()
            .map(|(name, _)| *name)
            .collect::<Vec<_>>()
            .join(",")
    );
    for r in runs.iter() {
        csv += &r.name.replace(',', "_");
        for x in &r.xs {
            csv += &format!(",{}", fmt(*x));
        }
        for (_, value) in ROW {
            csv += &format!(",{}", fmt(value(&r.metrics)));
        }
        csv.push('\n');
    }
    put("sweep.csv", csv.into_bytes(), &mut written)?;

    // optimum: d of quadratic fits of the smooth R, G, B (d itself is a
    // norm, V-shaped at its minimum; a parabola through it is biased).
    let samples: Vec<ChannelSample> = runs
        .iter()
        .map(|r| ChannelSample {
            x: r.x,
            values: channels(&r.metrics).0.to_vec(),
            sigmas: channels(&r.metrics).1.to_vec(),
        })
        .collect();
    let d_of = |v: &[f64]| cie::deviation_from_white([v[0], v[1], v[2]]);
    let optimum = if study {
        Err("a design study over several parameters: see `surface`".to_string())
    } else {
        fit_channels_minimum(&samples, &CHANNELS, &d_of, 2, 2000, 20261214)
            .map_err(|e| e.to_string())
    };
    let best = runs
        .iter()
        .filter(|r| r.metrics.center.d.is_finite())
        .min_by(|a, b| a.metrics.center.d.total_cmp(&b.metrics.center.d));
    let surface = if study {
        let grid: Vec<GridSample> = runs
            .iter()
            .map(|r| GridSample {
                x: r.xs.clone(),
                values: channels(&r.metrics).0.to_vec(),
                sigmas: channels(&r.metrics).1.to_vec(),
            })
            .collect();
        let few = params.iter().enumerate().find_map(|(i, p)| {
            let mut v: Vec<f64> = runs.iter().map(|r| r.xs[i]).collect();
            v.sort_by(f64::total_cmp);
            v.dedup();
            (v.len() < 3).then(|| format!("`{p}` has {}", v.len()))
        });
        match few {
            Some(few) => Err(format!(
                "a quadratic response surface needs at least 3 values of every parameter; {few}: the optimum is the best run"
            )),
            None => fit_channels_minimum_grid(&grid, &CHANNELS, &d_of, 2, 2000, 20261214)
                .map_err(|e| e.to_string()),
        }
    } else {
        Err(String::new())
    };
    let doc = OptimumDoc {
        param,
        objective: "center.d",
        channels: CHANNELS,
        runs: runs.iter().map(|r| r.name.clone()).collect(),
        fit: optimum.clone().ok(),
        error: optimum.clone().err(),
    };
    let doc = if study {
        serde_json::to_string_pretty(&StudyOptimumDoc {
            params,
            objective: doc.objective,
            channels: doc.channels,
            runs: doc.runs,
            best: best.map(|r| BestPoint {
                run: r.name.clone(),
                x: r.xs.clone(),
                d: r.metrics.center.d,
                d_stderr: r.metrics.center.d_stderr,
            }),
            surface: surface.clone().ok(),
            surface_error: surface.clone().err(),
        })
    } else {
        serde_json::to_string_pretty(&doc)
    };
    put(
        "optimum.json",
        (doc.expect("serialise") + "\n").into_bytes(),
        &mut written,
    )?;

    // rgbd plot
    let series_of = |value: Measured, name: &str, color: [u8; 3], scale: f64| Series {
        name: name.into(),
        color,
        style: Style::LineMarkers,
        points: runs
            .iter()
            .map(|r| {
                let (v, se) = value(&r.metrics);
                (r.x * x_scale, v * scale, Some(se * scale))
            })
            .collect(),
    };
    let mut plots: Vec<(&str, Plot)> = Vec::new();
    let wmax = runs
        .iter()
        .map(|r| r.metrics.center.W)
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let rgb_scale = if wmax > 0.0 { 1.0 / wmax } else { 1.0 };
    let mut rgbd = Plot {
        title: "central zone: R, G, B (relative to max W) and d".into(),
        x_label: x_label.into(),
        y_label: "R, G, B / max W;  d".into(),
        series: vec![
            series_of(CENTER_R, "R", [220, 30, 30], rgb_scale),
            series_of(CENTER_G, "G", [30, 160, 30], rgb_scale),
            series_of(CENTER_B, "B", [30, 60, 220], rgb_scale),
            series_of(CENTER_D, "d", [0, 0, 0], 1.0),
        ],
        x_range: None,
        y_range: None,
        equal_aspect: false,
    };
    if let Ok(o) = &optimum {
        rgbd.series.push(Series {
            name: "d of the R, G, B fits".into(),
            color: [140, 140, 140],
            style: Style::Line,
            points: o
                .curve
                .iter()
                .map(|p| (p[0] * x_scale, p[1], None))
                .collect(),
        });
        rgbd.series.push(Series {
            name: format!(
                "optimum {}",
                numfmt::pm(o.x_opt * x_scale, o.x_opt_stderr * x_scale)
            ),
            color: [230, 120, 0],
            style: Style::Markers,
            points: vec![(o.x_opt * x_scale, o.y_opt, Some(o.y_opt_stderr))],
        });
    }
    if study {
        plots.push(("d", study_plot(runs, params, x_label, x_scale)));
    } else {
        plots.push(("rgbd", rgbd));
    }

    let n = runs.len();
    let label = |r: &RunData| {
        if study {
            r.name.clone()
        } else if r.x.is_finite() {
            format!("{}", fmt_short(r.x * x_scale))
        } else {
            r.name.clone()
        }
    };
    plots.push((
        "spectra",
        Plot {
            title: "top-face spectra".into(),
            x_label: "wavelength (nm)".into(),
            y_label: "photons / nm / launched photon".into(),
            series: runs
                .iter()
                .enumerate()
                .map(|(i, r)| Series {
                    name: label(r),
                    color: palette(i, n),
                    style: Style::Line,
                    points: r.spectrum.iter().map(|&(l, v)| (l, v, None)).collect(),
                })
                .collect(),
            x_range: None,
            y_range: None,
            equal_aspect: false,
        },
    ));
    plots.push((
        "angular",
        Plot {
            title: "colour over angle (escaping light, theta < 90 deg)".into(),
            x_label: "polar angle theta (deg)".into(),
            y_label: "CCT (K)".into(),
            series: runs
                .iter()
                .enumerate()
                .map(|(i, r)| Series {
                    name: label(r),
                    color: palette(i, n),
                    style: Style::LineMarkers,
                    points: r
                        .angular
                        .iter()
                        .filter(|a| a.0 < 90.0 && a.2 > 0.0)
                        .map(|&(t, c, _)| (t, c, None))
                        .collect(),
                })
                .collect(),
            x_range: Some((0.0, 90.0)),
            y_range: None,
            equal_aspect: false,
        },
    ));
    plots.push(("chromaticity", chromaticity_plot(runs, &label)));
    for (name, p) in &plots {
        put(
            &format!("{name}.svg"),
            p.to_svg().into_bytes(),
            &mut written,
        )?;
        put(
            &format!("{name}.png"),
            super::png::png_bytes(&p.to_rgb8(), super::plot::WIDTH, super::plot::HEIGHT)?,
            &mut written,
        )?;
    }

    // montage
    if let Some((w, h, px)) = montage(runs, &label) {
        put(
            "montage.png",
            super::png::png_bytes(&px, w, h)?,
            &mut written,
        )?;
    }

    // table: every value rounded to its standard error.
    let col = |r: &RunData, value: Measured| {
        let (v, se) = value(&r.metrics);
        numfmt::value_to_error(v, se)
    };
    let d_pm = |r: &RunData| {
        let (d, se) = CENTER_D(&r.metrics);
        numfmt::pm(d, se)
    };
    let wrun = runs
        .iter()
        .map(|r| r.name.chars().count())
        .max()
        .unwrap_or(3)
        .max(3);
    let mut table = format!("{:<wrun$}", "run");
    for p in params {
        let pname = param_short(p);
        let wp = pname.chars().count().max(8);
        table += &format!(" {pname:>wp$}");
    }
    table += &format!(
        " {:>8} {:>8} {:>8} {:>17} {:>7} {:>8} {:>8}\n",
        "R", "G", "B", "d", "CCT (K)", "Duv", "flux (lm)"
    );
    for r in runs.iter() {
        table += &format!("{:<wrun$}", r.name);
        for (p, x) in params.iter().zip(&r.xs) {
            let wp = param_short(p).chars().count().max(8);
            table += &format!(" {:>wp$}", numfmt::sig4(*x));
        }
        table += &format!(
            " {:>8} {:>8} {:>8} {:>17} {:>7} {:>8} {:>8}\n",
            col(r, CENTER_R),
            col(r, CENTER_G),
            col(r, CENTER_B),
            d_pm(r),
            col(r, TOP_CCT),
            col(r, TOP_DUV),
            col(r, TOP_FLUX),
        );
    }
    table += "R, G, B: linear sRGB of the central zone's mean exitance, W/mm² per W of source power; d: deviation from white (dimensionless); CCT, Duv, flux: all light leaving the top face\n";
    if study {
        table += &study_summary(params, best, &surface, d_pm);
        return Ok(Report {
            table,
            optimum,
            written,
        });
    }
    match &optimum {
        Ok(o) => {
            let best = runs
                .iter()
                .find(|r| r.x == o.best_grid_x)
                .map(|r| r.name.as_str())
                .unwrap_or("?");
            let err = if o.x_opt_bootstrap_sd.is_finite() {
                o.x_opt_bootstrap_sd
            } else {
                o.x_opt_stderr
            };
            table += &format!(
                "optimum of d: {param} = {} (minimum of d of weighted quadratic fits of R, G, B through the {} runs {} … {}; delta method, bootstrap 16–84 %: {} … {}), d = {}; best run {best} (d = {})\n",
                numfmt::pm(o.x_opt, o.x_opt_stderr),
                o.fit_x.len(),
                numfmt::sig4(o.fit_x[0]),
                numfmt::sig4(o.fit_x[o.fit_x.len() - 1]),
                numfmt::value_to_error(o.x_opt_p16, err),
                numfmt::value_to_error(o.x_opt_p84, err),
                numfmt::pm(o.y_opt, o.y_opt_stderr),
                runs.iter()
                    .find(|r| r.x == o.best_grid_x)
                    .map_or_else(|| numfmt::sig4(o.best_grid_y), d_pm),
            );
            if !o.inside {
                table += &format!(
                    "note: the minimum lies at the end of the runs ({param} = {}): the true optimum may be beyond it; extend the sweep\n",
                    numfmt::sig4(o.x_opt)
                );
            }
            if o.dof == 0 {
                table += "note: 3 runs determine the fits exactly: the error covers the noise, not the model; add runs around the optimum\n";
            }
        }
        Err(e) => table += &format!("no optimum: {e}\n"),
    }
    Ok(Report {
        table,
        optimum,
        written,
    })
}

/// The table's lines after the runs for a design study: the best run and
/// the optimum of the response surfaces.
fn study_summary(
    params: &[&str],
    best: Option<&RunData>,
    surface: &Result<GridOptimum, String>,
    d_pm: impl Fn(&RunData) -> String,
) -> String {
    let mut t = String::new();
    let at = |xs: &[f64], se: Option<&[f64]>| {
        params
            .iter()
            .enumerate()
            .map(|(i, p)| match se {
                Some(se) => format!("{p} = {}", numfmt::pm(xs[i], se[i])),
                None => format!("{p} = {}", numfmt::sig4(xs[i])),
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    match best {
        Some(r) => {
            t += &format!(
                "best run: {} ({}), d = {}\n",
                r.name,
                at(&r.xs, None),
                d_pm(r)
            )
        }
        None => t += "best run: none (no run has a finite d)\n",
    }
    match surface {
        Ok(o) => {
            let range = |i: usize| {
                format!(
                    "{} {} … {}",
                    params[i],
                    numfmt::sig4(o.fit_lower[i]),
                    numfmt::sig4(o.fit_upper[i])
                )
            };
            t += &format!(
                "optimum of d: {} (minimum of d of weighted quadratic response surfaces of R, G, B through the {} runs with {}; delta method), d = {}\n",
                at(&o.x_opt, Some(&o.x_opt_stderr)),
                o.fit_x.len(),
                (0..params.len()).map(range).collect::<Vec<_>>().join(", "),
                numfmt::pm(o.y_opt, o.y_opt_stderr),
            );
            if !o.inside {
                t += "note: the minimum lies on the edge of the study in at least one parameter: the true optimum may be beyond it; extend the study\n";
            } else {
                let near: Vec<&str> = (0..params.len())
                    .filter(|&i| {
                        let se = o.x_opt_stderr[i];
                        o.x_opt[i] - o.fit_lower[i] < se || o.fit_upper[i] - o.x_opt[i] < se
                    })
                    .map(|i| params[i])
                    .collect();
                if !near.is_empty() {
                    t += &format!(
                        "note: the minimum lies within one standard error of the study's edge in {}: the optimum may be beyond it; extend the study there\n",
                        near.join(", ")
                    );
                }
            }
            if o.dof == 0 {
                t += "note: the runs determine the surfaces exactly: the error covers the noise, not the model; add runs around the optimum\n";
            }
        }
        Err(e) => t += &format!("no response-surface optimum: {e}\n"),
    }
    t
}

/// d against the first parameter, one line per combination of the others.
fn study_plot(runs: &[RunData], params: &[&str], x_label: &str, x_scale: f64) -> Plot {
    let mut groups: Vec<(Vec<f64>, Vec<(f64, f64, Option<f64>)>)> = Vec::new();
    for r in runs {
        let rest = r.xs[1..].to_vec();
        let point = (
            r.x * x_scale,
            r.metrics.center.d,
            Some(r.metrics.center.d_stderr),
        );
        match groups.iter_mut().find(|g| g.0 == rest) {
            Some(g) => g.1.push(point),
            None => groups.push((rest, vec![point])),
        }
    }
    let n = groups.len();
    Plot {
        title: "central zone: d over the study".into(),
        x_label: x_label.into(),
        y_label: "d".into(),
        series: groups
            .into_iter()
            .enumerate()
            .map(|(i, (rest, points))| Series {
                name: params[1..]
                    .iter()
                    .zip(&rest)
                    .map(|(p, v)| format!("{} = {}", param_short(p), fmt_short(*v)))
                    .collect::<Vec<_>>()
                    .join(", "),
                color: palette(i, n),
                style: Style::LineMarkers,
                points,
            })
            .collect(),
        x_range: None,
        y_range: None,
        equal_aspect: false,
    }
}

fn fmt_short(v: f64) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

fn param_short(p: &str) -> &str {
    if p == "volume_fraction" {
        "volume fraction"
    } else {
        p.rsplit('.').next().unwrap_or(p)
    }
}

fn chromaticity_plot(runs: &[RunData], label: &dyn Fn(&RunData) -> String) -> Plot {
    let grid = spectra::WavelengthGrid::uniform(380.0, 780.0, 1.0).expect("static grid");
    let col = cie::Colorimetry::new(&grid);
    let mut e = vec![0.0; grid.len()];
    let mut locus = Vec::new();
    for i in 0..grid.len() {
        e[i] = 1.0;
        let (u, v) = col.xyz(&e).uv_prime();
        e[i] = 0.0;
        if u.is_finite() && v.is_finite() {
            locus.push((u, v, None));
        }
    }
    if let Some(&first) = locus.first() {
        locus.push(first); // the line of purples
    }
    let planck: Vec<_> = (0..=60)
        .map(|i| 1000.0 * (20.0f64).powf(i as f64 / 60.0))
        .map(|t| {
            let (u, v) = cie::planck_uv_prime(t);
            (u, v, None)
        })
        .collect();
    let n = runs.len();
    let mut series = vec![
        Series {
            name: "spectral locus".into(),
            color: [90, 90, 90],
            style: Style::Line,
            points: locus,
        },
        Series {
            name: "Planckian locus".into(),
            color: [200, 120, 0],
            style: Style::Line,
            points: planck,
        },
    ];
    for (i, r) in runs.iter().enumerate() {
        let (u, v) = (r.metrics.top.u_prime, r.metrics.top.v_prime);
        series.push(Series {
            name: label(r),
            color: palette(i, n),
            style: Style::Markers,
            points: vec![(u, v, None)],
        });
    }
    Plot {
        title: "top-face chromaticity, CIE 1976 u'v'".into(),
        x_label: "u'".into(),
        y_label: "v'".into(),
        series,
        x_range: Some((0.0, 0.65)),
        y_range: Some((0.0, 0.6)),
        equal_aspect: true,
    }
}

/// Two rows of tiles: per-image normalised, then one absolute scale.
fn montage(
    runs: &[RunData],
    label: &dyn Fn(&RunData) -> String,
) -> Option<(usize, usize, Vec<u8>)> {
    let imgs: Vec<(&RunData, usize, &Vec<[f64; 3]>)> = runs
        .iter()
        .filter_map(|r| r.image.as_ref().map(|(p, px)| (r, *p, px)))
        .collect();
    if imgs.is_empty() {
        return None;
    }
    let tile = 128usize;
    let gap = 8usize;
    let head = 22usize;
    let w = imgs.len() * (tile + gap) + gap;
    let h = 2 * (tile + head) + gap + 14;
    let mut c = Canvas::new(w, h);
    c.fill_rect(0, 0, w, h, [32, 32, 32]);
    let global = imgs
        .iter()
        .flat_map(|(_, _, px)| px.iter().flat_map(|c| c.iter().cloned()))
        .fold(0.0, f64::max);
    c.text(
        gap as f64,
        4.0,
        "each normalised to its own maximum",
        [230, 230, 230],
        1,
        super::plot::Anchor::Start,
    );
    c.text(
        gap as f64,
        (tile + head + 4) as f64 + 4.0,
        "one absolute scale",
        [230, 230, 230],
        1,
        super::plot::Anchor::Start,
    );
    for (i, (r, p, px)) in imgs.iter().enumerate() {
        for (row, scale) in [(0usize, None), (1usize, Some(global))] {
            let rgb8 = super::png::srgb8_normalised(px, *p, scale);
            let x0 = gap + i * (tile + gap);
            let y0 = row * (tile + head + 4) + head;
            for ty in 0..tile {
                for tx in 0..tile {
                    let (sx, sy) = (tx * p / tile, ty * p / tile);
                    let si = (sy * p + sx) * 3;
                    let di = ((y0 + ty) * w + x0 + tx) * 3;
                    c.pixels[di..di + 3].copy_from_slice(&rgb8[si..si + 3]);
                }
            }
            if row == 1 {
                c.text(
                    (x0 + tile / 2) as f64,
                    (y0 + tile + 4) as f64,
                    &label(r),
                    [230, 230, 230],
                    1,
                    super::plot::Anchor::Middle,
                );
            }
        }
    }
    Some((w, h, c.pixels))
}
