//! Plots for `stokes report`: line/marker plots with error bars ([`Plot`])
//! (among them the concentration curve, [`curve::curve_plot`]) and polar
//! intensity plots ([`polar::PolarPlot`]), each drawn once, as an
//! SVG document with its text as text; the PNG is that SVG rendered by
//! resvg with the embedded font ([`font`]). The margins are computed from
//! the text's advance widths, so tick labels, axis titles and legends are
//! never cut off.

pub mod curve;
pub mod font;
pub mod polar;
#[cfg(test)]
mod tests;

use font::{escape, text_width, FONT_FAMILY};

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    /// A solid line through the points.
    Line,
    /// Markers only, no line.
    Markers,
    /// A solid line with markers.
    LineMarkers,
    /// A dashed line (fits, reference curves).
    Dashed,
    /// A solid line with small dots at the points (a dense curve).
    LineDots,
    /// Hollow markers with error bars, no line (points to compare with a line).
    OpenMarkers,
    /// The band y ± error, filled faintly; no line, no markers.
    Band,
}

/// One data series: points (x, y, optional ±error in y).
#[derive(Debug, Clone)]
pub struct Series {
    /// The legend's label.
    pub name: String,
    /// RGB colour.
    pub color: [u8; 3],
    /// How it is drawn.
    pub style: Style,
    /// (x, y, ± error in y) in the axes' units.
    pub points: Vec<(f64, f64, Option<f64>)>,
    /// Drawn against the right-hand axis ([`Plot::y2_label`]).
    pub right_axis: bool,
}

impl Series {
    /// A series on the left axis, drawn as `style` in `color`.
    pub fn new(
        name: impl Into<String>,
        color: [u8; 3],
        style: Style,
        points: Vec<(f64, f64, Option<f64>)>,
    ) -> Self {
        Self {
            name: name.into(),
            color,
            style,
            points,
            right_axis: false,
        }
    }
}

/// A 2-D plot.
#[derive(Debug, Clone)]
pub struct Plot {
    /// Title above the plot.
    pub title: String,
    /// Axis titles, with their units: `wavelength (nm)`.
    pub x_label: String,
    /// The left axis's title, with its unit.
    pub y_label: String,
    /// The series, drawn and listed in the legend in this order.
    pub series: Vec<Series>,
    /// Fixed ranges, else from the data (with 5 % margins).
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range (left axis).
    pub y_range: Option<(f64, f64)>,
    /// Equal scale on both axes (chromaticity diagrams).
    pub equal_aspect: bool,
    /// A right-hand axis for the series with `right_axis` (its title).
    pub y2_label: Option<String>,
}

impl Plot {
    /// An empty plot with these titles, ranges from the data, no right axis.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            x_range: None,
            y_range: None,
            equal_aspect: false,
            y2_label: None,
        }
    }
}

/// The plot area in SVG pixels (the canvas grows around it to fit the text).
pub const FRAME_WIDTH: f64 = 560.0;
/// Height of the plot area in SVG pixels.
pub const FRAME_HEIGHT: f64 = 360.0;
/// Text sizes in SVG pixels.
pub const TEXT_PX: f64 = 13.0;
/// Size of the title text in SVG pixels.
pub const TITLE_PX: f64 = 15.0;
/// Space around everything.
const PAD: f64 = 12.0;
const LEGEND_ROW: f64 = 19.0;
const LEGEND_SWATCH: f64 = 26.0;

/// A palette of distinguishable colours (for runs).
pub fn palette(i: usize, n: usize) -> [u8; 3] {
    // From blue through green to red, like increasing concentration.
    let t = if n <= 1 {
        0.0
    } else {
        i as f64 / (n - 1) as f64
    };
    let h = (1.0 - t) * 240.0;
    let (c, x) = (0.85, 0.85 * (1.0 - ((h / 60.0) % 2.0 - 1.0).abs()));
    let (r, g, b) = match (h / 60.0) as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        _ => (x, 0.0, c),
    };
    [(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8]
}

pub(crate) fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// Round tick values covering [lo, hi], about `target` of them.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(hi > lo) {
        return vec![lo];
    }
    let raw = (hi - lo) / target as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut v = Vec::new();
    while t <= hi + 1e-9 * step {
        v.push(if t.abs() < 1e-9 * step { 0.0 } else { t });
        t += step;
    }
    v
}

/// A tick label: short decimals, exponent form outside 10⁻³ … 10⁵, a true
/// minus sign.
pub fn fmt_tick(v: f64) -> String {
    let a = v.abs();
    let s = if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.').to_string();
        if s == "-0" {
            "0".into()
        } else {
            s
        }
    };
    s.replace('-', "\u{2212}")
}

/// An SVG `<text>` element.
pub(crate) fn svg_text(x: f64, y: f64, anchor: &str, size: f64, extra: &str, text: &str) -> String {
    format!(
        "<text x=\"{x:.1}\" y=\"{y:.1}\" text-anchor=\"{anchor}\" font-size=\"{size}\"{extra}>{}</text>\n",
        escape(text)
    )
}

/// The SVG document's opening with its size and white background.
pub(crate) fn svg_open(width: f64, height: f64) -> String {
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width:.0}\" height=\"{height:.0}\" viewBox=\"0 0 {width:.0} {height:.0}\" font-family=\"{FONT_FAMILY}\" font-size=\"{TEXT_PX}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    )
}

struct Axis {
    lo: f64,
    hi: f64,
    ticks: Vec<f64>,
}

fn data_range<'a>(
    points: impl Iterator<Item = &'a (f64, f64, Option<f64>)>,
    x: bool,
) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in points.filter(|p| p.0.is_finite() && p.1.is_finite()) {
        let e = if x {
            0.0
        } else {
            p.2.filter(|e| e.is_finite()).unwrap_or(0.0)
        };
        let v = if x { p.0 } else { p.1 };
        lo = lo.min(v - e);
        hi = hi.max(v + e);
    }
    lo.is_finite().then_some((lo, hi))
}

fn padded((a, b): (f64, f64)) -> (f64, f64) {
    let d = if b > a {
        0.05 * (b - a)
    } else {
        0.5 * a.abs().max(1e-12)
    };
    (a - d, b + d)
}

fn axis((lo, hi): (f64, f64), target: usize) -> Axis {
    Axis {
        lo,
        hi,
        ticks: nice_ticks(lo, hi, target),
    }
}

/// Where everything goes, from the data and the text widths.
struct Layout {
    x: Axis,
    y: Axis,
    y2: Option<Axis>,
    left: f64,
    top: f64,
    width: f64,
    height: f64,
}

impl Layout {
    fn right(&self) -> f64 {
        self.left + FRAME_WIDTH
    }
    fn bottom(&self) -> f64 {
        self.top + FRAME_HEIGHT
    }
    fn px(&self, x: f64) -> f64 {
        self.left + (x - self.x.lo) / (self.x.hi - self.x.lo) * FRAME_WIDTH
    }
    fn py(&self, y: f64, right_axis: bool) -> f64 {
        let a = match (&self.y2, right_axis) {
            (Some(a), true) => a,
            _ => &self.y,
        };
        self.bottom() - (y - a.lo) / (a.hi - a.lo) * FRAME_HEIGHT
    }
}

fn widest(labels: impl Iterator<Item = String>, size: f64) -> f64 {
    labels.map(|s| text_width(&s, size)).fold(0.0, f64::max)
}

impl Plot {
    fn layout(&self) -> Layout {
        let left_pts = || {
            self.series
                .iter()
                .filter(|s| !s.right_axis)
                .flat_map(|s| s.points.iter())
        };
        let right_pts = || {
            self.series
                .iter()
                .filter(|s| s.right_axis)
                .flat_map(|s| s.points.iter())
        };
        let all = || self.series.iter().flat_map(|s| s.points.iter());
        let (mut x0, mut x1) = self
            .x_range
            .unwrap_or_else(|| padded(data_range(all(), true).unwrap_or((0.0, 1.0))));
        let (mut y0, mut y1) = self
            .y_range
            .unwrap_or_else(|| padded(data_range(left_pts(), false).unwrap_or((0.0, 1.0))));
        if self.equal_aspect {
            let s = ((x1 - x0) / FRAME_WIDTH).max((y1 - y0) / FRAME_HEIGHT);
            let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
            (x0, x1) = (cx - 0.5 * s * FRAME_WIDTH, cx + 0.5 * s * FRAME_WIDTH);
            (y0, y1) = (cy - 0.5 * s * FRAME_HEIGHT, cy + 0.5 * s * FRAME_HEIGHT);
        }
        let x = axis((x0, x1), 8);
        let y = axis((y0, y1), 6);
        let y2 = self.y2_label.as_ref().map(|_| {
            axis(
                padded(data_range(right_pts(), false).unwrap_or((0.0, 1.0))),
                6,
            )
        });
        let line = 1.25 * TEXT_PX;
        let y_ticks_w = widest(y.ticks.iter().map(|t| fmt_tick(*t)), TEXT_PX);
        let left = PAD + line + 8.0 + y_ticks_w + 6.0;
        let top = PAD + 1.3 * TITLE_PX + 8.0;
        let bottom_margin = 6.0 + line + 8.0 + line + PAD;
        // Right: the last x tick's half width, the right axis, the legend.
        let last_x_tick = x
            .ticks
            .last()
            .map_or(0.0, |t| 0.5 * text_width(&fmt_tick(*t), TEXT_PX));
        let y2_w = y2.as_ref().map_or(0.0, |a| {
            6.0 + widest(a.ticks.iter().map(|t| fmt_tick(*t)), TEXT_PX) + 8.0 + line
        });
        let named: Vec<&Series> = self.series.iter().filter(|s| !s.name.is_empty()).collect();
        let legend_w = if named.is_empty() {
            0.0
        } else {
            14.0 + LEGEND_SWATCH + 6.0 + widest(named.iter().map(|s| s.name.clone()), TEXT_PX) + 4.0
        };
        let right_margin = (y2_w + legend_w).max(last_x_tick) + PAD;
        let mut width = left + FRAME_WIDTH + right_margin;
        let title_w = text_width(&self.title, TITLE_PX) + 2.0 * PAD;
        let mut left = left;
        if title_w > width {
            left += 0.5 * (title_w - width);
            width = title_w;
        }
        let legend_h = top + LEGEND_ROW * named.len() as f64 + PAD;
        let height = (top + FRAME_HEIGHT + bottom_margin).max(legend_h);
        Layout {
            x,
            y,
            y2,
            left,
            top,
            width: width.ceil(),
            height: height.ceil(),
        }
    }

    /// The canvas size in SVG pixels.
    pub fn size(&self) -> (f64, f64) {
        let l = self.layout();
        (l.width, l.height)
    }

    /// The plot as an SVG document.
    pub fn to_svg(&self) -> String {
        let f = self.layout();
        let (left, right, top, bottom) = (f.left, f.right(), f.top, f.bottom());
        let mut s = svg_open(f.width, f.height);
        s += &svg_text(
            0.5 * f.width,
            PAD + TITLE_PX,
            "middle",
            TITLE_PX,
            "",
            &self.title,
        );
        s += &format!(
            "<clipPath id=\"frame\"><rect x=\"{left}\" y=\"{top}\" width=\"{FRAME_WIDTH}\" height=\"{FRAME_HEIGHT}\"/></clipPath>\n"
        );
        for &t in &f.x.ticks {
            let x = f.px(t);
            s += &format!("<line x1=\"{x:.1}\" y1=\"{top:.1}\" x2=\"{x:.1}\" y2=\"{bottom:.1}\" stroke=\"#e4e4e4\"/>\n");
            s += &format!("<line x1=\"{x:.1}\" y1=\"{bottom:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"black\"/>\n", bottom + 4.0);
            s += &svg_text(
                x,
                bottom + 6.0 + TEXT_PX,
                "middle",
                TEXT_PX,
                "",
                &fmt_tick(t),
            );
        }
        for &t in &f.y.ticks {
            let y = f.py(t, false);
            s += &format!("<line x1=\"{left:.1}\" y1=\"{y:.1}\" x2=\"{right:.1}\" y2=\"{y:.1}\" stroke=\"#e4e4e4\"/>\n");
            s += &format!("<line x1=\"{:.1}\" y1=\"{y:.1}\" x2=\"{left:.1}\" y2=\"{y:.1}\" stroke=\"black\"/>\n", left - 4.0);
            s += &svg_text(
                left - 6.0,
                y + 0.36 * TEXT_PX,
                "end",
                TEXT_PX,
                "",
                &fmt_tick(t),
            );
        }
        let mut legend_x = right + 14.0;
        if let (Some(a), Some(label)) = (&f.y2, &self.y2_label) {
            let mut w: f64 = 0.0;
            for &t in &a.ticks {
                let y = f.py(t, true);
                s += &format!("<line x1=\"{right:.1}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"black\"/>\n", right + 4.0);
                s += &svg_text(
                    right + 6.0,
                    y + 0.36 * TEXT_PX,
                    "start",
                    TEXT_PX,
                    "",
                    &fmt_tick(t),
                );
                w = w.max(text_width(&fmt_tick(t), TEXT_PX));
            }
            let x = right + 6.0 + w + 8.0 + TEXT_PX;
            let y = 0.5 * (top + bottom);
            s += &svg_text(
                x,
                y,
                "middle",
                TEXT_PX,
                &format!(" transform=\"rotate(90 {x:.1} {y:.1})\""),
                label,
            );
            legend_x = x + 0.3 * TEXT_PX + 14.0;
        }
        s += &format!("<rect x=\"{left}\" y=\"{top}\" width=\"{FRAME_WIDTH}\" height=\"{FRAME_HEIGHT}\" fill=\"none\" stroke=\"black\"/>\n");
        s += &svg_text(
            0.5 * (left + right),
            bottom + 6.0 + 1.25 * TEXT_PX + 8.0 + TEXT_PX,
            "middle",
            TEXT_PX,
            "",
            &self.x_label,
        );
        let (yx, yy) = (PAD + TEXT_PX, 0.5 * (top + bottom));
        s += &svg_text(
            yx,
            yy,
            "middle",
            TEXT_PX,
            &format!(" transform=\"rotate(-90 {yx:.1} {yy:.1})\""),
            &self.y_label,
        );
        s += "<g clip-path=\"url(#frame)\">\n";
        for se in &self.series {
            s += &format!("<g data-series=\"{}\">\n", escape(&se.name));
            s += &series_svg(se, |x| f.px(x), |y| f.py(y, se.right_axis));
            s += "</g>\n";
        }
        s += "</g>\n";
        for (i, se) in self
            .series
            .iter()
            .filter(|s| !s.name.is_empty())
            .enumerate()
        {
            let y = top + 10.0 + LEGEND_ROW * i as f64;
            s += &legend_entry(se, legend_x, y);
        }
        s += "</svg>\n";
        s
    }

    /// The plot as PNG bytes: [`Plot::to_svg`] rendered at `scale`.
    pub fn to_png(&self, scale: f64) -> Result<Vec<u8>, crate::AnalyzeError> {
        font::svg_to_png(&self.to_svg(), scale)
    }
}

fn stroke_of(se: &Series) -> String {
    let dash = if se.style == Style::Dashed {
        " stroke-dasharray=\"6 4\""
    } else {
        ""
    };
    format!("stroke=\"{}\" stroke-width=\"1.8\"{dash}", hex(se.color))
}

/// A series in pixel coordinates: its line, error bars and markers.
pub(crate) fn series_svg(se: &Series, px: impl Fn(f64) -> f64, py: impl Fn(f64) -> f64) -> String {
    let col = hex(se.color);
    let pts: Vec<_> = se
        .points
        .iter()
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    let mut s = String::new();
    if se.style == Style::Band {
        return band_svg(se, &pts, px, py);
    }
    if !matches!(se.style, Style::Markers | Style::OpenMarkers) && pts.len() > 1 {
        let d: Vec<String> = pts
            .iter()
            .map(|p| format!("{:.2},{:.2}", px(p.0), py(p.1)))
            .collect();
        s += &format!(
            "<polyline fill=\"none\" {} stroke-linejoin=\"round\" points=\"{}\"/>\n",
            stroke_of(se),
            d.join(" ")
        );
    }
    for p in &pts {
        let (x, y) = (px(p.0), py(p.1));
        if let Some(e) = p.2.filter(|e| e.is_finite() && *e > 0.0) {
            let (ya, yb) = (py(p.1 - e), py(p.1 + e));
            s += &format!(
                "<path d=\"M{x:.2},{ya:.2}V{yb:.2}M{:.2},{ya:.2}h8M{:.2},{yb:.2}h8\" stroke=\"{col}\" stroke-width=\"1.2\" fill=\"none\"/>\n",
                x - 4.0,
                x - 4.0
            );
        }
        match se.style {
            Style::Markers | Style::LineMarkers => {
                s += &format!("<circle cx=\"{x:.2}\" cy=\"{y:.2}\" r=\"3.5\" fill=\"{col}\"/>\n")
            }
            Style::LineDots => {
                s += &format!("<circle cx=\"{x:.2}\" cy=\"{y:.2}\" r=\"2\" fill=\"{col}\"/>\n")
            }
            Style::OpenMarkers => {
                s += &format!("<circle cx=\"{x:.2}\" cy=\"{y:.2}\" r=\"4\" fill=\"white\" stroke=\"{col}\" stroke-width=\"1.6\"/>\n")
            }
            _ => {}
        }
    }
    s
}

/// The faint polygon between y − e and y + e of the points (those without
/// an error count as e = 0).
fn band_svg(
    se: &Series,
    pts: &[&(f64, f64, Option<f64>)],
    px: impl Fn(f64) -> f64,
    py: impl Fn(f64) -> f64,
) -> String {
    if pts.len() < 2 {
        return String::new();
    }
    let e = |p: &(f64, f64, Option<f64>)| p.2.filter(|e| e.is_finite()).unwrap_or(0.0);
    let upper = pts.iter().map(|p| (px(p.0), py(p.1 + e(p))));
    let lower = pts.iter().rev().map(|p| (px(p.0), py(p.1 - e(p))));
    let d: Vec<String> = upper
        .chain(lower)
        .map(|(x, y)| format!("{x:.2},{y:.2}"))
        .collect();
    format!(
        "<polygon fill=\"{}\" fill-opacity=\"0.22\" stroke=\"none\" points=\"{}\"/>\n",
        hex(se.color),
        d.join(" ")
    )
}

/// A legend row at (x, y): the series' swatch and name.
pub(crate) fn legend_entry(se: &Series, x: f64, y: f64) -> String {
    let mut s = String::new();
    if se.style == Style::Band {
        s += &format!(
            "<rect x=\"{x:.1}\" y=\"{:.1}\" width=\"{LEGEND_SWATCH}\" height=\"10\" fill=\"{}\" fill-opacity=\"0.22\"/>\n",
            y - 5.0,
            hex(se.color)
        );
    } else if !matches!(se.style, Style::Markers | Style::OpenMarkers) {
        s += &format!(
            "<line x1=\"{x:.1}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" {}/>\n",
            x + LEGEND_SWATCH,
            stroke_of(se)
        );
    }
    let cx = x + 0.5 * LEGEND_SWATCH;
    match se.style {
        Style::Markers | Style::LineMarkers => {
            s += &format!(
                "<circle cx=\"{cx:.1}\" cy=\"{y:.1}\" r=\"3.5\" fill=\"{}\"/>\n",
                hex(se.color)
            )
        }
        Style::LineDots => {
            s += &format!(
                "<circle cx=\"{cx:.1}\" cy=\"{y:.1}\" r=\"2\" fill=\"{}\"/>\n",
                hex(se.color)
            )
        }
        Style::OpenMarkers => {
            s += &format!(
                "<circle cx=\"{cx:.1}\" cy=\"{y:.1}\" r=\"4\" fill=\"white\" stroke=\"{}\" stroke-width=\"1.6\"/>\n",
                hex(se.color)
            )
        }
        _ => {}
    }
    s += &svg_text(
        x + LEGEND_SWATCH + 6.0,
        y + 0.36 * TEXT_PX,
        "start",
        TEXT_PX,
        "",
        &se.name,
    );
    s
}
