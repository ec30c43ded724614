//! From a file's raw values to relative radiance with its per-channel masks. Per channel c of a
//! pixel p with raw value r:
//!
//! ```text
//! r ≥ saturation                → saturated (+∞)      saturation: the lowest of `saturation`,
//! r ≤ black                     → black (−∞)                      the white level, the format's maximum
//! linear:  x = (r − o) / (white_level − black_level_c),  o = dark_frame(p, c) or black_level_c
//! srgb:    x = sRGB⁻¹(r / white_level)                    (IEC 61966-2-1; no black level, no dark frame)
//! value    = x · white_balance_c / flat(p, c) / exposure
//! ```
//!
//! so that value is proportional to the radiance, with one factor for the whole set. Integer
//! formats go through a table of every raw value's meaning per channel (one lookup per value);
//! a dark frame or a flat field adds one pass over the pixels. Without those, an image stays its
//! raw values (`Radiance`: an integer one with its tables, `Tabled`; a float one with its levels,
//! `Floats`) until its values go where they are used: a band of observations takes them from
//! there, with no plane of f32 values between.

use std::path::Path;

use super::decode::srgb_to_linear;
use super::manifest::{Camera, ChannelLevels, Encoding, ImageEntry};
use super::rectify::Plane;
use super::stored::{FileLevels, Stored, Values};
use crate::{Error, Result};

/// One calibration frame, as `radiance` applies it.
#[derive(Clone, Debug)]
pub struct Frame {
    /// "flat field" or "dark frame", for messages.
    pub role: &'static str,
    /// Its file, as the manifest names it.
    pub file: String,
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    /// Interleaved: raw values (dark frame) or the normalized flat field.
    pub values: Vec<f32>,
}

#[derive(Clone, Debug, Default)]
pub struct CameraFrames {
    pub dark: Option<Frame>,
    pub flat: Option<Frame>,
}

/// How one file's raw values become radiance, resolved from the image entry, its camera, the file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Levels {
    pub black_level: [f64; 3],
    pub white_level: f64,
    /// Raw value at or above which a channel is saturated (+∞: none).
    pub saturation: f64,
    /// Raw value at or below which a channel is black.
    pub black: Option<f64>,
    pub encoding: Encoding,
    pub white_balance: [f64; 3],
    pub exposure: f64,
}

/// The levels a camera's calibration frame or an image entry gives (the image's first).
#[derive(Clone, Copy, Debug, Default)]
pub struct Given {
    pub black_level: Option<ChannelLevels>,
    pub white_level: Option<f64>,
    pub white_balance: Option<[f64; 3]>,
    pub saturation: Option<f64>,
    pub black: Option<f64>,
    pub encoding: Option<Encoding>,
}

impl Given {
    /// An image's levels, each from the entry, else its camera.
    pub fn of_image(im: &ImageEntry, camera: Option<&Camera>) -> Given {
        Given {
            black_level: im.black_level.or(camera.and_then(|c| c.black_level)),
            white_level: im.white_level.or(camera.and_then(|c| c.white_level)),
            white_balance: im.white_balance.or(camera.and_then(|c| c.white_balance)),
            saturation: im.saturation,
            black: im.black,
            encoding: im.encoding,
        }
    }

    /// A calibration frame's levels: its camera's black and white levels, no white balance.
    pub fn of_frame(camera: &Camera) -> Given {
        Given { black_level: camera.black_level, white_level: camera.white_level, ..Given::default() }
    }

    /// The white level a file's values are read with, where one is known: given, the file's, or
    /// the format's maximum.
    fn white(&self, file: &FileLevels, format_max: Option<f64>) -> Option<f64> {
        self.white_level.or(file.white).or(format_max)
    }

    /// The white level a stored file is read with, where one is known (`white`).
    pub fn white_of(&self, stored: &Stored) -> Option<f64> {
        self.white(&stored.file_levels, stored.format_max)
    }

    /// The saturation a file's values are read with (`decode::read` needs it for RAW files).
    pub fn saturation(&self, file: &FileLevels, format_max: Option<f64>) -> f64 {
        let white = self.white(file, format_max).unwrap_or(f64::INFINITY);
        self.saturation.unwrap_or(f64::INFINITY).min(white).min(format_max.unwrap_or(f64::INFINITY))
    }

    /// The levels of a stored file, at `exposure`.
    pub fn resolve(&self, stored: &Stored, exposure: f64) -> Levels {
        let file = &stored.file_levels;
        Levels {
            black_level: self.black_level.map(ChannelLevels::per_channel).or(file.black).unwrap_or([0.0; 3]),
            white_level: self.white(file, stored.format_max).unwrap_or(1.0),
            saturation: self.saturation(file, stored.format_max),
            black: self.black,
            encoding: self.encoding.unwrap_or(stored.default_encoding),
            white_balance: self.white_balance.or(file.white_balance).unwrap_or([1.0; 3]),
            exposure,
        }
    }
}

impl Levels {
    /// Channel c's value of raw value `raw` less `offset` (the black level, or the dark frame's
    /// value), before the flat field.
    fn value(&self, raw: f64, c: usize, offset: f64, channels: usize) -> f32 {
        if raw.is_nan() {
            return f32::NAN;
        }
        if raw >= self.saturation {
            return f32::INFINITY;
        }
        if self.black.is_some_and(|b| raw <= b) {
            return f32::NEG_INFINITY;
        }
        let x = match self.encoding {
            Encoding::Linear => (raw - offset) / (self.white_level - self.black_level[c]),
            Encoding::Srgb => srgb_to_linear(raw / self.white_level),
        };
        let balance = if channels == 3 { self.white_balance[c] } else { 1.0 };
        let v = (x * balance / self.exposure) as f32;
        if v.is_finite() {
            v
        } else {
            f32::NAN
        }
    }
}

/// Checks that a calibration frame fits an image: its size, and its channels (1 or the image's).
fn fits(frame: &Frame, stored: &Stored, path: &Path) -> Result<()> {
    if (frame.width, frame.height) != (stored.width, stored.file_height)
        || !(frame.channels == 1 || frame.channels == stored.channels)
    {
        return Err(Error::invalid(
            path.display().to_string(),
            format!(
                "is {}×{} with {} channel(s); its camera's {} {} is {}×{} with {}: they must match",
                stored.width,
                stored.file_height,
                stored.channels,
                frame.role,
                frame.file,
                frame.width,
                frame.height,
                frame.channels
            ),
        ));
    }
    Ok(())
}

/// An image's relative radiance: as raw values and their tables, or as a plane of values.
#[derive(Clone, Debug)]
pub enum Radiance {
    Tabled(Tabled),
    Floats(Floats),
    Plane(Plane),
}

impl Radiance {
    pub fn into_plane(self) -> Plane {
        match self {
            Radiance::Tabled(t) => t.into_plane(),
            Radiance::Floats(f) => f.into_plane(),
            Radiance::Plane(p) => p,
        }
    }
}

/// A float image without calibration frames: channel c of pixel p is `Levels::value` of its raw
/// value (`value`).
#[derive(Clone, Debug)]
pub struct Floats {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    /// Interleaved by channel, as stored.
    pub raw: Vec<f32>,
    levels: Levels,
    /// The bytes of raw pixel data the values were decoded from.
    pub raw_bytes: u64,
}

impl Floats {
    /// Channel c's value of raw value `raw`.
    pub fn value(&self, c: usize, raw: f32) -> f32 {
        self.levels.value(f64::from(raw), c, self.levels.black_level[c], self.channels)
    }

    pub fn into_plane(self) -> Plane {
        let values = per_pixel(&self.raw, self.channels, |ch, &r| self.value(ch, r));
        unweighted_plane(self.width, self.height, self.channels, values, self.raw_bytes)
    }
}

/// Raw values an integer format can hold: a table has an entry for each (those above an 8-bit
/// format's 255 are NaN and never looked up), so that a raw value indexes it without a check.
pub const RAW_VALUES: usize = 1 << 16;

/// One channel's value of every raw value.
pub type Table = Box<[f32; RAW_VALUES]>;

/// An integer image without calibration frames: channel c of pixel p is `tables[c][raw]` of its
/// raw value, each table `Levels::value` of every raw value the format has.
#[derive(Clone, Debug)]
pub struct Tabled {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    /// Interleaved by channel, as stored.
    pub raw: Vec<u16>,
    pub tables: Vec<Table>,
    /// The bytes of raw pixel data the values were decoded from.
    pub raw_bytes: u64,
}

impl Tabled {
    pub fn into_plane(self) -> Plane {
        let tables = &self.tables;
        let values = per_pixel(&self.raw, self.channels, |ch, &r| tables[ch][r as usize]);
        unweighted_plane(self.width, self.height, self.channels, values, self.raw_bytes)
    }
}

/// A plane of `values` without weights of their own.
fn unweighted_plane(width: usize, height: usize, channels: usize, values: Vec<f32>, raw_bytes: u64) -> Plane {
    Plane { width, height, channels, values, weights: None, raw_bytes }
}

/// Each channel's `Levels::value` of every raw value below `count`, at its black level.
fn value_tables(levels: &Levels, count: usize, channels: usize) -> Vec<Table> {
    (0..channels)
        .map(|ch| {
            let mut table: Table = vec![f32::NAN; RAW_VALUES].into_boxed_slice().try_into().expect("RAW_VALUES long");
            for (r, v) in table.iter_mut().enumerate().take(count) {
                *v = levels.value(r as f64, ch, levels.black_level[ch], channels);
            }
            table
        })
        .collect()
}

/// `to_radiance`, keeping an image without calibration frames as its raw values: an integer one
/// with their tables (`Tabled`), a float one with its levels (`Floats`).
pub fn radiance(stored: Stored, levels: &Levels, frames: &CameraFrames, path: &Path) -> Result<Radiance> {
    check_levels(&stored, levels, frames, path)?;
    if frames.dark.is_some() || frames.flat.is_some() {
        return to_radiance(&stored, levels, frames, path).map(Radiance::Plane);
    }
    let (width, height, channels, raw_bytes) = (stored.width, stored.height, stored.channels, stored.raw_bytes);
    Ok(match stored.values {
        Values::Int { values, levels: count } => Radiance::Tabled(Tabled {
            width,
            height,
            channels,
            tables: value_tables(levels, count, channels),
            raw: values,
            raw_bytes,
        }),
        Values::Float(raw) => Radiance::Floats(Floats { width, height, channels, raw, levels: *levels, raw_bytes }),
    })
}

/// Refuses levels and frames that cannot give a stored file's radiance.
fn check_levels(stored: &Stored, levels: &Levels, frames: &CameraFrames, path: &Path) -> Result<()> {
    let bad = |why: String| Error::invalid(path.display().to_string(), why);
    if levels.encoding == Encoding::Srgb && (frames.dark.is_some() || levels.black_level != [0.0; 3]) {
        return Err(bad(
            "is read as sRGB, which has no black level or dark frame to subtract (give \"encoding\": \"linear\")"
                .into(),
        ));
    }
    if (0..stored.channels).any(|c| !(levels.white_level > levels.black_level[c])) {
        return Err(bad(format!(
            "its white level {} is at or below its black level {:?}: no signal would be left",
            levels.white_level, levels.black_level
        )));
    }
    for frame in [&frames.dark, &frames.flat].into_iter().flatten() {
        fits(frame, stored, path)?;
    }
    Ok(())
}

/// A stored file's relative radiance under `levels`, the camera's frames applied; `path` names
/// the file in errors.
pub fn to_radiance(stored: &Stored, levels: &Levels, frames: &CameraFrames, path: &Path) -> Result<Plane> {
    check_levels(stored, levels, frames, path)?;
    let c = stored.channels;
    // Value i of the rows held is value i + skip of the whole file, where the frames are.
    let skip = stored.first_row * stored.width * c;
    let frame_at = |f: &Frame, i: usize| f.values[if f.channels == 1 { (i + skip) / c } else { i + skip }];
    let mut values: Vec<f32> = match (&stored.values, &frames.dark) {
        (Values::Int { values, levels: n }, None) => {
            let tables = value_tables(levels, *n, c);
            // A pixel's channels at a time: no index arithmetic per value.
            per_pixel(values, c, |ch, &r| tables[ch][r as usize])
        }
        (Values::Int { values, .. }, Some(dark)) => values
            .iter()
            .enumerate()
            .map(|(i, &r)| levels.value(f64::from(r), i % c, f64::from(frame_at(dark, i)), c))
            .collect(),
        (Values::Float(values), None) => {
            per_pixel(values, c, |ch, &r| levels.value(f64::from(r), ch, levels.black_level[ch], c))
        }
        (Values::Float(values), Some(dark)) => values
            .iter()
            .enumerate()
            .map(|(i, &r)| levels.value(f64::from(r), i % c, f64::from(frame_at(dark, i)), c))
            .collect(),
    };
    if let Some(flat) = &frames.flat {
        for (i, v) in values.iter_mut().enumerate() {
            let f = frame_at(flat, i);
            // A masked flat-field pixel (saturated, black, no light) masks the image's.
            *v = if f.is_finite() && f > 0.0 { *v / f } else { f32::NAN };
        }
    }
    Ok(unweighted_plane(stored.width, stored.height, c, values, stored.raw_bytes))
}

/// `value(channel, raw)` of every value of interleaved pixels of `c` channels, in order.
fn per_pixel<T>(raw: &[T], c: usize, value: impl Fn(usize, &T) -> f32) -> Vec<f32> {
    let mut out = vec![0f32; raw.len()];
    let pixels = out.chunks_exact_mut(c.max(1)).zip(raw.chunks_exact(c.max(1)));
    if c == 3 {
        for (o, r) in pixels {
            (o[0], o[1], o[2]) = (value(0, &r[0]), value(1, &r[1]), value(2, &r[2]));
        }
    } else {
        for (o, r) in pixels {
            for (ch, (o, r)) in o.iter_mut().zip(r).enumerate() {
                *o = value(ch, r);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stored(values: Vec<u16>) -> Stored {
        Stored {
            width: values.len(),
            height: 1,
            first_row: 0,
            file_height: 1,
            channels: 1,
            values: Values::Int { values, levels: 65536 },
            format_max: Some(65535.0),
            default_encoding: Encoding::Linear,
            file_levels: FileLevels::default(),
            raw_bytes: 0,
        }
    }

    fn levels() -> Levels {
        Levels {
            black_level: [1000.0; 3],
            white_level: 11000.0,
            saturation: 11000.0,
            black: None,
            encoding: Encoding::Linear,
            white_balance: [1.0; 3],
            exposure: 0.5,
        }
    }

    fn frame(role: &'static str, values: Vec<f32>) -> Frame {
        Frame { role, file: "f".into(), width: values.len(), height: 1, channels: 1, values }
    }

    #[test]
    fn raw_values_kept_give_the_plane_that_to_radiance_gives() {
        let path = Path::new("x.png");
        let rgb = |values: Values, format_max: Option<f64>, encoding: Encoding| Stored {
            width: 200,
            height: 1,
            first_row: 0,
            file_height: 1,
            channels: 3,
            values,
            format_max,
            default_encoding: encoding,
            file_levels: FileLevels::default(),
            raw_bytes: 0,
        };
        let linear = Levels { black: Some(1500.0), white_balance: [2.0, 1.0, 1.5], ..levels() };
        let srgb = Levels {
            black_level: [0.0; 3],
            white_level: 255.0,
            saturation: 250.0,
            black: Some(3.0),
            encoding: Encoding::Srgb,
            ..linear
        };
        let floats = Levels { black_level: [0.0; 3], white_level: 1.0, saturation: 0.9, black: Some(0.01), ..linear };
        let float_values: Vec<f32> =
            (0..600).map(|i| [f32::NAN, f32::INFINITY, -1.0, 1e-3 * i as f32][i % 4]).collect();
        let cases = [
            (
                rgb(
                    Values::Int { values: (0..600).map(|i| (i * 109) as u16).collect(), levels: 65536 },
                    Some(65535.0),
                    Encoding::Linear,
                ),
                linear,
            ),
            (
                rgb(
                    Values::Int { values: (0..600).map(|i| (i % 256) as u16).collect(), levels: 256 },
                    Some(255.0),
                    Encoding::Srgb,
                ),
                srgb,
            ),
            (rgb(Values::Float(float_values), None, Encoding::Linear), floats),
        ];
        for (stored, levels) in cases {
            let plane = to_radiance(&stored, &levels, &CameraFrames::default(), path).unwrap();
            let kept = radiance(stored, &levels, &CameraFrames::default(), path).unwrap();
            assert!(matches!(kept, Radiance::Tabled(_) | Radiance::Floats(_)), "{kept:?}");
            let kept = kept.into_plane();
            assert!(plane.values.contains(&f32::INFINITY) && plane.values.iter().any(|v| v.is_finite()));
            for (a, b) in plane.values.iter().zip(&kept.values) {
                assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()), "{a} against {b}");
            }
            assert_eq!(plane.values.len(), kept.values.len());
        }
    }

    #[test]
    fn the_black_level_or_the_dark_frame_is_subtracted_and_the_flat_field_divided_out() {
        let path = Path::new("x.tif");
        let image = stored(vec![1000, 6000, 3500, 11000]);
        // Black level: (r − 1000) / (11000 − 1000) / exposure; at the white level, saturated.
        let plane = to_radiance(&image, &levels(), &CameraFrames::default(), path).unwrap();
        assert_eq!(&plane.values[..3], &[0.0, 1.0, 0.5]);
        assert_eq!(plane.values[3], f32::INFINITY);
        // A dark frame replaces the black level pixel by pixel (a hot pixel at 1); a flat field
        // divides out its falloff.
        let frames = CameraFrames {
            dark: Some(frame("dark frame", vec![1000.0, 2000.0, 1000.0, 1000.0])),
            flat: Some(frame("flat field", vec![1.0, 0.8, 0.5, 1.0])),
        };
        let plane = to_radiance(&image, &levels(), &frames, path).unwrap();
        assert_eq!(&plane.values[..3], &[0.0, 0.8 / 0.8, 0.5 / 0.5]);
        // A frame of another size is refused, naming both files.
        let small = CameraFrames { flat: Some(frame("flat field", vec![1.0; 3])), ..CameraFrames::default() };
        let e = to_radiance(&image, &levels(), &small, path).unwrap_err().to_string();
        assert!(e.contains("x.tif") && e.contains("flat field f") && e.contains("must match"), "{e}");
    }
}
