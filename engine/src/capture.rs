//! Capture sets: a folder holding `captures.json` and the images it names, one image per (light,
//! view) direction, every pixel (x, y) of every image showing the same point of the sample
//! (rectified views).
//!
//! ```text
//! {"format": "tson-captures/1",
//!  "sample": {"name": "brick", "width_mm": 50.0, "height_mm": 50.0},
//!  "images": [{"file": "000.png", "light": {"theta": 17.5, "phi": 180.0},
//!              "view": {"theta": 0.0, "phi": 0.0}, "exposure": 1.0, "encoding": "linear"}, ...]}
//! ```
//!
//! Images are PNG (8- or 16-bit, gray or RGB) or OpenEXR (RGB), all the same size. A linear pixel
//! value divided by the image's exposure is the relative radiance of that texel in that capture;
//! `encoding` is "srgb" (default for 8-bit) or "linear" (default for 16-bit and EXR). Pixels at the
//! format's maximum or at/above the image's `saturation`, and at/below its `black` level, are masked
//! out per channel. Input files are only read.

use std::path::{Path, PathBuf};

use glam::DVec3;
use serde::Deserialize;

use crate::geometry::direction;
use crate::{Error, Result};

pub const FORMAT: &str = "tson-captures/1";
pub const MANIFEST: &str = "captures.json";

#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Angles {
    /// Degrees, [0, 90].
    pub theta: f64,
    /// Degrees.
    pub phi: f64,
}

impl Angles {
    pub fn direction(&self) -> DVec3 {
        direction(self.theta.to_radians(), self.phi.to_radians())
    }
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    Srgb,
    Linear,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sample {
    pub name: String,
    pub width_mm: f64,
    pub height_mm: f64,
    /// Near-field geometry: the light and view directions then vary over the texels.
    pub camera_distance_mm: Option<f64>,
    pub light_distance_mm: Option<f64>,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ImageEntry {
    pub file: String,
    pub light: Angles,
    pub view: Angles,
    pub exposure: Option<f64>,
    pub encoding: Option<Encoding>,
    /// Raw pixel value at or above which a channel is saturated.
    pub saturation: Option<f64>,
    /// Raw pixel value at or below which a channel is black (no signal).
    pub black: Option<f64>,
    /// false: a raw oblique view of a distant camera, to be rectified from the view direction.
    pub rectified: Option<bool>,
    /// The sample's four corners in an unrectified image, pixels.
    pub corners: Option<[[f64; 2]; 4]>,
}

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format: String,
    pub sample: Sample,
    pub images: Vec<ImageEntry>,
}

/// A checked capture set; its pixels are read by `load_pixels`.
#[derive(Clone, Debug)]
pub struct CaptureSet {
    pub dir: PathBuf,
    pub manifest: Manifest,
}

/// The linear radiance of every texel in every capture, observation-major per channel: value of
/// channel c, capture j, texel i (= y·width + x) at `(c·captures + j)·texels + i`; weights (1, or
/// 0 where masked) in the same layout. The layout of the GPU batches (`gpu::fit::Batch` for one
/// channel, `gpu::fit_rgb::RgbBatch` for three).
#[derive(Clone, Debug)]
pub struct Pixels {
    pub width: usize,
    pub height: usize,
    /// 1 (every image gray) or 3.
    pub channels: usize,
    pub captures: usize,
    pub values: Vec<f32>,
    pub weights: Vec<f32>,
}

impl Pixels {
    pub fn texels(&self) -> usize {
        self.width * self.height
    }

    /// One channel: the luminance Y (Rec. 709) of colour pixels, masked where any channel is.
    pub fn luminance(&self) -> (Vec<f32>, Vec<f32>) {
        if self.channels == 1 {
            return (self.values.clone(), self.weights.clone());
        }
        let block = self.captures * self.texels();
        let (r, g, b) = (&self.values[..block], &self.values[block..2 * block], &self.values[2 * block..]);
        let y = (0..block).map(|i| 0.2126 * r[i] + 0.7152 * g[i] + 0.0722 * b[i]).collect();
        let w = (0..block).map(|i| self.weights[i].min(self.weights[block + i]).min(self.weights[2 * block + i])).collect();
        (y, w)
    }
}

fn manifest_error(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::invalid(path.display().to_string(), what.to_string())
}

impl CaptureSet {
    /// Reads and checks `DIR/captures.json` and that every image it names exists (their pixels
    /// are read by `load_pixels`).
    pub fn open(dir: &Path) -> Result<CaptureSet> {
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path).map_err(|e| manifest_error(&path, format!("cannot read it: {e}")))?;
        let manifest: Manifest = serde_json::from_str(&text).map_err(|e| manifest_error(&path, e))?;
        if manifest.format != FORMAT {
            return Err(manifest_error(&path, format!("field `format` is `{}`; expected `{FORMAT}`", manifest.format)));
        }
        let s = &manifest.sample;
        for (name, v) in [("sample.width_mm", s.width_mm), ("sample.height_mm", s.height_mm)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(manifest_error(&path, format!("field `{name}` must be a positive number, got {v}")));
            }
        }
        for (name, v) in [("sample.camera_distance_mm", s.camera_distance_mm), ("sample.light_distance_mm", s.light_distance_mm)] {
            if v.is_some() {
                return Err(manifest_error(&path, format!("field `{name}`: near-field geometry is not supported yet")));
            }
        }
        if manifest.images.is_empty() {
            return Err(manifest_error(&path, "field `images` is empty"));
        }
        for (j, im) in manifest.images.iter().enumerate() {
            let at = |field: &str| format!("images[{j}] ({}): field `{field}`", im.file);
            for (field, a) in [("light", im.light), ("view", im.view)] {
                if !(0.0..=90.0).contains(&a.theta) {
                    return Err(manifest_error(&path, format!("{} = {}° is outside [0°, 90°]", at(&format!("{field}.theta")), a.theta)));
                }
                if !a.phi.is_finite() {
                    return Err(manifest_error(&path, format!("{} must be finite", at(&format!("{field}.phi")))));
                }
            }
            if let Some(e) = im.exposure {
                if !(e.is_finite() && e > 0.0) {
                    return Err(manifest_error(&path, format!("{} must be a positive number, got {e}", at("exposure"))));
                }
            }
            for (field, v) in [("saturation", im.saturation), ("black", im.black)] {
                if v.is_some_and(|v| !v.is_finite()) {
                    return Err(manifest_error(&path, format!("{} must be finite", at(field))));
                }
            }
            if im.rectified == Some(false) || im.corners.is_some() {
                return Err(manifest_error(&path, format!("{}: unrectified views are not supported yet", at("rectified"))));
            }
            if im.file.is_empty() || Path::new(&im.file).is_absolute() || im.file.split(['/', '\\']).any(|p| p == "..") {
                return Err(manifest_error(&path, format!("{} must name a file inside the capture set", at("file"))));
            }
            let file = dir.join(&im.file);
            if !file.is_file() {
                return Err(Error::invalid(file.display().to_string(), format!("named by {MANIFEST} images[{j}], does not exist")));
            }
        }
        Ok(CaptureSet { dir: dir.to_path_buf(), manifest })
    }

    /// (light, view) of each capture.
    pub fn directions(&self) -> Vec<(DVec3, DVec3)> {
        self.manifest.images.iter().map(|im| (im.light.direction(), im.view.direction())).collect()
    }

    /// Decodes every image into linear radiance with its masks.
    pub fn load_pixels(&self) -> Result<Pixels> {
        self.load_pixels_with(&|_| {})
    }

    /// `load_pixels`, calling `progress(j)` as image j is decoded (from several threads).
    pub fn load_pixels_with(&self, progress: &(dyn Fn(usize) + Sync)) -> Result<Pixels> {
        use rayon::prelude::*;
        let decoded: Vec<Decoded> = self
            .manifest
            .images
            .par_iter()
            .enumerate()
            .map(|(j, im)| {
                let d = decode(&self.dir.join(&im.file), im);
                progress(j);
                d
            })
            .collect::<Result<_>>()?;
        let (width, height) = (decoded[0].width, decoded[0].height);
        for (d, im) in decoded.iter().zip(&self.manifest.images) {
            if (d.width, d.height) != (width, height) {
                return Err(Error::invalid(
                    self.dir.join(&im.file).display().to_string(),
                    format!("is {}×{} pixels; the first image, {}, is {width}×{height}", d.width, d.height, self.manifest.images[0].file),
                ));
            }
        }
        let channels = if decoded.iter().all(|d| d.channels == 1) { 1 } else { 3 };
        let (m, n) = (decoded.len(), width * height);
        let mut values = vec![0f32; channels * m * n];
        let mut weights = vec![0f32; channels * m * n];
        for (j, d) in decoded.iter().enumerate() {
            for c in 0..channels {
                let src = c.min(d.channels - 1);
                let at = (c * m + j) * n;
                for i in 0..n {
                    values[at + i] = d.values[i * d.channels + src];
                    weights[at + i] = d.weights[i * d.channels + src];
                }
            }
        }
        Ok(Pixels { width, height, channels, captures: m, values, weights })
    }
}

/// One decoded image: interleaved linear values / exposure and 0/1 weights.
struct Decoded {
    width: usize,
    height: usize,
    channels: usize,
    values: Vec<f32>,
    weights: Vec<f32>,
}

/// sRGB's electro-optical transfer function (IEC 61966-2-1).
pub fn srgb_to_linear(v: f64) -> f64 {
    if v <= 0.04045 { v / 12.92 } else { ((v + 0.055) / 1.055).powf(2.4) }
}

fn decode(path: &Path, im: &ImageEntry) -> Result<Decoded> {
    let bad = |why: String| Error::invalid(path.display().to_string(), why);
    let is_exr = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    let exposure = im.exposure.unwrap_or(1.0);
    // (raw values, channels, format maximum, default encoding)
    let (raw, channels, width, height, max, default): (Vec<f64>, usize, usize, usize, Option<f64>, Encoding) = if is_exr {
        let image = exr::prelude::read_first_rgba_layer_from_file(
            path,
            |res, _| (res.width(), vec![[0f32; 3]; res.width() * res.height()]),
            |(w, px), pos, (r, g, b, _a): (f32, f32, f32, f32)| px[pos.y() * *w + pos.x()] = [r, g, b],
        )
        .map_err(|e| bad(format!("cannot read it as OpenEXR: {e}")))?;
        let size = image.layer_data.size;
        let px = image.layer_data.channel_data.pixels.1;
        (px.iter().flat_map(|p| p.map(f64::from)).collect(), 3, size.width(), size.height(), None, Encoding::Linear)
    } else {
        let img = image::ImageReader::open(path)
            .map_err(|e| bad(format!("cannot open it: {e}")))?
            .with_guessed_format()
            .map_err(|e| bad(format!("cannot read it: {e}")))?
            .decode()
            .map_err(|e| bad(format!("cannot decode it: {e}")))?;
        let (w, h) = (img.width() as usize, img.height() as usize);
        use image::DynamicImage::*;
        match img {
            ImageLuma8(b) => (b.into_raw().into_iter().map(f64::from).collect(), 1, w, h, Some(255.0), Encoding::Srgb),
            ImageRgb8(b) => (b.into_raw().into_iter().map(f64::from).collect(), 3, w, h, Some(255.0), Encoding::Srgb),
            ImageLuma16(b) => (b.into_raw().into_iter().map(f64::from).collect(), 1, w, h, Some(65535.0), Encoding::Linear),
            ImageRgb16(b) => (b.into_raw().into_iter().map(f64::from).collect(), 3, w, h, Some(65535.0), Encoding::Linear),
            other => {
                return Err(bad(format!(
                    "has pixel format {:?}; expected gray or RGB (8 or 16 bits, no alpha)",
                    other.color()
                )))
            }
        }
    };
    let encoding = im.encoding.unwrap_or(default);
    let scale = max.unwrap_or(1.0);
    let mut values = Vec::with_capacity(raw.len());
    let mut weights = Vec::with_capacity(raw.len());
    for &v in &raw {
        let saturated = max.is_some_and(|m| v >= m) || im.saturation.is_some_and(|s| v >= s);
        let black = im.black.is_some_and(|b| v <= b);
        let normalized = v / scale;
        let linear = match encoding {
            Encoding::Srgb => srgb_to_linear(normalized),
            Encoding::Linear => normalized,
        };
        let ok = !(saturated || black) && linear.is_finite();
        values.push(if ok { (linear / exposure) as f32 } else { 0.0 });
        weights.push(if ok { 1.0 } else { 0.0 });
    }
    Ok(Decoded { width, height, channels, values, weights })
}
