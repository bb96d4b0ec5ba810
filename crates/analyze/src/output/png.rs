//! PNG images: 8-bit sRGB-encoded RGB. The `image` crate writes no sRGB or
//! gAMA chunk, so the sRGB transfer curve (IEC 61966-2-1) is applied here and
//! viewers show the values as sRGB by convention.

use crate::cie;
use crate::AnalyzeError;

/// Linear-sRGB pixels (row 0 = y = −h, tally order) → 8-bit sRGB, rows
/// flipped so +y is up, normalised so the largest channel value of the image
/// (or `scale`, when given, for images compared on one absolute scale) maps
/// to 255; negative values (out of gamut) are clipped to 0.
pub fn srgb8_normalised(rgb: &[[f64; 3]], width: usize, scale: Option<f64>) -> Vec<u8> {
    let height = rgb.len() / width.max(1);
    let max = scale.unwrap_or_else(|| {
        rgb.iter()
            .flat_map(|c| c.iter().cloned())
            .fold(0.0, f64::max)
    });
    let mut out = Vec::with_capacity(rgb.len() * 3);
    for row in (0..height).rev() {
        for c in &rgb[row * width..(row + 1) * width] {
            for &v in c {
                let l = if max > 0.0 {
                    (v / max).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                out.push((cie::srgb_encode(l) * 255.0).round() as u8);
            }
        }
    }
    out
}

/// Encodes 8-bit RGB rows as PNG bytes.
pub fn png_bytes(rgb8: &[u8], width: usize, height: usize) -> Result<Vec<u8>, AnalyzeError> {
    use image::ImageEncoder;
    let mut buf = Vec::new();
    image::codecs::png::PngEncoder::new(&mut buf)
        .write_image(
            rgb8,
            width as u32,
            height as u32,
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|e| AnalyzeError::Io {
            path: "<png>".into(),
            msg: e.to_string(),
        })?;
    Ok(buf)
}
