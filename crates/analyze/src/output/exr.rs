//! `image.exr`: the top face as an OpenEXR spectral image.
//!
//! # Format
//! One scan-line layer (no layer name), `pixels` × `pixels`, 32-bit float,
//! ZIP16 compression, +y up (row 0 of the file is the top row, y = +h):
//! - spectral channels `S0.<λ>nm` in the layout of Fichet, Pacanowski and
//!   Wilkie, "An OpenEXR Layout for Spectral Images", JCGT 10(3), 2021:
//!   λ with six decimals and a **comma** as decimal separator
//!   (`S0.550,000000nm`); `S0` = emissive, Stokes component 0. Values are
//!   **per-nm** spectral radiance in W·m⁻²·sr⁻¹·nm⁻¹ (the hemispherical mean
//!   radiance, see [`crate::image`]); the header says
//!   `spectralLayoutVersion` = "1.0" and `emissiveUnits` = "W.m^-2.sr^-1"
//!   (the exact string the reference library expects; "per nm" is the
//!   layout's convention for emissive channels).
//! - `R`, `G`, `B`: linear sRGB and `X`, `Y`, `Z`: CIE 1931 XYZ with Y the
//!   luminance in cd/m² (see [`crate::image`]).
//! - extra text attributes: `wavelengthsNm` (the bin centres, ASCII),
//!   `pixelSizeMm` and `stokesUnits`.
//!
//! The exr crate sorts channels by name bytes (`S0.1000…` sorts before
//! `S0.380…`), so readers must parse λ from the name.

use exr::prelude::*;

use crate::image::TopImage;

/// The channel name of wavelength λ (nm) in the spectral layout.
pub fn spectral_channel_name(lambda_nm: f64) -> String {
    format!("S0.{:.6}nm", lambda_nm)
        .replace('.', ",")
        .replacen("S0,", "S0.", 1)
}

/// Parses λ (nm) back from a spectral channel name, None if it is not one.
pub fn parse_spectral_channel(name: &str) -> Option<f64> {
    let rest = name.strip_prefix("S0.")?.strip_suffix("nm")?;
    rest.replace(',', ".").parse().ok()
}

/// The spectral EXR of a top image, as bytes.
pub fn spectral_exr_bytes(img: &TopImage) -> std::result::Result<Vec<u8>, String> {
    let p = img.pixels;
    let n = img.wavelengths_nm.len();
    // EXR rows run top to bottom: file row r is tally row p − 1 − r.
    let flip = |r: usize, c: usize| (p - 1 - r) * p + c;
    let mut channels = Vec::with_capacity(n + 6);
    for (k, &l) in img.wavelengths_nm.iter().enumerate() {
        let mut v = Vec::with_capacity(p * p);
        for r in 0..p {
            for c in 0..p {
                v.push(img.spectral[flip(r, c) * n + k]);
            }
        }
        channels.push(AnyChannel::new(
            spectral_channel_name(l).as_str(),
            FlatSamples::F32(v),
        ));
    }
    for (name, src, i) in [
        ("R", &img.rgb, 0),
        ("G", &img.rgb, 1),
        ("B", &img.rgb, 2),
        ("X", &img.xyz, 0),
        ("Y", &img.xyz, 1),
        ("Z", &img.xyz, 2),
    ] {
        let mut v = Vec::with_capacity(p * p);
        for r in 0..p {
            for c in 0..p {
                v.push(src[flip(r, c)][i] as f32);
            }
        }
        channels.push(AnyChannel::new(name, FlatSamples::F32(v)));
    }
    let mut attrs = LayerAttributes::default();
    let mut text = |k: &str, v: String| {
        attrs
            .other
            .insert(Text::from(k), AttributeValue::Text(Text::from(v.as_str())));
    };
    text("spectralLayoutVersion", "1.0".into());
    text("emissiveUnits", "W.m^-2.sr^-1".into());
    text("stokesUnits", "S0 channels: spectral radiance per nm, W.m^-2.sr^-1.nm^-1 (hemispherical mean); XYZ: Y = luminance cd.m^-2; RGB: linear sRGB of XYZ".into());
    text(
        "wavelengthsNm",
        img.wavelengths_nm
            .iter()
            .map(|l| format!("{l}"))
            .collect::<Vec<_>>()
            .join(" "),
    );
    text(
        "pixelSizeMm",
        format!(
            "{} {}",
            2.0 * img.half_extent_mm[0] / p as f64,
            2.0 * img.half_extent_mm[1] / p as f64
        ),
    );
    let encoding = Encoding {
        compression: Compression::ZIP16,
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    let layer = Layer::new((p, p), attrs, encoding, AnyChannels::sort(channels.into()));
    let image = Image::from_layer(layer);
    let mut buf = std::io::Cursor::new(Vec::new());
    image
        .write()
        .to_buffered(&mut buf)
        .map_err(|e| e.to_string())?;
    Ok(buf.into_inner())
}

/// Reads the R, G, B channels of an EXR written by [`spectral_exr_bytes`]
/// back into tally row order (row 0 = y = −h). Returns (pixels, rgb).
pub fn read_rgb(path: &std::path::Path) -> std::result::Result<(usize, Vec<[f64; 3]>), String> {
    // The exr crate allocates what the header promises: refuse absurd sizes
    // first (2^28 samples, above any tally image of 2^27 cells plus R, G, B).
    let meta = exr::meta::MetaData::read_from_file(path, false).map_err(|e| e.to_string())?;
    for h in meta.headers.iter() {
        let samples = h
            .layer_size
            .0
            .checked_mul(h.layer_size.1)
            .and_then(|n| n.checked_mul(h.channels.list.len()));
        if samples.is_none_or(|n| n > 1 << 28) {
            return Err(format!(
                "image of {}x{} pixels and {} channels is too large for a tally image",
                h.layer_size.0,
                h.layer_size.1,
                h.channels.list.len()
            ));
        }
    }
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| e.to_string())?;
    let layer = &image.layer_data;
    let size = layer.size;
    if size.0 != size.1 {
        return Err(format!("image is {}x{}, expected square", size.0, size.1));
    }
    let p = size.0;
    let get = |name: &str| -> std::result::Result<Vec<f32>, String> {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .map(|c| c.sample_data.values_as_f32().collect())
            .ok_or_else(|| format!("no `{name}` channel"))
    };
    let (r, g, b) = (get("R")?, get("G")?, get("B")?);
    if [&r, &g, &b].iter().any(|c| c.len() != p * p) {
        return Err(format!(
            "R, G, B do not hold {p}x{p} samples each (subsampled channels?)"
        ));
    }
    let mut rgb = vec![[0.0; 3]; p * p];
    for row in 0..p {
        for c in 0..p {
            let i = row * p + c;
            rgb[(p - 1 - row) * p + c] = [r[i] as f64, g[i] as f64, b[i] as f64];
        }
    }
    Ok((p, rgb))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_names_use_a_comma() {
        assert_eq!(spectral_channel_name(550.0), "S0.550,000000nm");
        assert_eq!(spectral_channel_name(382.5), "S0.382,500000nm");
        assert_eq!(parse_spectral_channel("S0.382,500000nm"), Some(382.5));
        assert_eq!(parse_spectral_channel("R"), None);
    }
}
