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
//! - `polar` and `color_over_angle` (`.svg` and `.png`), when the run
//!   nearest the optimum (the best run of a study) has `farfield.csv` or
//!   `color_over_angle.csv` (read by column name; skipped when absent):
//!   the luminous intensity (cd) against θ, the C0 half-plane (φ centre
//!   −90…90°) on the right and the C180 half-plane on the left, each the
//!   φ-width weighted mean of the half's φ bins with its standard error
//!   (bins taken as independent); and Δu′v′ against θ with ±1 SE, with the
//!   CCT on a right-hand axis when the file has `cct_k`, `cct_k_stderr`.
//! - `curve` (`.svg` and `.png`), when a concentration curve of reweighted
//!   runs is given (`stokes report --curve`, [`read_curve_input`]): the
//!   curve's R, G, B, d with ±1 SE bands, its ESS and optimum, and the
//!   sweep's runs and optimum on the same axes ([`super::plot::curve`]);
//!   only for a sweep over the volume fraction.
//! - `report.html`: one self-contained page (no scripts, no network: CSS
//!   inline, the PNGs as `data:` URIs) with the sweep table (every value
//!   rounded to its standard error, units in the header), the optimum, every
//!   plot and the montage; the table's `<tr>` elements have class `run`, the
//!   images ids `fig-<plot name>` and `fig-montage`.
//! - Every PNG plot is its SVG rendered by resvg at twice the size, with
//!   the DejaVu Sans font embedded in the binary.

mod figures;
mod html;
mod overlay;
mod runs;

pub use overlay::*;
pub use runs::*;

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::curve::optimum_mark;
use super::plot::curve::{curve_plot, CurveFigure, OptimumMark, RgbdPoint};
use super::{atomic_write, io_err};
use crate::cie;
use crate::fit::{
    fit_channels_minimum, fit_channels_minimum_grid, ChannelSample, GridOptimum, GridSample,
    Optimum,
};
use crate::metrics::Metrics;
use crate::numfmt;
use crate::AnalyzeError;
use figures::param_short;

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
    /// The per-run table as text, one row per run under a header row.
    pub table: String,
    /// The optimum of d, or why it could not be fitted.
    pub optimum: Result<Optimum, String>,
    /// The files written, in the order they were written.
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
pub(super) type Measured = fn(&Metrics) -> (f64, f64);
pub(super) const CENTER_R: Measured = |m| (m.center.R, m.center.R_stderr);
pub(super) const CENTER_G: Measured = |m| (m.center.G, m.center.G_stderr);
pub(super) const CENTER_B: Measured = |m| (m.center.B, m.center.B_stderr);
pub(super) const CENTER_D: Measured = |m| (m.center.d, m.center.d_stderr);
pub(super) const TOP_CCT: Measured = |m| (m.top.cct_k, m.top.cct_k_stderr);
pub(super) const TOP_DUV: Measured = |m| (m.top.duv, m.top.duv_stderr);
pub(super) const TOP_FLUX: Measured = |m| (m.top.luminous_lm, m.top.luminous_lm_stderr);

/// The PNG plots' device pixels per SVG pixel.
const PNG_SCALE: f64 = 2.0;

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
/// `curve`: a concentration curve (its points and optimum, as
/// [`read_curve_input`] gives them) to plot beside the runs (`curve.svg`),
/// refused unless the sweep is over the volume fraction alone.
pub fn write_report(
    runs: &mut [RunData],
    params: &[&str],
    out: &Path,
    x_label: &str,
    x_scale: f64,
    curve: Option<&(Vec<RgbdPoint>, Option<OptimumMark>)>,
) -> Result<Report, AnalyzeError> {
    if curve.is_some() && params != ["volume_fraction"] {
        return Err(AnalyzeError::Insufficient(format!(
            "a concentration curve can be drawn only beside a sweep over the volume fraction alone, not over {}",
            params.join(", ")
        )));
    }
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

    // plots: SVG, and the PNG rendered from that SVG
    let label = |r: &RunData| figures::run_label(r, study, x_scale);
    let mut plots = figures::sweep_plots(runs, params, &optimum, x_label, x_scale);
    // far-field plots of the run nearest the optimum, when it has them
    let nearest = match &optimum {
        Ok(o) => runs
            .iter()
            .min_by(|a, b| (a.x - o.x_opt).abs().total_cmp(&(b.x - o.x_opt).abs())),
        Err(_) => best,
    };
    let far_field = match nearest {
        Some(r) => read_far_field(&r.dir)?.map(|f| (r, f)),
        None => None,
    };
    if let Some((r, f)) = &far_field {
        plots.extend(figures::far_field_figures(r, f));
    }
    if let Some((points, curve_optimum)) = curve {
        let fig = CurveFigure {
            curve: points.clone(),
            curve_optimum: *curve_optimum,
            sweep: runs
                .iter()
                .map(|r| RgbdPoint {
                    volume_fraction: r.x,
                    rgbd: [CENTER_R, CENTER_G, CENTER_B, CENTER_D].map(|m| m(&r.metrics)),
                    ess: f64::NAN,
                })
                .collect(),
            sweep_optimum: optimum.as_ref().ok().map(optimum_mark),
        };
        // beside the sweep's own R, G, B, d plot
        plots.insert(1, ("curve", figures::Figure::Plot(curve_plot(&fig))));
    }
    let mut figures_out = Vec::new();
    for (name, fig) in &plots {
        let svg = fig.to_svg();
        let png = super::plot::font::svg_to_png(&svg, PNG_SCALE)?;
        put(
            &format!("{name}.svg"),
            svg.clone().into_bytes(),
            &mut written,
        )?;
        put(&format!("{name}.png"), png.clone(), &mut written)?;
        figures_out.push((name.to_string(), fig.caption(), png));
    }

    // montage
    let montage_png = match figures::montage(runs, &label, if study { "run" } else { x_label })? {
        Some(png) => {
            put("montage.png", png.clone(), &mut written)?;
            Some(png)
        }
        None => None,
    };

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
    let summary = if study {
        study_summary(params, best, &surface, d_pm)
    } else {
        sweep_summary(param, runs, &optimum, d_pm)
    };
    table += &summary;

    // report.html: the table, the optimum, the plots and the montage in one page
    let page = html::Page {
        params,
        runs,
        x_scale,
        summary: &summary,
        figures: &figures_out,
        montage: montage_png.as_deref(),
        far_field_run: far_field.as_ref().map(|(r, _)| r.name.as_str()),
    };
    put("report.html", html::page(&page).into_bytes(), &mut written)?;
    Ok(Report {
        table,
        optimum,
        written,
    })
}

/// The table's lines after the runs for a sweep over one parameter: the
/// optimum of d and its notes.
fn sweep_summary(
    param: &str,
    runs: &[RunData],
    optimum: &Result<Optimum, String>,
    d_pm: impl Fn(&RunData) -> String,
) -> String {
    let mut t = String::new();
    match optimum {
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
            t += &format!(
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
                t += &format!(
                    "note: the minimum lies at the end of the runs ({param} = {}): the true optimum may be beyond it; extend the sweep\n",
                    numfmt::sig4(o.x_opt)
                );
            }
            if o.dof == 0 {
                t += "note: 3 runs determine the fits exactly: the error covers the noise, not the model; add runs around the optimum\n";
            }
        }
        Err(e) => t += &format!("no optimum: {e}\n"),
    }
    t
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
