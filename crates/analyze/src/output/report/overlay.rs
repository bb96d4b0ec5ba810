//! Reading a curve (`curve.csv` + `curve_optimum.json`) and a sweep
//! (`sweep.csv` + `optimum.json` of `stokes report`) back for the curve
//! plot ([`crate::output::plot::curve`]), by column and key name.

use std::path::{Path, PathBuf};

use super::super::curve::SweepOverlay;
use super::super::io_err;
use super::super::plot::curve::{OptimumMark, RgbdPoint};
use super::runs::read_csv_columns;
use crate::AnalyzeError;

/// `path` itself when it is a file, else `dir/name`; and the optimum file
/// `optimum_name` beside it.
fn data_and_optimum(path: &Path, name: &str, optimum_name: &str) -> (PathBuf, PathBuf) {
    let data = if path.is_dir() {
        path.join(name)
    } else {
        path.to_path_buf()
    };
    let dir = match data.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    (data, dir.join(optimum_name))
}

/// The optimum of an `optimum.json` or `curve_optimum.json` (their `fit`
/// object: `x_opt`, `x_opt_stderr`, `y_opt`, `y_opt_stderr`); None when
/// the file has `"fit": null`. The file must exist and be such a document.
pub fn read_optimum_mark(path: &Path) -> Result<Option<OptimumMark>, AnalyzeError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| io_err(path, format!("cannot read: {e}")))?;
    let doc: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| io_err(path, format!("is not JSON ({e})")))?;
    let Some(fit) = doc.get("fit") else {
        return Err(io_err(
            path,
            "has no `fit` key (not an optimum.json of `stokes report` or a curve_optimum.json)",
        ));
    };
    if fit.is_null() {
        return Ok(None);
    }
    let number = |k: &str| {
        fit.get(k)
            .and_then(serde_json::Value::as_f64)
            .ok_or_else(|| io_err(path, format!("`fit.{k}` is not a number")))
    };
    Ok(Some(OptimumMark {
        volume_fraction: number("x_opt")?,
        volume_fraction_stderr: number("x_opt_stderr")?,
        d: number("y_opt")?,
        d_stderr: number("y_opt_stderr")?,
    }))
}

/// The R, G, B, d columns with their `_stderr` columns, after `x` and
/// before `extra` (if any).
fn rgbd_columns(path: &Path, x: &str, extra: Option<&str>) -> Result<Vec<RgbdPoint>, AnalyzeError> {
    let last = extra.unwrap_or(x);
    let rows = read_csv_columns(
        path,
        [
            x, "R", "R_stderr", "G", "G_stderr", "B", "B_stderr", "d", "d_stderr", last,
        ],
    )?;
    let points: Vec<RgbdPoint> = rows
        .iter()
        .filter(|r| r[0].is_finite())
        .map(|r| RgbdPoint {
            volume_fraction: r[0],
            rgbd: [(r[1], r[2]), (r[3], r[4]), (r[5], r[6]), (r[7], r[8])],
            ess: if extra.is_some() { r[9] } else { f64::NAN },
        })
        .collect();
    if points.is_empty() {
        return Err(io_err(path, format!("has no rows with a `{x}`")));
    }
    Ok(points)
}

/// A curve: `curve.csv` (a directory holding one, or the file) and the
/// optimum of `curve_optimum.json` beside it (None when that file is absent
/// or has no fit).
pub fn read_curve_input(
    path: &Path,
) -> Result<(Vec<RgbdPoint>, Option<OptimumMark>), AnalyzeError> {
    let (csv, opt) = data_and_optimum(path, "curve.csv", "curve_optimum.json");
    let mut points = rgbd_columns(&csv, "volume_fraction", Some("ess"))?;
    points.sort_by(|a, b| a.volume_fraction.total_cmp(&b.volume_fraction));
    let optimum = if opt.is_file() {
        read_optimum_mark(&opt)?
    } else {
        None
    };
    Ok((points, optimum))
}

/// A concentration sweep's report: `sweep.csv` (a directory holding one,
/// or the file; its parameter column must be `volume_fraction`) and the
/// optimum of `optimum.json` beside it (None when absent or without a fit).
pub fn read_sweep_overlay(path: &Path) -> Result<SweepOverlay, AnalyzeError> {
    let (csv, opt) = data_and_optimum(path, "sweep.csv", "optimum.json");
    let points = rgbd_columns(&csv, "volume_fraction", None).map_err(|e| match e {
        AnalyzeError::Io { path, msg } if msg.contains("volume_fraction") => AnalyzeError::Io {
            path,
            msg: format!("{msg}: only a sweep over the volume fraction (`stokes report` without --param) can be drawn beside a concentration curve"),
        },
        e => e,
    })?;
    let optimum = if opt.is_file() {
        read_optimum_mark(&opt)?
    } else {
        None
    };
    Ok(SweepOverlay { points, optimum })
}
