//! `curve.csv` and `curve_optimum.json` of a reweighted tally
//! (docs/reference.md): the curve's points ([`crate::curve`]) and its
//! optimum, laid out like `report`'s `optimum.json`.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::curve::{Curve, CURVE_COLUMNS};
use crate::fit::Optimum;
use crate::AnalyzeError;

use super::{csv_f, io_err};

/// The files [`write_curve`] writes.
pub const CURVE_FILES: [&str; 2] = ["curve.csv", "curve_optimum.json"];

/// `curve.csv`: one row per scale factor, every column of
/// [`CURVE_COLUMNS`] followed by its `_stderr` (0 for the exactly known
/// volume fraction; NaN, written empty, for the ESS), then the scale factor
/// (empty for a point mixed from several runs) and the weighted buckets
/// with their errors.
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
        s += &(row.join(",") + "\n");
    }
    s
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

/// Writes [`CURVE_FILES`] into `dir` (all or nothing).
pub fn write_curve(c: &Curve, dir: &Path) -> Result<Vec<PathBuf>, AnalyzeError> {
    let optimum = c.optimum();
    let files = vec![
        (dir.join(CURVE_FILES[0]), curve_csv(c).into_bytes()),
        (
            dir.join(CURVE_FILES[1]),
            curve_optimum_json(c, &optimum).into_bytes(),
        ),
    ];
    tally::write_atomic_set(&files).map_err(|e| io_err(dir, format!("cannot write: {e}")))?;
    Ok(files.into_iter().map(|(p, _)| p).collect())
}
