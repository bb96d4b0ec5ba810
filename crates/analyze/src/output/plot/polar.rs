//! Far-field figures: the polar intensity plot (I against θ on a half-polar
//! or full-polar grid, θ from the package axis) and the colour-over-angle
//! plot (Δu′v′ and optionally CCT against θ). Both take plain per-bin
//! values ([`AngularValue`]), never files.

use super::font::text_width;
use super::{
    fmt_tick, hex, legend_entry, nice_ticks, svg_open, svg_text, Plot, Series, Style, PAD, TEXT_PX,
    TITLE_PX,
};

/// One polar-angle bin's value with its standard error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngularValue {
    /// Lower polar edge (°, from the package axis).
    pub theta_min_deg: f64,
    /// Upper polar edge (°).
    pub theta_max_deg: f64,
    /// The bin's value (in the plot's radial unit).
    pub value: f64,
    /// Standard error of `value`.
    pub stderr: f64,
}

impl From<[f64; 4]> for AngularValue {
    /// `[theta_min_deg, theta_max_deg, value, stderr]`, a CSV row's order.
    fn from([theta_min_deg, theta_max_deg, value, stderr]: [f64; 4]) -> Self {
        Self {
            theta_min_deg,
            theta_max_deg,
            value,
            stderr,
        }
    }
}

impl AngularValue {
    /// Centre of the bin, (θ_min + θ_max)/2 (°).
    pub fn theta_deg(&self) -> f64 {
        0.5 * (self.theta_min_deg + self.theta_max_deg)
    }
    fn usable(&self) -> bool {
        self.theta_min_deg.is_finite() && self.theta_max_deg.is_finite() && self.value.is_finite()
    }
}

/// Which half of the polar diagram a curve is drawn on (θ to the right or
/// to the left of the axis, e.g. the C0 and C180 half-planes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Side {
    /// θ drawn to the right of the axis.
    Right,
    /// θ drawn to the left of the axis.
    Left,
}

/// One curve of a polar plot: a named series of θ bins on one side.
#[derive(Debug, Clone)]
pub struct PolarCurve {
    /// The legend's label.
    pub name: String,
    /// RGB colour.
    pub color: [u8; 3],
    /// The half of the diagram it is drawn on.
    pub side: Side,
    /// Its θ bins.
    pub bins: Vec<AngularValue>,
}

/// A polar plot: θ = 0 up, θ = 90° horizontal; the lower half (θ > 90°)
/// only when some curve has light there (`full_circle`).
#[derive(Debug, Clone)]
pub struct PolarPlot {
    /// Title above the plot.
    pub title: String,
    /// The radial quantity with its unit: `intensity (cd)`.
    pub r_label: String,
    /// The curves, listed in the legend in this order.
    pub curves: Vec<PolarCurve>,
    /// Draw the whole circle (θ to 180°); else the upper half only.
    pub full_circle: bool,
}

/// Radius of the outer ring in SVG pixels.
const RADIUS: f64 = 230.0;

/// I(θ) as a polar plot: `right` (name, bins) on the right half and
/// `left` on the left (the same bins mirrored when `left` is None), each
/// point at its bin's centre with ±1 standard error along the radius. The
/// lower half is drawn when a bin beyond 90° holds more than 2 % of the peak.
pub fn polar_intensity_plot(
    title: &str,
    r_label: &str,
    right: (&str, &[AngularValue]),
    left: Option<(&str, &[AngularValue])>,
) -> PolarPlot {
    let curve = |(name, bins): (&str, &[AngularValue]), side, color| PolarCurve {
        name: name.to_string(),
        color,
        side,
        bins: bins.iter().copied().filter(AngularValue::usable).collect(),
    };
    let mut curves = vec![curve(right, Side::Right, [200, 40, 30])];
    match left {
        Some(l) => curves.push(curve(l, Side::Left, [30, 80, 200])),
        None => curves.push(PolarCurve {
            name: String::new(),
            side: Side::Left,
            ..curves[0].clone()
        }),
    }
    let peak = curves
        .iter()
        .flat_map(|c| c.bins.iter())
        .map(|b| b.value)
        .fold(0.0, f64::max);
    let full_circle = curves
        .iter()
        .flat_map(|c| c.bins.iter())
        .any(|b| b.theta_max_deg > 90.0 + 1e-9 && b.value > 0.02 * peak);
    PolarPlot {
        title: title.into(),
        r_label: r_label.into(),
        curves,
        full_circle,
    }
}

impl PolarPlot {
    /// The plot as an SVG document.
    pub fn to_svg(&self) -> String {
        let peak = self
            .curves
            .iter()
            .flat_map(|c| c.bins.iter())
            .filter(|b| self.full_circle || b.theta_deg() <= 90.0)
            .map(|b| b.value + b.stderr.max(0.0))
            .fold(0.0, f64::max);
        let peak = if peak > 0.0 { peak } else { 1.0 };
        // Round rings, the outermost at or beyond the peak.
        let mut rings: Vec<f64> = nice_ticks(0.0, peak, 4);
        let step = rings.get(1).copied().unwrap_or(peak);
        while rings.last().is_some_and(|r| *r < peak * (1.0 - 1e-12)) {
            rings.push(rings.last().copied().unwrap_or(0.0) + step);
        }
        rings.retain(|r| *r > 0.0);
        let r_max = rings.last().copied().unwrap_or(peak);
        let angle_label_w = text_width("180°", TEXT_PX) + 8.0;
        let top = PAD + 1.3 * TITLE_PX + 10.0 + 1.25 * TEXT_PX + angle_label_w.min(24.0);
        let named: Vec<&PolarCurve> = self.curves.iter().filter(|c| !c.name.is_empty()).collect();
        let legend_h = (1.25 * TEXT_PX + 6.0) * named.len() as f64;
        let cx = PAD + angle_label_w + RADIUS;
        let cy = top + RADIUS;
        // A full circle has the 180° label below it: the caption goes under that.
        let bottom_extent = if self.full_circle {
            RADIUS + 10.0 + 1.2 * TEXT_PX
        } else {
            0.0
        };
        let height = cy + bottom_extent + 1.3 * TEXT_PX + 14.0 + legend_h + PAD;
        let width = (2.0 * (PAD + angle_label_w + RADIUS))
            .max(text_width(&self.title, TITLE_PX) + 2.0 * PAD)
            .max(
                named
                    .iter()
                    .map(|c| cx - RADIUS + 40.0 + text_width(&c.name, TEXT_PX) + PAD)
                    .fold(0.0, f64::max),
            );
        let to_xy = |theta_deg: f64, r: f64, side: Side| {
            let t = theta_deg.to_radians();
            let sgn = if side == Side::Right { 1.0 } else { -1.0 };
            let rr = r / r_max * RADIUS;
            (cx + sgn * rr * t.sin(), cy - rr * t.cos())
        };
        let theta_end = if self.full_circle { 180.0 } else { 90.0 };
        let mut s = svg_open(width, height);
        s += &svg_text(
            0.5 * width,
            PAD + TITLE_PX,
            "middle",
            TITLE_PX,
            "",
            &self.title,
        );
        // rings
        for &r in &rings {
            let rr = r / r_max * RADIUS;
            if self.full_circle {
                s += &format!("<circle cx=\"{cx:.1}\" cy=\"{cy:.1}\" r=\"{rr:.1}\" fill=\"none\" stroke=\"#d8d8d8\"/>\n");
            } else {
                s += &format!(
                    "<path d=\"M{:.1},{cy:.1}A{rr:.1},{rr:.1} 0 0 1 {:.1},{cy:.1}\" fill=\"none\" stroke=\"#d8d8d8\"/>\n",
                    cx - rr,
                    cx + rr
                );
            }
        }
        // spokes and angle labels, every 15° (labelled every 30°)
        let mut a = 0.0;
        while a <= theta_end + 1e-9 {
            for side in [Side::Right, Side::Left] {
                if a == 0.0 && side == Side::Left || a == 180.0 && side == Side::Left {
                    continue;
                }
                let (x, y) = to_xy(a, r_max, side);
                let major = (a as i64) % 30 == 0;
                let stroke = if major { "#c4c4c4" } else { "#e8e8e8" };
                s += &format!("<line x1=\"{cx:.1}\" y1=\"{cy:.1}\" x2=\"{x:.1}\" y2=\"{y:.1}\" stroke=\"{stroke}\"/>\n");
                if major {
                    let (lx, ly) = to_xy(a, r_max * (1.0 + 10.0 / RADIUS), side);
                    let anchor = if a == 0.0 || a == 180.0 {
                        "middle"
                    } else if side == Side::Right {
                        "start"
                    } else {
                        "end"
                    };
                    let dy = if a < 45.0 {
                        -2.0
                    } else if a > 135.0 {
                        TEXT_PX
                    } else {
                        0.36 * TEXT_PX
                    };
                    s += &svg_text(lx, ly + dy, anchor, TEXT_PX, "", &format!("{a:.0}°"));
                }
            }
            a += 15.0;
        }
        // ring values along the axis, just right of it
        for &r in &rings {
            let rr = r / r_max * RADIUS;
            s += &svg_text(
                cx + 4.0,
                cy - rr - 3.0,
                "start",
                0.85 * TEXT_PX,
                " fill=\"#555\"",
                &fmt_tick(r),
            );
        }
        s += &svg_text(
            cx,
            cy + bottom_extent + 1.25 * TEXT_PX + 6.0,
            "middle",
            TEXT_PX,
            "",
            &format!(
                "{} against polar angle θ from the package axis",
                self.r_label
            ),
        );
        // curves: radial error bars, markers and the line through the bin centres
        for c in &self.curves {
            let col = hex(c.color);
            let shown: Vec<&AngularValue> = c
                .bins
                .iter()
                .filter(|b| b.theta_deg() <= theta_end)
                .collect();
            let pts: Vec<String> = shown
                .iter()
                .map(|b| {
                    let (x, y) = to_xy(b.theta_deg(), b.value.max(0.0), c.side);
                    format!("{x:.2},{y:.2}")
                })
                .collect();
            if pts.len() > 1 {
                s += &format!(
                    "<polyline fill=\"none\" stroke=\"{col}\" stroke-width=\"1.8\" stroke-linejoin=\"round\" points=\"{}\"/>\n",
                    pts.join(" ")
                );
            }
            for b in &shown {
                let t = b.theta_deg();
                if b.stderr.is_finite() && b.stderr > 0.0 {
                    let (x0, y0) = to_xy(t, (b.value - b.stderr).max(0.0), c.side);
                    let (x1, y1) = to_xy(t, b.value + b.stderr, c.side);
                    s += &format!("<line x1=\"{x0:.2}\" y1=\"{y0:.2}\" x2=\"{x1:.2}\" y2=\"{y1:.2}\" stroke=\"{col}\" stroke-width=\"1.2\"/>\n");
                }
                let (x, y) = to_xy(t, b.value.max(0.0), c.side);
                s += &format!("<circle cx=\"{x:.2}\" cy=\"{y:.2}\" r=\"2.6\" fill=\"{col}\"/>\n");
            }
        }
        let legend_top = cy + bottom_extent + 1.3 * TEXT_PX + 14.0 + 0.6 * TEXT_PX;
        for (i, c) in named.iter().enumerate() {
            let se = Series::new(c.name.clone(), c.color, Style::LineMarkers, Vec::new());
            s += &legend_entry(
                &se,
                cx - RADIUS,
                legend_top + (1.25 * TEXT_PX + 6.0) * i as f64,
            );
        }
        s += "</svg>\n";
        s
    }

    /// The plot as PNG bytes: [`PolarPlot::to_svg`] rendered at `scale`.
    pub fn to_png(&self, scale: f64) -> Result<Vec<u8>, crate::AnalyzeError> {
        super::font::svg_to_png(&self.to_svg(), scale)
    }
}

/// Colour over angle: Δu′v′ (from the flux-weighted mean chromaticity)
/// against θ with ±1 standard error, and the CCT on the right-hand axis
/// when given.
pub fn color_over_angle_plot(delta_uv: &[AngularValue], cct_k: Option<&[AngularValue]>) -> Plot {
    let points = |bins: &[AngularValue]| {
        bins.iter()
            .filter(|b| b.usable())
            .map(|b| (b.theta_deg(), b.value, Some(b.stderr)))
            .collect::<Vec<_>>()
    };
    let mut plot = Plot::new(
        "colour over angle",
        "polar angle θ from the package axis (°)",
        "Δu′v′ from the flux-weighted mean (dimensionless)",
    );
    plot.series.push(Series::new(
        "Δu′v′",
        [30, 80, 200],
        Style::LineMarkers,
        points(delta_uv),
    ));
    if let Some(cct) = cct_k {
        let mut se = Series::new("CCT", [210, 110, 0], Style::LineMarkers, points(cct));
        se.right_axis = true;
        plot.series.push(se);
        plot.y2_label = Some("CCT (K)".into());
    }
    let theta_hi = delta_uv
        .iter()
        .chain(cct_k.unwrap_or(&[]))
        .filter(|b| b.usable())
        .map(|b| b.theta_max_deg)
        .fold(0.0, f64::max);
    plot.x_range = Some((0.0, if theta_hi > 0.0 { theta_hi } else { 90.0 }));
    // From 0 (or below, where an error bar reaches), to the top of the bars.
    let bars = || {
        delta_uv
            .iter()
            .filter(|b| b.usable())
            .map(|b| (b.value - b.stderr.max(0.0), b.value + b.stderr.max(0.0)))
    };
    let du_lo = bars().map(|b| b.0).fold(0.0, f64::min);
    let du_hi = bars().map(|b| b.1).fold(0.0, f64::max);
    let span = if du_hi > du_lo { du_hi - du_lo } else { 0.01 };
    plot.y_range = Some((du_lo - 0.04 * span, du_lo + 1.08 * span));
    plot
}
