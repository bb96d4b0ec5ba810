//! `curve.csv`, `curve_optimum.json` and the plot `curve.svg` /
//! `curve.png` of a reweighted tally (docs/reference.md): the curve's
//! points ([`crate::curve`]), its optimum, laid out like `report`'s
//! `optimum.json`, and R, G, B, d against the volume fraction
//! ([`super::plot::curve`]), with a direct sweep's points when given.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::curve::{Curve, CURVE_COLUMNS};
use crate::fit::Optimum;
use crate::AnalyzeError;

use super::plot::curve::{
    curve_angle_plot, curve_plot, CurveAngleFigure, CurveFigure, OptimumMark, RgbdPoint,
};
use super::{csv_f, io_err};

/// The files [`write_curve`] writes: the data, then the plot.
pub const CURVE_FILES: [&str; 4] = ["curve.csv", "curve_optimum.json", "curve.svg", "curve.png"];
/// The colour over angle per point and its plot, which [`write_curve`]
/// also writes when the runs have a far-field.
pub const CURVE_ANGLE_FILES: [&str; 3] = ["curve_angle.csv", "curve_angle.svg", "curve_angle.png"];

/// The curve plot's PNG: device pixels per SVG pixel (as the report's plots).
pub const CURVE_PNG_SCALE: f64 = 2.0;

/// A direct sweep to draw beside the curve: its runs and its optimum.
#[derive(Debug, Clone, Default)]
pub struct SweepOverlay {
    /// The runs' R, G, B, d.
    pub points: Vec<RgbdPoint>,
    /// The sweep's optimum of d.
    pub optimum: Option<OptimumMark>,
}

/// The curve's points as plotted: R, G, B, d with their errors, the ESS.
pub fn plot_points(c: &Curve) -> Vec<RgbdPoint> {
    c.points
        .iter()
        .map(|p| RgbdPoint {
            volume_fraction: p.volume_fraction,
            rgbd: std::array::from_fn(|i| (p.values[i], p.stderrs[i])),
            ess: p.ess,
        })
        .collect()
}

/// The optimum's volume fraction and d with their errors.
pub fn optimum_mark(o: &Optimum) -> OptimumMark {
    OptimumMark {
        volume_fraction: o.x_opt,
        volume_fraction_stderr: o.x_opt_stderr,
        d: o.y_opt,
        d_stderr: o.y_opt_stderr,
    }
}

/// The curve plot of `c`'s points and optimum beside `sweep`.
pub fn curve_figure(
    c: &Curve,
    optimum: &Result<Optimum, AnalyzeError>,
    sweep: &SweepOverlay,
) -> CurveFigure {
    CurveFigure {
        curve: plot_points(c),
        curve_optimum: optimum.as_ref().ok().map(optimum_mark),
        sweep: sweep.points.clone(),
        sweep_optimum: sweep.optimum,
    }
}

/// `curve.csv`: one row per scale factor, every column of
/// [`CURVE_COLUMNS`] followed by its `_stderr` (0 for the exactly known
/// volume fraction; NaN, written empty, for the ESS), then the scale factor
/// (empty for a point mixed from several runs) and the weighted buckets
/// with their errors; with a reflector cup `bucket.absorbed.reflector`, with
/// a far-field `angle.delta_uv_max` and `angle.duv_max` (each with its
/// error; the rings themselves are in [`curve_angle_csv`]).
pub fn curve_csv(c: &Curve) -> String {
    let mut head: Vec<String> = CURVE_COLUMNS
        .iter()
        .flat_map(|k| [k.to_string(), format!("{k}_stderr")])
        .collect();
    head.push("scale".into());
    for b in tally::Bucket::ALL {
        head.push(format!("bucket.{}", b.key()));
        head.push(format!("bucket.{}_stderr", b.key()));
    }
    // The extras in curve.csv: all but the rings' own values.
    let names = c.extra_names();
    let shown: Vec<usize> = (0..names.len())
        .filter(|&i| !names[i].starts_with("ring"))
        .collect();
    for &i in &shown {
        head.push(names[i].clone());
        head.push(format!("{}_stderr", names[i]));
    }
    let mut s = head.join(",") + "\n";
    for p in &c.points {
        let mut row = vec![csv_f(p.volume_fraction), csv_f(0.0)];
        for (v, e) in p.values.iter().zip(&p.stderrs) {
            row.push(csv_f(*v));
            row.push(csv_f(*e));
        }
        row.push(csv_f(p.ess));
        row.push(String::new());
        row.push(csv_f(p.scale));
        for (v, e) in p.buckets.iter().zip(&p.buckets_stderr) {
            row.push(csv_f(*v));
            row.push(csv_f(*e));
        }
        for &i in &shown {
            row.push(csv_f(p.extra[i]));
            row.push(csv_f(p.extra_stderr[i]));
        }
        s += &(row.join(",") + "\n");
    }
    s
}

/// The colour-over-angle plot's data: `angle.delta_uv_max` and the first
/// ring's intensity per point.
pub fn curve_angle_figure(c: &Curve) -> CurveAngleFigure {
    let names = c.extra_names();
    let find = |n: &str| names.iter().position(|x| x == n);
    let (Some(du), Some(cd)) = (find("angle.delta_uv_max"), find("ring0.intensity_cd")) else {
        return CurveAngleFigure::default();
    };
    let of = |i: usize| {
        c.points
            .iter()
            .map(|p| (p.volume_fraction, p.extra[i], p.extra_stderr[i]))
            .collect()
    };
    CurveAngleFigure {
        delta_uv_max: of(du),
        on_axis_cd: of(cd),
    }
}

/// `curve_angle.csv` (a curve of runs with a far-field): one row per point
/// and θ ring, point-major: `volume_fraction`, `theta_min_deg`,
/// `theta_max_deg`, `included`, then [`crate::farfield::RING_VALUES`] each
/// with its `_stderr`, as `color_over_angle.csv` of a run at that volume
/// fraction. None without a far-field.
pub fn curve_angle_csv(c: &Curve) -> Option<String> {
    let t = c.ring_count()?;
    let first = c.ring_extra_offset();
    let mut head = vec![
        "volume_fraction".to_string(),
        "theta_min_deg".into(),
        "theta_max_deg".into(),
        "included".into(),
    ];
    for k in crate::farfield::RING_VALUES {
        head.push(k.to_string());
        head.push(format!("{k}_stderr"));
    }
    let mut s = head.join(",") + "\n";
    for (ip, p) in c.points.iter().enumerate() {
        for it in 0..t {
            let mut row = vec![
                csv_f(p.volume_fraction),
                csv_f(it as f64 * 180.0 / t as f64),
                csv_f((it + 1) as f64 * 180.0 / t as f64),
                u8::from(c.ring_included(ip, it)).to_string(),
            ];
            for q in 0..7 {
                let i = first + it * 7 + q;
                row.push(csv_f(p.extra[i]));
                row.push(csv_f(p.extra_stderr[i]));
            }
            s += &(row.join(",") + "\n");
        }
    }
    Some(s)
}

/// `curve_optimum.json`: as `optimum.json` of a sweep (`fit` holds the
/// optimum, `error` why there is none).
#[derive(Debug, Serialize)]
struct CurveOptimumDoc {
    param: &'static str,
    objective: &'static str,
    channels: [&'static str; 3],
    /// How the error was obtained (the points share one run's photons).
    stderr_method: &'static str,
    /// c₀ of the run (null for a curve of several runs).
    base_volume_fraction: Option<f64>,
    photons: u64,
    /// A curve of several runs: each run's c₀ and photons.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    runs: Vec<CurveRunDoc>,
    fit: Option<Optimum>,
    error: Option<String>,
}

/// One run of a combined curve in `curve_optimum.json`.
#[derive(Debug, Serialize)]
struct CurveRunDoc {
    base_volume_fraction: f64,
    photons: u64,
}

/// The text of `curve_optimum.json`.
pub fn curve_optimum_json(c: &Curve, optimum: &Result<Optimum, AnalyzeError>) -> String {
    let doc = CurveOptimumDoc {
        param: "volume_fraction",
        objective: "center.d",
        channels: ["center.R", "center.G", "center.B"],
        stderr_method: "jackknife over batch groups",
        base_volume_fraction: (c.runs.len() == 1).then_some(c.base_volume_fraction),
        photons: c.photons,
        runs: if c.runs.len() > 1 {
            c.runs
                .iter()
                .map(|r| CurveRunDoc {
                    base_volume_fraction: r.base_volume_fraction,
                    photons: r.photons,
                })
                .collect()
        } else {
            Vec::new()
        },
        fit: optimum.as_ref().ok().cloned(),
        error: optimum.as_ref().err().map(|e| e.to_string()),
    };
    serde_json::to_string_pretty(&doc).expect("serialise") + "\n"
}

/// Writes [`CURVE_FILES`] into `dir` (all or nothing); the plot shows
/// `sweep`'s points beside the curve (none when it is empty).
pub fn write_curve(
    c: &Curve,
    dir: &Path,
    sweep: &SweepOverlay,
) -> Result<Vec<PathBuf>, AnalyzeError> {
    let optimum = c.optimum();
    let svg = curve_plot(&curve_figure(c, &optimum, sweep)).to_svg();
    let png = super::plot::font::svg_to_png(&svg, CURVE_PNG_SCALE)?;
    let files = vec![
        (dir.join(CURVE_FILES[0]), curve_csv(c).into_bytes()),
        (
            dir.join(CURVE_FILES[1]),
            curve_optimum_json(c, &optimum).into_bytes(),
        ),
        (dir.join(CURVE_FILES[2]), svg.into_bytes()),
        (dir.join(CURVE_FILES[3]), png),
    ];
    let mut files = files;
    if let Some(text) = curve_angle_csv(c) {
        let svg = curve_angle_plot(&curve_angle_figure(c)).to_svg();
        let png = super::plot::font::svg_to_png(&svg, CURVE_PNG_SCALE)?;
        files.push((dir.join(CURVE_ANGLE_FILES[0]), text.into_bytes()));
        files.push((dir.join(CURVE_ANGLE_FILES[1]), svg.into_bytes()));
        files.push((dir.join(CURVE_ANGLE_FILES[2]), png));
    }
    tally::write_atomic_set(&files).map_err(|e| io_err(dir, format!("cannot write: {e}")))?;
    Ok(files.into_iter().map(|(p, _)| p).collect())
}

/// One of the sweep's runs beside the curve's point at its volume fraction.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepComparison {
    /// The volume fraction (a fraction, not %).
    pub volume_fraction: f64,
    /// (curve − sweep) / √(σ_curve² + σ_sweep²) of R, G, B and d.
    pub z: [f64; 4],
}

/// The names of [`SweepComparison::z`]'s entries.
pub const COMPARED: [&str; 4] = ["R", "G", "B", "d"];

/// The sweep's runs that the curve has a point for (same volume fraction
/// within [`crate::curve::SAME_POINT_RTOL`], or both 0), each with the
/// differences of R, G, B and d in units of their combined standard error.
pub fn compare_with_sweep(c: &Curve, sweep: &SweepOverlay) -> Vec<SweepComparison> {
    let tol = crate::curve::SAME_POINT_RTOL;
    sweep
        .points
        .iter()
        .filter_map(|s| {
            let p = c.points.iter().find(|p| {
                (p.volume_fraction - s.volume_fraction).abs()
                    <= tol * p.volume_fraction.abs().max(s.volume_fraction.abs())
            })?;
            let z = std::array::from_fn(|i| {
                let (v, e) = s.rgbd[i];
                (p.values[i] - v) / (p.stderrs[i].powi(2) + e.powi(2)).sqrt()
            });
            Some(SweepComparison {
                volume_fraction: s.volume_fraction,
                z,
            })
        })
        .collect()
}
