//! Reading a capture's file as stored: its raw values per channel and what the file itself says
//! about them (a RAW file's black and white levels and white balance). PNG, TIFF and JPEG through
//! `image`, OpenEXR through `exr`, camera RAW through `raw` (by extension: `RAW_EXTENSIONS`);
//! `radiance` turns the values into relative radiance.

use std::path::Path;

pub use super::stored::{FileLevels, Stored, Values};
use super::Encoding;
use super::{openexr, raw};
use crate::{Error, Result};

/// The file kinds, as `kind_of` tells them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// PNG, TIFF or JPEG: `image` tells them apart by their content.
    Image,
    OpenExr,
    CameraRaw,
}

/// Extensions of the camera RAW formats read through `rawler` (DNG and the vendors').
pub const RAW_EXTENSIONS: [&str; 22] = [
    "dng", "cr2", "cr3", "crw", "nef", "nrw", "arw", "srf", "sr2", "raf", "orf", "rw2", "pef", "srw", "3fr", "iiq",
    "erf", "mef", "mos", "mrw", "kdc", "dcr",
];

pub fn kind_of(path: &Path) -> Kind {
    let ext = path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    if ext == "exr" {
        Kind::OpenExr
    } else if RAW_EXTENSIONS.contains(&ext.as_str()) {
        Kind::CameraRaw
    } else {
        Kind::Image
    }
}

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

/// A reader of a PNG, TIFF or JPEG, by its content. PNGs must be 8- or 16-bit gray or RGB: the
/// decoder would expand others (a palette, 1, 2 or 4 bits, alpha) into values the masks and
/// encodings do not describe.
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
    let reader = image::ImageReader::open(path)
        .map_err(|e| bad(format!("cannot open it: {e}")))?
        .with_guessed_format()
        .map_err(|e| bad(format!("cannot read it: {e}")))?;
    match reader.format() {
        Some(image::ImageFormat::Png | image::ImageFormat::Tiff | image::ImageFormat::Jpeg) => Ok(reader),
        Some(other) => Err(bad(format!(
            "is {other:?}; tson reads PNG, TIFF, JPEG, OpenEXR (.exr) and camera RAW ({})",
            RAW_EXTENSIONS.map(|e| format!(".{e}")).join(", ")
        ))),
        None => Err(bad("is not an image tson reads (PNG, TIFF, JPEG, OpenEXR or camera RAW)".into())),
    }
}

/// What a pixel format of `image` is: (channels, float), or why it is refused.
fn pixel_format(colour: image::ColorType) -> std::result::Result<usize, String> {
    use image::ColorType::*;
    match colour {
        L8 | L16 => Ok(1),
        Rgb8 | Rgb16 | Rgb32F => Ok(3),
        other => {
            Err(format!("has pixel format {other:?}; expected gray or RGB of 8 or 16 bits, or RGB float (no alpha)"))
        }
    }
}

/// (width, height, channels) from the file's header, without decoding its pixels (a RAW file's
/// are binned 2×2: half its active area).
pub fn probe(path: &Path) -> Result<(usize, usize, usize)> {
    if kind_of(path) == Kind::CameraRaw {
        return raw::probe(path);
    }
    describe(path).map(|d| (d.width, d.height, d.channels))
}

/// What a PNG, TIFF, JPEG or OpenEXR file's header says.
#[derive(Clone, Debug, PartialEq)]
pub struct Description {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    /// "8-bit PNG", "16-bit TIFF", "float OpenEXR", …
    pub format: String,
    /// The encoding its values have by default.
    pub encoding: Encoding,
}

/// The header of a file that is not camera RAW (`raw::metadata` describes those).
pub fn describe(path: &Path) -> Result<Description> {
    let bad = |why: String| Error::invalid(path.display().to_string(), why);
    match kind_of(path) {
        Kind::OpenExr => {
            let meta = exr::meta::MetaData::read_from_file(path, false)
                .map_err(|e| bad(format!("cannot read it as OpenEXR: {e}")))?;
            let header = meta.headers.first().ok_or_else(|| bad("cannot read it as OpenEXR: no layer".into()))?;
            Ok(Description {
                width: header.layer_size.width(),
                height: header.layer_size.height(),
                channels: openexr::channel_names(header, path)?.len(),
                format: "float OpenEXR".into(),
                encoding: Encoding::Linear,
            })
        }
        Kind::CameraRaw => Err(bad("is camera RAW".into())),
        Kind::Image => {
            use image::ImageDecoder;
            let reader = open_image(path)?;
            let name = match reader.format() {
                Some(image::ImageFormat::Png) => "PNG",
                Some(image::ImageFormat::Tiff) => "TIFF",
                _ => "JPEG",
            };
            let decoder = reader.into_decoder().map_err(|e| bad(format!("cannot decode it: {e}")))?;
            let (w, h) = decoder.dimensions();
            let colour = decoder.color_type();
            let channels = pixel_format(colour).map_err(bad)?;
            let (depth, encoding) = match colour {
                image::ColorType::L8 | image::ColorType::Rgb8 => ("8-bit", Encoding::Srgb),
                image::ColorType::Rgb32F => ("float", Encoding::Linear),
                _ => ("16-bit", Encoding::Linear),
            };
            Ok(Description {
                width: w as usize,
                height: h as usize,
                channels,
                format: format!("{depth} {name}"),
                encoding,
            })
        }
    }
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

/// Reads the rows `rows` of a file as stored (a band of texel rows fitted on its own). Only an
/// OpenEXR file is read by rows: the chunks (scanline blocks or tiles) that hold them are read and
/// decompressed, no others. PNG, TIFF, JPEG and RAW files are decoded whole and cropped.
pub fn read_rows(path: &Path, saturation: &dyn Fn(&FileLevels) -> f64, rows: std::ops::Range<usize>) -> Result<Stored> {
    match kind_of(path) {
        Kind::OpenExr => openexr::read(path, Some(rows)),
        _ => read(path, saturation)?.rows(rows, path),
    }
}

/// Reads a file's values as stored. `saturation(levels)` is the raw value at which a RAW file's
/// sensels saturate, given what the file records: a binned value is saturated where any of its
/// sensels is.
pub fn read(path: &Path, saturation: &dyn Fn(&FileLevels) -> f64) -> Result<Stored> {
    let bad = |why: String| Error::invalid(path.display().to_string(), why);
    match kind_of(path) {
        Kind::CameraRaw => raw::read(path, saturation),
        Kind::OpenExr => openexr::read(path, None),
        Kind::Image => {
            let img = open_image(path)?.decode().map_err(|e| bad(format!("cannot decode it: {e}")))?;
            let (width, height) = (img.width() as usize, img.height() as usize);
            let channels = pixel_format(img.color()).map_err(bad)?;
            let int = |values: Vec<u16>, levels: usize, bytes: usize| Stored {
                width,
                height,
                first_row: 0,
                file_height: height,
                channels,
                raw_bytes: (values.len() * bytes) as u64,
                values: Values::Int { values, levels },
                format_max: Some((levels - 1) as f64),
                default_encoding: if levels == 256 { Encoding::Srgb } else { Encoding::Linear },
                file_levels: FileLevels::default(),
            };
            let widen = |b: &[u8]| b.iter().map(|&v| v as u16).collect::<Vec<u16>>();
            use image::DynamicImage::*;
            Ok(match img {
                ImageLuma8(b) => int(widen(b.as_raw()), 256, 1),
                ImageRgb8(b) => int(widen(b.as_raw()), 256, 1),
                ImageLuma16(b) => int(b.into_raw(), 65536, 2),
                ImageRgb16(b) => int(b.into_raw(), 65536, 2),
                ImageRgb32F(b) => {
                    let values = b.into_raw();
                    Stored {
                        width,
                        height,
                        first_row: 0,
                        file_height: height,
                        channels,
                        raw_bytes: (values.len() * 4) as u64,
                        values: Values::Float(values),
                        format_max: None,
                        default_encoding: Encoding::Linear,
                        file_levels: FileLevels::default(),
                    }
                }
                other => return Err(bad(pixel_format(other.color()).err().unwrap_or_default())),
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_jpeg_is_read_as_8_bit_srgb() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.jpg");
        let pixels: Vec<u8> = (0..4 * 4 * 3).map(|i| (i * 5) as u8).collect();
        image::RgbImage::from_raw(4, 4, pixels).unwrap().save(&path).unwrap();
        let stored = read(&path, &|_| f64::INFINITY).unwrap();
        assert_eq!((stored.width, stored.height, stored.channels), (4, 4, 3));
        assert_eq!((stored.format_max, stored.default_encoding), (Some(255.0), Encoding::Srgb));
        assert!(matches!(stored.values, Values::Int { levels: 256, .. }));
        let d = describe(&path).unwrap();
        assert_eq!((d.format.as_str(), d.encoding), ("8-bit JPEG", Encoding::Srgb));
    }
}
