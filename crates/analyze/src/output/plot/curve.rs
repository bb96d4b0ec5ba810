//! The concentration-curve plot (`curve.svg` / `curve.png`): the central
//! zone's R, G, B and d against the volume fraction from a reweighted
//! curve (`curve.csv`), each a line with its ±1 SE band and a dot per
//! point, the effective sample size on the right-hand axis, the curve's
//! optimum of d with its error bars in both directions, and, when given,
//! a direct sweep's runs (hollow markers with ±1 SE) and its optimum on the
//! same axes, so the two can be compared at a glance.
//!
//! R, G and B are shown relative to the largest W = (R + G + B)/3 of all
//! the points drawn (curve and sweep alike, so both share one scale), d as
//! it is (dimensionless), as in `stokes report`'s `rgbd` plot.

use super::{Plot, Series, Style};
use crate::numfmt;

/// One point of R, G, B, d (central zone) against the volume fraction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RgbdPoint {
    /// The volume fraction (a fraction, not %).
    pub volume_fraction: f64,
    /// (value, standard error) of R, G, B (any one unit) and d.
    pub rgbd: [(f64, f64); 4],
    /// The effective sample size (NaN for a direct run).
    pub ess: f64,
}

impl RgbdPoint {
    /// W = (R + G + B)/3.
    fn white(&self) -> f64 {
        (self.rgbd[0].0 + self.rgbd[1].0 + self.rgbd[2].0) / 3.0
    }
}

/// An optimum of d: the volume fraction and d there, each ± its standard error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptimumMark {
    /// The volume fraction (a fraction).
    pub volume_fraction: f64,
    /// Its standard error.
    pub volume_fraction_stderr: f64,
    /// d at the optimum.
    pub d: f64,
    /// Its standard error.
    pub d_stderr: f64,
}

/// What the curve plot shows.
#[derive(Debug, Clone, Default)]
pub struct CurveFigure {
    /// The reweighted curve's points, in increasing volume fraction.
    pub curve: Vec<RgbdPoint>,
    /// The curve's optimum of d.
    pub curve_optimum: Option<OptimumMark>,
    /// A direct sweep's runs (may be empty).
    pub sweep: Vec<RgbdPoint>,
    /// The sweep's optimum of d.
    pub sweep_optimum: Option<OptimumMark>,
}

/// The colours of R, G, B, d.
const COLOURS: [[u8; 3]; 4] = [[220, 30, 30], [30, 150, 30], [30, 60, 220], [0, 0, 0]];
const NAMES: [&str; 4] = ["R", "G", "B", "d"];
/// The x axis's title (the plot shows the volume fraction in %).
pub const CURVE_X_LABEL: &str = "volume fraction of the phosphor (%)";
/// The left axis's title.
pub const CURVE_Y_LABEL: &str = "R, G, B relative to the largest W;  d (dimensionless)";
/// The right axis's title.
pub const CURVE_ESS_LABEL: &str = "effective sample size of the curve (photons)";

/// "x ± e" with x and e in % (a volume fraction given as a fraction).
fn percent_pm(m: &OptimumMark) -> String {
    format!(
        "{} %, d = {}",
        numfmt::pm(100.0 * m.volume_fraction, 100.0 * m.volume_fraction_stderr),
        numfmt::pm(m.d, m.d_stderr)
    )
}

/// The optimum's marker (d ± its error) and its horizontal error bar (the
/// volume fraction ± its error, a line without a legend entry).
fn optimum_series(name: String, color: [u8; 3], style: Style, m: &OptimumMark) -> [Series; 2] {
    let x = 100.0 * m.volume_fraction;
    let xe = 100.0 * m.volume_fraction_stderr;
    let xe = if xe.is_finite() { xe } else { 0.0 };
    [
        Series::new(
            "",
            color,
            Style::Line,
            vec![(x - xe, m.d, None), (x + xe, m.d, None)],
        ),
        Series::new(name, color, style, vec![(x, m.d, Some(m.d_stderr))]),
    ]
}

/// The plot of `f` (see the module docs).
pub fn curve_plot(f: &CurveFigure) -> Plot {
    let wmax = f
        .curve
        .iter()
        .chain(&f.sweep)
        .map(RgbdPoint::white)
        .filter(|w| w.is_finite())
        .fold(0.0, f64::max);
    let rgb_scale = if wmax > 0.0 { 1.0 / wmax } else { 1.0 };
    let scale = |i: usize| if i < 3 { rgb_scale } else { 1.0 };
    let points = |pts: &[RgbdPoint], i: usize| -> Vec<(f64, f64, Option<f64>)> {
        pts.iter()
            .map(|p| {
                let (v, e) = p.rgbd[i];
                (100.0 * p.volume_fraction, v * scale(i), Some(e * scale(i)))
            })
            .collect()
    };
    let title = if f.sweep.is_empty() {
        "concentration curve from reweighted runs: R, G, B and d (±1 SE bands)".to_string()
    } else {
        "concentration curve from reweighted runs (lines, ±1 SE bands) and the direct sweep (circles)"
            .to_string()
    };
    let mut p = Plot::new(title, CURVE_X_LABEL, CURVE_Y_LABEL);
    // Bands first, so that every line and marker is drawn over them.
    for i in 0..4 {
        p.series.push(Series::new(
            "",
            COLOURS[i],
            Style::Band,
            points(&f.curve, i),
        ));
    }
    for i in 0..4 {
        let mut pts = points(&f.curve, i);
        for q in &mut pts {
            q.2 = None;
        }
        p.series.push(Series::new(
            format!("{} (curve)", NAMES[i]),
            COLOURS[i],
            Style::LineDots,
            pts,
        ));
    }
    if !f.sweep.is_empty() {
        for i in 0..4 {
            p.series.push(Series::new(
                format!("{} (direct runs)", NAMES[i]),
                COLOURS[i],
                Style::OpenMarkers,
                points(&f.sweep, i),
            ));
        }
    }
    let ess: Vec<_> = f
        .curve
        .iter()
        .filter(|q| q.ess.is_finite())
        .map(|q| (100.0 * q.volume_fraction, q.ess, None))
        .collect();
    if !ess.is_empty() {
        let mut s = Series::new(
            "effective sample size (right axis)",
            [150, 150, 150],
            Style::Dashed,
            ess,
        );
        s.right_axis = true;
        p.series.push(s);
        p.y2_label = Some(CURVE_ESS_LABEL.into());
    }
    // The sweep's hollow optimum first, so the curve's filled one stays
    // visible where the two coincide.
    if let Some(m) = &f.sweep_optimum {
        p.series.extend(optimum_series(
            format!("optimum of the sweep {}", percent_pm(m)),
            [150, 60, 170],
            Style::OpenMarkers,
            m,
        ));
    }
    if let Some(m) = &f.curve_optimum {
        p.series.extend(optimum_series(
            format!("optimum of the curve {}", percent_pm(m)),
            [230, 120, 0],
            Style::Markers,
            m,
        ));
    }
    p
}

/// The colour over angle along a curve (`curve_angle.svg`): per point the
/// largest Δu′v′ of a θ ring from the mean colour (the yellow ring), a line
/// with its ±1 SE band, and the on-axis intensity (the first θ ring's, cd)
/// on the right-hand axis.
#[derive(Debug, Clone, Default)]
pub struct CurveAngleFigure {
    /// (volume fraction, Δu′v′ max, its standard error).
    pub delta_uv_max: Vec<(f64, f64, f64)>,
    /// (volume fraction, on-axis intensity in cd, its standard error).
    pub on_axis_cd: Vec<(f64, f64, f64)>,
}

/// The plot of `f` (see [`CurveAngleFigure`]).
pub fn curve_angle_plot(f: &CurveAngleFigure) -> Plot {
    let pct = |v: &[(f64, f64, f64)], err: bool| -> Vec<(f64, f64, Option<f64>)> {
        v.iter()
            .filter(|q| q.1.is_finite())
            .map(|&(c, y, e)| (100.0 * c, y, err.then_some(e)))
            .collect()
    };
    let mut p = Plot::new(
        "colour over angle along the curve: the largest Δu′v′ of a θ ring (±1 SE band)",
        CURVE_X_LABEL,
        "largest Δu′v′ of a ring from the mean colour",
    );
    let colour = [200, 140, 0];
    p.series.push(Series::new(
        "",
        colour,
        Style::Band,
        pct(&f.delta_uv_max, true),
    ));
    p.series.push(Series::new(
        "Δu′v′ max (curve)",
        colour,
        Style::LineDots,
        pct(&f.delta_uv_max, false),
    ));
    let on_axis = pct(&f.on_axis_cd, false);
    if !on_axis.is_empty() {
        let mut s = Series::new(
            "on-axis intensity (right axis)",
            [90, 90, 90],
            Style::Dashed,
            on_axis,
        );
        s.right_axis = true;
        p.series.push(s);
        p.y2_label = Some("intensity of the first θ ring (cd)".into());
    }
    p
}
