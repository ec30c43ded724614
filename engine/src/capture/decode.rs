//! Decoding a capture's image into linear radiance with its per-channel mask.

use std::path::Path;

use super::rectify::Plane;
use super::{Encoding, ImageEntry};
use crate::{Error, Result};

/// A PNG's bit depth and colour type from its header (IHDR), where the file is a PNG.
fn png_header(path: &Path) -> Result<Option<(u8, u8)>> {
    use std::io::Read;
    let mut head = [0u8; 26];
    let mut file = std::fs::File::open(path)
        .map_err(|e| Error::invalid(path.display().to_string(), format!("cannot open it: {e}")))?;
    let n = file.read(&mut head).unwrap_or(0);
    if n < 26 || head[..8] != *b"\x89PNG\r\n\x1a\n" || head[12..16] != *b"IHDR" {
        return Ok(None);
    }
    Ok(Some((head[24], head[25])))
}

/// A reader of a PNG (or any format `image` knows by its content). PNGs must be 8- or 16-bit
/// gray or RGB: the decoder would expand others (a palette, 1, 2 or 4 bits, alpha) into values
/// the masks and encodings do not describe.
fn open_image(path: &Path) -> Result<image::ImageReader<std::io::BufReader<std::fs::File>>> {
    let bad = |why: String| Error::invalid(path.display().to_string(), why);
    if let Some((depth, colour)) = png_header(path)? {
        let kind = match colour {
            0 => "gray",
            2 => "RGB",
            3 => "palette (indexed colour)",
            4 => "gray with alpha",
            6 => "RGB with alpha",
            _ => "an unknown colour type",
        };
        if !(matches!(colour, 0 | 2) && matches!(depth, 8 | 16)) {
            return Err(bad(format!(
                "is a {depth}-bit {kind} PNG; tson reads 8- or 16-bit gray or RGB PNGs (convert it, e.g. to 16-bit RGB)"
            )));
        }
    }
    image::ImageReader::open(path)
        .map_err(|e| bad(format!("cannot open it: {e}")))?
        .with_guessed_format()
        .map_err(|e| bad(format!("cannot read it: {e}")))
}

/// (width, height, channels) from the file's header, without decoding its pixels.
pub fn probe(path: &Path) -> Result<(usize, usize, usize)> {
    let bad = |why: String| Error::invalid(path.display().to_string(), why);
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr")) {
        let meta = exr::meta::MetaData::read_from_file(path, false)
            .map_err(|e| bad(format!("cannot read it as OpenEXR: {e}")))?;
        let header = meta.headers.first().ok_or_else(|| bad("cannot read it as OpenEXR: no layer".into()))?;
        return Ok((header.layer_size.width(), header.layer_size.height(), 3));
    }
    use image::ImageDecoder;
    let decoder = open_image(path)?.into_decoder().map_err(|e| bad(format!("cannot decode it: {e}")))?;
    let (w, h) = decoder.dimensions();
    let channels = match decoder.color_type() {
        image::ColorType::L8 | image::ColorType::L16 => 1,
        image::ColorType::Rgb8 | image::ColorType::Rgb16 => 3,
        other => return Err(bad(format!("has pixel format {other:?}; expected gray or RGB (8 or 16 bits, no alpha)"))),
    };
    Ok((w as usize, h as usize, channels))
}

/// sRGB's electro-optical transfer function (IEC 61966-2-1).
pub fn srgb_to_linear(v: f64) -> f64 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// The inverse of `srgb_to_linear`.
pub fn linear_to_srgb(v: f64) -> f64 {
    if v <= 0.0031308 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// What a raw value means, once per possible raw value of an integer format (a lookup table):
/// its linear value divided by the exposure, +∞ where saturated, −∞ where black.
fn raw_to_linear(raw: f64, max: Option<f64>, im: &ImageEntry, encoding: Encoding, exposure: f64) -> f32 {
    if max.is_some_and(|m| raw >= m) || im.saturation.is_some_and(|s| raw >= s) {
        return f32::INFINITY;
    }
    if im.black.is_some_and(|b| raw <= b) {
        return f32::NEG_INFINITY;
    }
    let normalized = raw / max.unwrap_or(1.0);
    let linear = match encoding {
        Encoding::Srgb => srgb_to_linear(normalized),
        Encoding::Linear => normalized,
    };
    let v = (linear / exposure) as f32;
    if v.is_finite() {
        v
    } else {
        f32::NAN
    }
}

/// Decodes an image into interleaved linear values / exposure; a masked value is +∞ (saturated:
/// at the format's maximum or the image's `saturation`), −∞ (at or below its `black` level) or NaN
/// (not a number to begin with).
pub fn decode(path: &Path, im: &ImageEntry) -> Result<Plane> {
    let bad = |why: String| Error::invalid(path.display().to_string(), why);
    let is_exr = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    let exposure = im.exposure.unwrap_or(1.0);
    if is_exr {
        let image = exr::prelude::read_first_rgba_layer_from_file(
            path,
            |res, _| (res.width(), vec![[0f32; 3]; res.width() * res.height()]),
            |(w, px), pos, (r, g, b, _a): (f32, f32, f32, f32)| px[pos.y() * *w + pos.x()] = [r, g, b],
        )
        .map_err(|e| bad(format!("cannot read it as OpenEXR: {e}")))?;
        let size = image.layer_data.size;
        let encoding = im.encoding.unwrap_or(Encoding::Linear);
        let values = image
            .layer_data
            .channel_data
            .pixels
            .1
            .iter()
            .flatten()
            .map(|&v| raw_to_linear(f64::from(v), None, im, encoding, exposure))
            .collect();
        let raw_bytes = (size.width() * size.height() * 3 * 4) as u64;
        return Ok(Plane { width: size.width(), height: size.height(), channels: 3, values, raw_bytes });
    }
    let img = open_image(path)?.decode().map_err(|e| bad(format!("cannot decode it: {e}")))?;
    let (width, height) = (img.width() as usize, img.height() as usize);
    // Integer pixels through a table of every raw value's meaning: one lookup per value.
    let through = |raw: &[u16], levels: usize, channels: usize, default: Encoding| {
        let raw_bytes = (raw.len() * if levels > 256 { 2 } else { 1 }) as u64;
        let encoding = im.encoding.unwrap_or(default);
        let max = (levels - 1) as f64;
        let table: Vec<f32> = (0..levels).map(|v| raw_to_linear(v as f64, Some(max), im, encoding, exposure)).collect();
        Plane { width, height, channels, values: raw.iter().map(|&v| table[v as usize]).collect(), raw_bytes }
    };
    let widen = |b: &[u8]| b.iter().map(|&v| v as u16).collect::<Vec<u16>>();
    use image::DynamicImage::*;
    Ok(match img {
        ImageLuma8(b) => through(&widen(b.as_raw()), 256, 1, Encoding::Srgb),
        ImageRgb8(b) => through(&widen(b.as_raw()), 256, 3, Encoding::Srgb),
        ImageLuma16(b) => through(b.as_raw(), 65536, 1, Encoding::Linear),
        ImageRgb16(b) => through(b.as_raw(), 65536, 3, Encoding::Linear),
        other => {
            return Err(bad(format!(
                "has pixel format {:?}; expected gray or RGB (8 or 16 bits, no alpha)",
                other.color()
            )))
        }
    })
}
