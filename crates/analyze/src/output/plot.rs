//! Line/marker plots with error bars for `stokes report`, drawn twice from
//! one description: as SVG text and as a PNG raster (our own small
//! rasteriser and a 5 × 7 pixel font, so no plotting crate is needed).

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    /// A polyline through the points.
    Line,
    /// A marker at each point.
    Markers,
    /// A polyline with a marker at each point.
    LineMarkers,
}

/// One data series: points (x, y, optional ±error in y).
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub name: String,
    /// RGB colour.
    pub color: [u8; 3],
    /// How the series is drawn.
    pub style: Style,
    /// (x, y, optional ±error in y), in data units.
    pub points: Vec<(f64, f64, Option<f64>)>,
}

/// A 2-D plot.
#[derive(Debug, Clone)]
pub struct Plot {
    /// Title above the plot.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// The series, drawn in order.
    pub series: Vec<Series>,
    /// Fixed ranges, else from the data (with 5 % margins).
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range, else from the data.
    pub y_range: Option<(f64, f64)>,
    /// Equal scale on both axes (chromaticity diagrams).
    pub equal_aspect: bool,
}

/// Width of a plot, pixels (PNG) and user units (SVG).
pub const WIDTH: usize = 720;
/// Height of a plot, pixels (PNG) and user units (SVG).
pub const HEIGHT: usize = 480;
const ML: f64 = 80.0;
const MR: f64 = 150.0;
const MT: f64 = 40.0;
const MB: f64 = 60.0;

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

fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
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
        v.push(if t.abs() < 1e-12 * step { 0.0 } else { t });
        t += step;
    }
    v
}

fn fmt_tick(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.').to_string();
        if s == "-0" {
            "0".into()
        } else {
            s
        }
    }
}

struct Frame {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    left: f64,
    right: f64,
    top: f64,
    bottom: f64,
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        self.left + (x - self.x0) / (self.x1 - self.x0) * (self.right - self.left)
    }
    fn py(&self, y: f64) -> f64 {
        self.bottom - (y - self.y0) / (self.y1 - self.y0) * (self.bottom - self.top)
    }
}

impl Plot {
    fn frame(&self) -> Frame {
        let pts = self
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite());
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for p in pts {
            let e = p.2.filter(|e| e.is_finite()).unwrap_or(0.0);
            x0 = x0.min(p.0);
            x1 = x1.max(p.0);
            y0 = y0.min(p.1 - e);
            y1 = y1.max(p.1 + e);
        }
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        let pad = |a: f64, b: f64| {
            let d = if b > a {
                0.05 * (b - a)
            } else {
                0.5 * a.abs().max(1e-12)
            };
            (a - d, b + d)
        };
        let (mut x0, mut x1) = self.x_range.unwrap_or_else(|| pad(x0, x1));
        let (mut y0, mut y1) = self.y_range.unwrap_or_else(|| pad(y0, y1));
        let (left, right, top, bottom) = (ML, WIDTH as f64 - MR, MT, HEIGHT as f64 - MB);
        if self.equal_aspect {
            let sx = (x1 - x0) / (right - left);
            let sy = (y1 - y0) / (bottom - top);
            let s = sx.max(sy);
            let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
            x0 = cx - 0.5 * s * (right - left);
            x1 = cx + 0.5 * s * (right - left);
            y0 = cy - 0.5 * s * (bottom - top);
            y1 = cy + 0.5 * s * (bottom - top);
        }
        Frame {
            x0,
            x1,
            y0,
            y1,
            left,
            right,
            top,
            bottom,
        }
    }

    /// The plot as an SVG document.
    pub fn to_svg(&self) -> String {
        let f = self.frame();
        let esc = |s: &str| {
            s.replace('&', "&amp;")
                .replace('<', "&lt;")
                .replace('>', "&gt;")
        };
        let hex = |c: [u8; 3]| format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2]);
        let mut s = format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{WIDTH}\" height=\"{HEIGHT}\" viewBox=\"0 0 {WIDTH} {HEIGHT}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
        );
        s += &format!(
            "<text x=\"{}\" y=\"24\" text-anchor=\"middle\" font-size=\"15\">{}</text>\n",
            (f.left + f.right) / 2.0,
            esc(&self.title)
        );
        s += &format!(
            "<clipPath id=\"c\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath>\n",
            f.left,
            f.top,
            f.right - f.left,
            f.bottom - f.top
        );
        for t in nice_ticks(f.x0, f.x1, 8) {
            let x = f.px(t);
            s += &format!("<line x1=\"{x:.1}\" y1=\"{:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#e0e0e0\"/>\n", f.top, f.bottom);
            s += &format!(
                "<text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>\n",
                f.bottom + 16.0,
                fmt_tick(t)
            );
        }
        for t in nice_ticks(f.y0, f.y1, 6) {
            let y = f.py(t);
            s += &format!("<line x1=\"{:.1}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#e0e0e0\"/>\n", f.left, f.right);
            s += &format!(
                "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>\n",
                f.left - 6.0,
                y + 4.0,
                fmt_tick(t)
            );
        }
        s += &format!(
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"black\"/>\n",
            f.left,
            f.top,
            f.right - f.left,
            f.bottom - f.top
        );
        s += &format!(
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n",
            (f.left + f.right) / 2.0,
            HEIGHT as f64 - 18.0,
            esc(&self.x_label)
        );
        s += &format!(
            "<text x=\"18\" y=\"{0}\" text-anchor=\"middle\" transform=\"rotate(-90 18 {0})\">{1}</text>\n",
            (f.top + f.bottom) / 2.0,
            esc(&self.y_label)
        );
        s += "<g clip-path=\"url(#c)\">\n";
        for se in &self.series {
            let col = hex(se.color);
            let pts: Vec<_> = se
                .points
                .iter()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            if matches!(se.style, Style::Line | Style::LineMarkers) && pts.len() > 1 {
                let d: Vec<String> = pts
                    .iter()
                    .map(|p| format!("{:.2},{:.2}", f.px(p.0), f.py(p.1)))
                    .collect();
                s += &format!("<polyline fill=\"none\" stroke=\"{col}\" stroke-width=\"1.6\" points=\"{}\"/>\n", d.join(" "));
            }
            for p in &pts {
                let (x, y) = (f.px(p.0), f.py(p.1));
                if let Some(e) = p.2.filter(|e| e.is_finite() && *e > 0.0) {
                    let (ya, yb) = (f.py(p.1 - e), f.py(p.1 + e));
                    s += &format!("<path d=\"M{x:.2},{ya:.2}V{yb:.2}M{:.2},{ya:.2}h8M{:.2},{yb:.2}h8\" stroke=\"{col}\" fill=\"none\"/>\n", x - 4.0, x - 4.0);
                }
                if matches!(se.style, Style::Markers | Style::LineMarkers) {
                    s += &format!(
                        "<circle cx=\"{x:.2}\" cy=\"{y:.2}\" r=\"3.5\" fill=\"{col}\"/>\n"
                    );
                }
            }
        }
        s += "</g>\n";
        for (i, se) in self
            .series
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.name.is_empty())
        {
            let y = f.top + 10.0 + 16.0 * i as f64;
            s += &format!(
                "<line x1=\"{:.1}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"{}\" stroke-width=\"3\"/><text x=\"{:.1}\" y=\"{:.1}\">{}</text>\n",
                f.right + 10.0,
                f.right + 28.0,
                hex(se.color),
                f.right + 34.0,
                y + 4.0,
                esc(&se.name)
            );
        }
        s += "</svg>\n";
        s
    }

    /// The plot as 8-bit RGB pixels (WIDTH × HEIGHT).
    pub fn to_rgb8(&self) -> Vec<u8> {
        let f = self.frame();
        let mut c = Canvas::new(WIDTH, HEIGHT);
        c.text(
            (f.left + f.right) / 2.0,
            6.0,
            &self.title,
            [0, 0, 0],
            2,
            Anchor::Middle,
        );
        for t in nice_ticks(f.x0, f.x1, 8) {
            let x = f.px(t);
            c.line(x, f.top, x, f.bottom, [224, 224, 224], 1.0);
            c.text(
                x,
                f.bottom + 8.0,
                &fmt_tick(t),
                [0, 0, 0],
                1,
                Anchor::Middle,
            );
        }
        for t in nice_ticks(f.y0, f.y1, 6) {
            let y = f.py(t);
            c.line(f.left, y, f.right, y, [224, 224, 224], 1.0);
            c.text(
                f.left - 6.0,
                y - 3.0,
                &fmt_tick(t),
                [0, 0, 0],
                1,
                Anchor::End,
            );
        }
        for (a, b, cc, d) in [
            (f.left, f.top, f.right, f.top),
            (f.left, f.bottom, f.right, f.bottom),
            (f.left, f.top, f.left, f.bottom),
            (f.right, f.top, f.right, f.bottom),
        ] {
            c.line(a, b, cc, d, [0, 0, 0], 1.0);
        }
        c.text(
            (f.left + f.right) / 2.0,
            HEIGHT as f64 - 26.0,
            &self.x_label,
            [0, 0, 0],
            1,
            Anchor::Middle,
        );
        c.text(
            8.0,
            f.top - 12.0,
            &self.y_label,
            [0, 0, 0],
            1,
            Anchor::Start,
        );
        c.clip = Some((f.left, f.top, f.right, f.bottom));
        for se in &self.series {
            let pts: Vec<_> = se
                .points
                .iter()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            if matches!(se.style, Style::Line | Style::LineMarkers) {
                for w in pts.windows(2) {
                    c.line(
                        f.px(w[0].0),
                        f.py(w[0].1),
                        f.px(w[1].0),
                        f.py(w[1].1),
                        se.color,
                        1.6,
                    );
                }
            }
            for p in &pts {
                let (x, y) = (f.px(p.0), f.py(p.1));
                if let Some(e) = p.2.filter(|e| e.is_finite() && *e > 0.0) {
                    let (ya, yb) = (f.py(p.1 - e), f.py(p.1 + e));
                    c.line(x, ya, x, yb, se.color, 1.0);
                    c.line(x - 4.0, ya, x + 4.0, ya, se.color, 1.0);
                    c.line(x - 4.0, yb, x + 4.0, yb, se.color, 1.0);
                }
                if matches!(se.style, Style::Markers | Style::LineMarkers) {
                    c.disk(x, y, 3.5, se.color);
                }
            }
        }
        c.clip = None;
        for (i, se) in self
            .series
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.name.is_empty())
        {
            let y = f.top + 10.0 + 16.0 * i as f64;
            c.line(f.right + 10.0, y, f.right + 28.0, y, se.color, 3.0);
            c.text(
                f.right + 34.0,
                y - 3.0,
                &se.name,
                [0, 0, 0],
                1,
                Anchor::Start,
            );
        }
        c.pixels
    }
}

/// Horizontal anchor of a text: where `x` is on it.
#[derive(Clone, Copy)]
pub enum Anchor {
    /// `x` is the text's left end.
    Start,
    /// `x` is the text's middle.
    Middle,
    /// `x` is the text's right end.
    End,
}

/// An RGB raster with anti-aliased-enough thick lines, disks and a 5 × 7 font.
pub struct Canvas {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// RGB bytes, row-major from the top, 3 per pixel (`width × height × 3`).
    pub pixels: Vec<u8>,
    /// Drawing is clipped to (left, top, right, bottom) in pixels when set.
    pub clip: Option<(f64, f64, f64, f64)>,
}

impl Canvas {
    /// A white canvas without clipping.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            pixels: vec![255; width * height * 3],
            clip: None,
        }
    }

    fn blend(&mut self, x: i64, y: i64, c: [u8; 3], a: f64) {
        if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height || a <= 0.0 {
            return;
        }
        if let Some((l, t, r, b)) = self.clip {
            if (x as f64) < l || (x as f64) > r || (y as f64) < t || (y as f64) > b {
                return;
            }
        }
        let i = (y as usize * self.width + x as usize) * 3;
        let a = a.min(1.0);
        for k in 0..3 {
            self.pixels[i + k] =
                (self.pixels[i + k] as f64 * (1.0 - a) + c[k] as f64 * a).round() as u8;
        }
    }

    /// A line of width `w` pixels (coverage by distance to the segment).
    pub fn line(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: [u8; 3], w: f64) {
        let (minx, maxx) = (x0.min(x1) - w - 1.0, x0.max(x1) + w + 1.0);
        let (miny, maxy) = (y0.min(y1) - w - 1.0, y0.max(y1) + w + 1.0);
        let (dx, dy) = (x1 - x0, y1 - y0);
        let len2 = dx * dx + dy * dy;
        for y in miny.floor() as i64..=maxy.ceil() as i64 {
            for x in minx.floor() as i64..=maxx.ceil() as i64 {
                let (px, py) = (x as f64, y as f64);
                let t = if len2 > 0.0 {
                    (((px - x0) * dx + (py - y0) * dy) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let d = ((px - x0 - t * dx).powi(2) + (py - y0 - t * dy).powi(2)).sqrt();
                self.blend(x, y, c, 0.5 * w + 0.5 - d);
            }
        }
    }

    /// A filled disk of radius `r` pixels centred at (cx, cy).
    pub fn disk(&mut self, cx: f64, cy: f64, r: f64, c: [u8; 3]) {
        for y in (cy - r - 1.0).floor() as i64..=(cy + r + 1.0).ceil() as i64 {
            for x in (cx - r - 1.0).floor() as i64..=(cx + r + 1.0).ceil() as i64 {
                let d = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)).sqrt();
                self.blend(x, y, c, r + 0.5 - d);
            }
        }
    }

    /// A filled `w × h` rectangle with its top-left pixel at (x, y), cut at the canvas edge (no
    /// clip, no blending).
    pub fn fill_rect(&mut self, x: usize, y: usize, w: usize, h: usize, c: [u8; 3]) {
        for yy in y..(y + h).min(self.height) {
            for xx in x..(x + w).min(self.width) {
                let i = (yy * self.width + xx) * 3;
                self.pixels[i..i + 3].copy_from_slice(&c);
            }
        }
    }

    /// Text in the 5 × 7 font, `scale` pixels per font pixel; `y` is the top.
    pub fn text(&mut self, x: f64, y: f64, s: &str, c: [u8; 3], scale: usize, anchor: Anchor) {
        let adv = 6 * scale;
        let w = (s.chars().count() * adv) as f64;
        let x0 = match anchor {
            Anchor::Start => x,
            Anchor::Middle => x - w / 2.0,
            Anchor::End => x - w,
        };
        for (i, ch) in s.chars().enumerate() {
            let g = glyph(ch);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) != 0 {
                        for sy in 0..scale {
                            for sx in 0..scale {
                                let px = x0 as i64 + (i * adv + col * scale + sx) as i64;
                                let py = y as i64 + (row * scale + sy) as i64;
                                self.blend(px, py, c, 1.0);
                            }
                        }
                    }
                }
            }
        }
    }
}

/// 5 × 7 glyphs, one byte per row, bit 4 = leftmost column (our own design).
fn glyph(c: char) -> [u8; 7] {
    match c.to_ascii_uppercase() {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        '.' => [0, 0, 0, 0, 0, 0x0C, 0x0C],
        ',' => [0, 0, 0, 0, 0x0C, 0x04, 0x08],
        '-' => [0, 0, 0, 0x1F, 0, 0, 0],
        '+' => [0, 0x04, 0x04, 0x1F, 0x04, 0x04, 0],
        '%' => [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        '/' => [0, 0x01, 0x02, 0x04, 0x08, 0x10, 0],
        '=' => [0, 0, 0x1F, 0, 0x1F, 0, 0],
        ':' => [0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0],
        ';' => [0, 0x0C, 0x0C, 0, 0x0C, 0x04, 0x08],
        '\'' | '′' => [0x04, 0x04, 0x08, 0, 0, 0, 0],
        '_' => [0, 0, 0, 0, 0, 0, 0x1F],
        '±' => [0x04, 0x04, 0x1F, 0x04, 0x04, 0, 0x1F],
        ' ' => [0; 7],
        _ => [0x1F, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1F],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svg_and_raster_draw_the_same_plot() {
        let p = Plot {
            title: "d vs concentration".into(),
            x_label: "volume fraction (%)".into(),
            y_label: "d".into(),
            series: vec![Series {
                name: "d".into(),
                color: [200, 0, 0],
                style: Style::LineMarkers,
                points: vec![
                    (0.0, 1.0, Some(0.1)),
                    (10.0, 0.2, None),
                    (20.0, 0.5, Some(0.05)),
                ],
            }],
            x_range: None,
            y_range: None,
            equal_aspect: false,
        };
        let svg = p.to_svg();
        assert!(
            svg.starts_with("<svg")
                && svg.contains("<polyline")
                && svg.matches("<circle").count() == 3
        );
        let px = p.to_rgb8();
        assert_eq!(px.len(), WIDTH * HEIGHT * 3);
        // Some pixels carry the series colour.
        assert!(px.chunks(3).any(|c| c[0] > 150 && c[1] < 60 && c[2] < 60));
        let t = nice_ticks(0.0, 1.0, 5);
        assert_eq!(t.len(), 6);
        assert!(
            t.iter()
                .enumerate()
                .all(|(i, v)| (v - 0.2 * i as f64).abs() < 1e-12),
            "{t:?}"
        );
    }
}
