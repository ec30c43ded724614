//! Camera RAW files (DNG and the vendors' formats) through `rawler`: the sensor's linear values
//! with the file's own black and white levels and as-shot white balance.
//!
//! A Bayer mosaic is **binned 2×2**, not demosaiced: each 2×2 cell of the active area (one red,
//! two green, one blue sensel) becomes one RGB pixel — red, the mean of the two greens, blue. A fit
//! needs each value to be a measurement of one point of the sample under one capture, with its
//! mask exact: binning is a plain average of the sensels of one colour (linear, no interpolation
//! across edges, no colour from neighbours), and a pixel is saturated exactly where one of its own
//! sensels is, where a demosaic would spread a clipped sensel into its unclipped neighbours. The
//! cost is half the resolution per axis, which the texel grid (coarser than the sensor in any
//! real rig) does not miss. Other mosaics (X-Trans, four-colour) are refused; linear (already
//! demosaiced) DNGs are read as RGB and monochrome ones as gray.
//!
//! Pixels are as stored: the file's orientation tag is not applied.

use std::path::Path;

use rawler::rawimage::{RawImage, RawImageData, RawPhotometricInterpretation};

use super::stored::{FileLevels, Stored, Values};
use super::Encoding;
use crate::{Error, Result};

fn bad(path: &Path, why: impl std::fmt::Display) -> Error {
    Error::invalid(path.display().to_string(), why.to_string())
}

fn open(path: &Path, dummy: bool) -> Result<RawImage> {
    let source = rawler::rawsource::RawSource::new(path).map_err(|e| bad(path, format!("cannot open it: {e}")))?;
    rawler::global_loader()
        .decode(&source, &rawler::decoders::RawDecodeParams::default(), dummy)
        .map_err(|e| bad(path, format!("cannot read it as camera RAW: {e}")))
}

/// How the sensor's samples make pixels.
enum Layout {
    /// A 2×2 Bayer mosaic; `colour[dy][dx]` of the cell at the active area's origin (0 R, 1 G, 2 B).
    Bayer { colour: [[usize; 2]; 2] },
    /// One sample per pixel (monochrome) or three (linear DNG).
    Pixels { channels: usize },
}

/// The active area: (left, top, width, height) in sensor pixels.
fn active_area(image: &RawImage) -> (usize, usize, usize, usize) {
    match &image.active_area {
        Some(r) if r.p.x + r.d.w <= image.width && r.p.y + r.d.h <= image.height && r.d.w > 0 && r.d.h > 0 => {
            (r.p.x, r.p.y, r.d.w, r.d.h)
        }
        _ => (0, 0, image.width, image.height),
    }
}

fn layout(path: &Path, image: &RawImage) -> Result<Layout> {
    match &image.photometric {
        RawPhotometricInterpretation::Cfa(config) if image.cpp == 1 => {
            let cfa = &config.cfa;
            let (left, top, _, _) = active_area(image);
            let colour = [0, 1].map(|dy| [0, 1].map(|dx| cfa.color_at(top + dy, left + dx)));
            let mut sorted: Vec<usize> = colour.iter().flatten().copied().collect();
            sorted.sort();
            if cfa.width != 2 || cfa.height != 2 || sorted != [0, 1, 1, 2] {
                return Err(bad(
                    path,
                    format!(
                        "has a {}×{} colour filter array `{}`; tson bins 2×2 Bayer mosaics (one red, two green, one \
                         blue sensel): convert the file to a linear TIFF",
                        cfa.width, cfa.height, cfa.name
                    ),
                ));
            }
            Ok(Layout::Bayer { colour })
        }
        RawPhotometricInterpretation::Cfa(_) => {
            Err(bad(path, format!("has a colour filter array with {} samples per pixel", image.cpp)))
        }
        _ if matches!(image.cpp, 1 | 3) => Ok(Layout::Pixels { channels: image.cpp }),
        _ => Err(bad(path, format!("has {} samples per pixel; tson reads 1 (gray) or 3 (RGB)", image.cpp))),
    }
}

/// The black level at sensor position (x, y) and sample s: the file's pattern repeats from the
/// active area's origin.
fn black_at(image: &RawImage, x: usize, y: usize, s: usize) -> f64 {
    let b = &image.blacklevel;
    if b.levels.is_empty() || b.width == 0 || b.height == 0 {
        return 0.0;
    }
    let (left, top, _, _) = active_area(image);
    let at = (((y - top) % b.height) * b.width + (x - left) % b.width) * b.cpp.max(1) + s % b.cpp.max(1);
    b.levels.get(at).map_or(0.0, |r| f64::from(r.as_f32()))
}

/// What the file records: the black level per output channel (the mean over the sensels of that
/// colour in one mosaic cell), the white level (the lowest of the file's), the as-shot white balance.
fn file_levels(image: &RawImage, layout: &Layout) -> FileLevels {
    let (left, top, _, _) = active_area(image);
    let black = match layout {
        Layout::Bayer { colour } => {
            let (mut sum, mut count) = ([0.0; 3], [0.0; 3]);
            for dy in 0..2 {
                for dx in 0..2 {
                    sum[colour[dy][dx]] += black_at(image, left + dx, top + dy, 0);
                    count[colour[dy][dx]] += 1.0;
                }
            }
            [0, 1, 2].map(|c| sum[c] / count[c])
        }
        Layout::Pixels { channels } => [0, 1, 2].map(|c| black_at(image, left, top, c.min(channels - 1))),
    };
    let white = image.whitelevel.0.iter().copied().min().map(f64::from);
    let wb = image.wb_coeffs;
    let white_balance =
        (wb[..3].iter().all(|v| v.is_finite() && *v > 0.0)).then(|| [wb[0] / wb[1], 1.0, wb[2] / wb[1]].map(f64::from));
    FileLevels { black: Some(black), white, white_balance }
}

/// (width, height, channels) of the pixels `read` makes.
pub fn probe(path: &Path) -> Result<(usize, usize, usize)> {
    let image = open(path, true)?;
    let (_, _, w, h) = active_area(&image);
    match layout(path, &image)? {
        Layout::Bayer { .. } => Ok((w / 2, h / 2, 3)),
        Layout::Pixels { channels } => Ok((w, h, channels)),
    }
}

/// What a RAW file's metadata says, for `captures init`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RawMetadata {
    pub levels: FileLevels,
    /// Exposure time, seconds.
    pub exposure_time: Option<f64>,
    /// (width, height, channels) of the pixels `read` makes.
    pub size: (usize, usize, usize),
}

/// The file's levels, exposure time and size.
pub fn metadata(path: &Path) -> Result<RawMetadata> {
    let image = open(path, true)?;
    let layout = layout(path, &image)?;
    let levels = file_levels(&image, &layout);
    let source = rawler::rawsource::RawSource::new(path).map_err(|e| bad(path, format!("cannot open it: {e}")))?;
    let params = rawler::decoders::RawDecodeParams::default();
    let exposure = rawler::get_decoder(&source)
        .and_then(|d| d.raw_metadata(&source, &params))
        .ok()
        .and_then(|m| m.exif.exposure_time)
        .map(|t| f64::from(t.n) / f64::from(t.d))
        .filter(|t| t.is_finite() && *t > 0.0);
    let (_, _, w, h) = active_area(&image);
    let size = match layout {
        Layout::Bayer { .. } => (w / 2, h / 2, 3),
        Layout::Pixels { channels } => (w, h, channels),
    };
    Ok(RawMetadata { levels, exposure_time: exposure, size })
}

/// The file's pixels in raw units (binned 2×2 where it is a Bayer mosaic): a value is +∞ where a
/// sensel of it is at or above `saturation(levels)`.
pub fn read(path: &Path, saturation: &dyn Fn(&FileLevels) -> f64) -> Result<Stored> {
    let image = open(path, false)?;
    let layout = layout(path, &image)?;
    let levels = file_levels(&image, &layout);
    let saturated = saturation(&levels);
    let (left, top, w, h) = active_area(&image);
    let cpp = image.cpp;
    let row = image.width * cpp;
    let (sample, bytes): (Box<dyn Fn(usize) -> f64 + Sync>, usize) = match &image.data {
        RawImageData::Integer(d) => (Box::new(move |i| f64::from(d[i])), d.len() * 2),
        RawImageData::Float(d) => (Box::new(move |i| f64::from(d[i])), d.len() * 4),
    };
    let need = row * image.height;
    let have = match &image.data {
        RawImageData::Integer(d) => d.len(),
        RawImageData::Float(d) => d.len(),
    };
    if have < need {
        return Err(bad(path, format!("holds {have} samples; its size needs {need}")));
    }
    use rayon::prelude::*;
    let (width, height, channels, values) = match layout {
        Layout::Bayer { colour } => {
            let (bw, bh) = (w / 2, h / 2);
            if bw == 0 || bh == 0 {
                return Err(bad(path, format!("has an active area of {w}×{h} sensels: too small to bin 2×2")));
            }
            let mut out = vec![0f32; bw * bh * 3];
            out.par_chunks_mut(bw * 3).enumerate().for_each(|(by, line)| {
                for bx in 0..bw {
                    let (mut sum, mut count, mut clipped) = ([0.0f64; 3], [0.0f64; 3], [false; 3]);
                    for dy in 0..2 {
                        for dx in 0..2 {
                            let (x, y) = (left + 2 * bx + dx, top + 2 * by + dy);
                            let v = sample(y * row + x);
                            let c = colour[dy][dx];
                            sum[c] += v;
                            count[c] += 1.0;
                            clipped[c] |= v >= saturated || v.is_nan();
                        }
                    }
                    for c in 0..3 {
                        line[3 * bx + c] = if clipped[c] { f32::INFINITY } else { (sum[c] / count[c]) as f32 };
                    }
                }
            });
            (bw, bh, 3, out)
        }
        Layout::Pixels { channels } => {
            let mut out = vec![0f32; w * h * channels];
            out.par_chunks_mut(w * channels).enumerate().for_each(|(y, line)| {
                for x in 0..w {
                    for c in 0..channels {
                        let v = sample((top + y) * row + (left + x) * cpp + c);
                        line[x * channels + c] = if v >= saturated { f32::INFINITY } else { v as f32 };
                    }
                }
            });
            (w, h, channels, out)
        }
    };
    Ok(Stored {
        width,
        height,
        first_row: 0,
        file_height: height,
        channels,
        values: Values::Float(values),
        format_max: None,
        default_encoding: Encoding::Linear,
        file_levels: levels,
        raw_bytes: bytes as u64,
    })
}
