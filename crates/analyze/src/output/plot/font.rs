//! The report's one font and its one rasteriser: every figure is an SVG
//! document with its text as `<text>` in [`FONT_FAMILY`], and its PNG is
//! that same SVG rendered by resvg with the font embedded in the binary
//! (`crates/analyze/fonts/DejaVuSans.ttf`, licence beside it), so no system
//! font is needed and the PNG shows exactly the SVG's text.

use resvg::tiny_skia;
use resvg::usvg;
use skrifa::instance::{LocationRef, Size};
use skrifa::{FontRef, MetadataProvider};

use crate::AnalyzeError;

/// DejaVu Sans 2.37 (Bitstream Vera licence, see `fonts/DejaVuSans-LICENSE.txt`).
pub static FONT: &[u8] = include_bytes!("../../../fonts/DejaVuSans.ttf");

/// The family the SVGs name (a browser without it falls back to sans-serif).
pub const FONT_FAMILY: &str = "DejaVu Sans, sans-serif";

/// The width in pixels of `text` set in [`FONT`] at `size_px`: the sum of
/// the glyphs' advance widths (no kerning, which DejaVu applies sparingly;
/// callers keep a few pixels of slack).
pub fn text_width(text: &str, size_px: f64) -> f64 {
    let Ok(font) = FontRef::new(FONT) else {
        return 0.6 * size_px * text.chars().count() as f64;
    };
    let charmap = font.charmap();
    let metrics = font.glyph_metrics(Size::new(size_px as f32), LocationRef::default());
    text.chars()
        .map(|c| {
            charmap
                .map(c)
                .and_then(|g| metrics.advance_width(g))
                .map_or(0.6 * size_px, f64::from)
        })
        .sum()
}

/// Every text of every figure is set in the one embedded face.
struct EmbeddedFace;

impl usvg::FontResolver for EmbeddedFace {
    fn select_font(&self, _font: &usvg::Font) -> Option<usvg::FontKey> {
        Some(usvg::FontKey(0))
    }
    fn select_fallback(
        &self,
        _c: char,
        _font: &usvg::Font,
        _used: &[usvg::FontKey],
    ) -> Option<usvg::FontKey> {
        None
    }
    fn load(&self, _key: usvg::FontKey) -> Option<usvg::FontData> {
        Some(usvg::FontData::new(FONT, 0))
    }
}

fn render_err(e: impl std::fmt::Display) -> AnalyzeError {
    AnalyzeError::Io {
        path: "<svg>".into(),
        msg: format!("cannot render the figure: {e}"),
    }
}

/// Renders an SVG document at `scale` device pixels per SVG pixel onto
/// `base` (8-bit RGB of the scaled size, e.g. image tiles under labels) or
/// onto white; returns (width, height, RGB8 pixels).
pub fn rasterise(
    svg: &str,
    scale: f64,
    base: Option<&[u8]>,
) -> Result<(usize, usize, Vec<u8>), AnalyzeError> {
    let opt = usvg::Options {
        font_family: "DejaVu Sans".into(),
        ..Default::default()
    };
    let resolvers = usvg::Resolvers {
        font: &EmbeddedFace,
        ..Default::default()
    };
    let tree = usvg::Tree::from_str(svg, &opt, &resolvers).map_err(render_err)?;
    let size = tree.size();
    let (w, h) = (
        (size.width() as f64 * scale).round() as u32,
        (size.height() as f64 * scale).round() as u32,
    );
    let mut pixmap = tiny_skia::Pixmap::new(w, h).ok_or_else(|| render_err("empty size"))?;
    match base {
        Some(rgb) if rgb.len() == (w * h * 3) as usize => {
            for (dst, src) in pixmap.data_mut().chunks_mut(4).zip(rgb.chunks(3)) {
                dst[..3].copy_from_slice(src);
                dst[3] = 255;
            }
        }
        Some(_) => return Err(render_err("the base image has the wrong size")),
        None => pixmap.fill(tiny_skia::Color::WHITE),
    }
    resvg::render(
        &tree,
        tiny_skia::Transform::from_scale(scale as f32, scale as f32),
        &mut pixmap.as_mut(),
    );
    // Opaque throughout (white or the base below), so premultiplied = straight.
    let rgb = pixmap
        .data()
        .chunks(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    Ok((w as usize, h as usize, rgb))
}

/// An SVG document → PNG bytes at `scale` (2 for sharp figures on
/// high-density screens).
pub fn svg_to_png(svg: &str, scale: f64) -> Result<Vec<u8>, AnalyzeError> {
    let (w, h, rgb) = rasterise(svg, scale, None)?;
    super::super::png::png_bytes(&rgb, w, h)
}

/// Text for an SVG text node or attribute.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
