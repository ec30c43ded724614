//! The simulated camera: how a capture's radiance becomes files. The exposed signal of channel c
//! of pixel (x, y) is
//!
//! ```text
//! s = L_c · exposure · f · V(x, y) · n_c,   V = 1 − vignetting · r²   (r: distance from the image
//!                                                                    centre over its half diagonal)
//! ```
//!
//! f the bracket's exposure factor, n_c the sensor's response to neutral light (DNG only), then
//! photon and read noise, clipped to full scale, and stored as raw = black_level + s · (white −
//! black_level): 8-bit sRGB or 16-bit linear PNG or TIFF, float OpenEXR, or a DNG Bayer mosaic
//! (RGGB, 14 bits) with each sensel's own noise. With vignetting the set has a flat field: a white
//! target at 80 % of full scale through the same falloff (noise a quarter of the images', as from
//! averaging 16 frames).

use std::path::Path;

use crate::capture::decode::linear_to_srgb;
use crate::capture::dng::{write_dng, write_tiff16, write_tiff8, Mosaic};
use crate::{Error, Result};

/// The files' format.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FileFormat {
    /// PNG (8 or 16 bits), or OpenEXR for 32 bits.
    #[default]
    Png,
    Tiff,
    Dng,
}

/// The simulated camera's settings beyond the bit depth.
#[derive(Clone, Debug)]
pub struct CameraModel {
    pub format: FileFormat,
    /// Multiplies the set's exposure: above 1, more of the glossy peaks saturate (as when a
    /// photographer exposes for the diffuse reflection).
    pub exposure_factor: f64,
    /// Each capture's bracket: exposure factors of its files (empty: one file at factor 1).
    pub brackets: Vec<f64>,
    /// Strength of the lens's radial falloff, [0, 1).
    pub vignetting: f64,
    /// Raw value of no light (16-bit and DNG files).
    pub black_level: u16,
}

impl Default for CameraModel {
    fn default() -> CameraModel {
        CameraModel {
            format: FileFormat::Png,
            exposure_factor: 1.0,
            brackets: Vec::new(),
            vignetting: 0.0,
            black_level: 0,
        }
    }
}

/// The DNG sensor's white level: 14 bits.
pub const DNG_WHITE: u16 = 16383;

/// The DNG sensor's raw response to neutral light (AsShotNeutral): its file's white balance
/// undoes it.
pub const DNG_NEUTRAL: [f64; 3] = [0.6, 1.0, 0.75];

/// A sample's noisy exposed value: photon noise `noise`·√s and read noise `noise`/10, clipped to
/// [floor, 1] (inside the sample nothing is exactly black: the background's mask).
fn expose(s: f64, noise: f64, floor: f64, normal: &mut dyn FnMut() -> f64) -> f64 {
    let noisy = s + noise * (s.max(0.0).sqrt() * normal() + 0.1 * normal());
    noisy.clamp(floor, 1.0)
}

impl CameraModel {
    /// Every setting in its domain for `bits`; errors name the flag.
    pub fn check(&self, bits: u8, unrectified: bool) -> Result<()> {
        if self.format != FileFormat::Png && bits == 32 {
            return Err(Error::invalid("--bits", "32 (float) is written as OpenEXR: --format png"));
        }
        if self.format == FileFormat::Dng && bits != 16 {
            return Err(Error::invalid(
                "--bits",
                format!("a DNG holds the sensor's 14-bit values: --bits 16, got {bits}"),
            ));
        }
        if self.black_level > 0 && bits != 16 {
            return Err(Error::invalid(
                "--black-level",
                "a black level is an offset of linear raw values: --bits 16 (PNG, TIFF) or --format dng",
            ));
        }
        let white = if self.format == FileFormat::Dng { DNG_WHITE } else { u16::MAX };
        if self.black_level >= white / 2 {
            return Err(Error::invalid(
                "--black-level",
                format!("{} leaves less than half of the {white} levels for the signal", self.black_level),
            ));
        }
        if !(self.exposure_factor.is_finite() && self.exposure_factor > 0.0) {
            return Err(Error::invalid(
                "--exposure-factor",
                format!("must be a positive number, got {}", self.exposure_factor),
            ));
        }
        if !(0.0..1.0).contains(&self.vignetting) {
            return Err(Error::invalid("--vignetting", format!("must lie in [0, 1), got {}", self.vignetting)));
        }
        if self.vignetting > 0.0 && unrectified {
            return Err(Error::invalid(
                "--vignetting",
                "a flat field matches one image size: the oblique views of --unrectified differ in size",
            ));
        }
        if self.brackets.iter().any(|f| !(f.is_finite() && *f > 0.0 && *f <= 1.0)) || self.brackets.len() == 1 {
            return Err(Error::invalid(
                "--brackets",
                format!("at least two exposure factors in (0, 1], got {:?}", self.brackets),
            ));
        }
        for (k, f) in self.brackets.iter().enumerate() {
            if self.brackets[..k].contains(f) {
                return Err(Error::invalid("--brackets", format!("the factor {f} twice")));
            }
        }
        Ok(())
    }

    /// The files' extension.
    pub fn extension(&self, bits: u8) -> &'static str {
        match (self.format, bits) {
            (FileFormat::Png, 32) => "exr",
            (FileFormat::Png, _) => "png",
            (FileFormat::Tiff, _) => "tif",
            (FileFormat::Dng, _) => "dng",
        }
    }

    /// The exposure factors of a capture's files.
    pub fn factors(&self) -> Vec<f64> {
        if self.brackets.is_empty() {
            vec![1.0]
        } else {
            self.brackets.clone()
        }
    }

    fn vignette(&self, x: usize, y: usize, width: usize, height: usize) -> f64 {
        let (hw, hh) = (0.5 * width as f64, 0.5 * height as f64);
        let (dx, dy) = (x as f64 + 0.5 - hw, y as f64 + 0.5 - hh);
        1.0 - self.vignetting * (dx * dx + dy * dy) / (hw * hw + hh * hh)
    }

    /// Writes one file: `image` (per pixel the linear radiance per channel, None outside the
    /// sample) times `scale`, through the camera; `exposure_time` (seconds) goes in TIFF and DNG.
    #[allow(clippy::too_many_arguments)]
    pub fn write_frame(
        &self,
        path: &Path,
        bits: u8,
        (width, height): (usize, usize),
        image: &[Option<[f64; 3]>],
        scale: f64,
        noise: f64,
        normal: &mut dyn FnMut() -> f64,
        exposure_time: f64,
    ) -> Result<()> {
        let black = f64::from(self.black_level);
        let io = |e: String| Error::io(path, std::io::Error::other(e));
        if self.format == FileFormat::Dng {
            let white = f64::from(DNG_WHITE);
            let floor = 1.0 / (white - black);
            let (sw, sh) = (2 * width, 2 * height);
            let mut sensels = vec![0u16; sw * sh];
            for (p, px) in image.iter().enumerate() {
                let (x, y) = (p % width, p / width);
                let v = self.vignette(x, y, width, height);
                for (dy, dx, c) in [(0, 0, 0), (0, 1, 1), (1, 0, 1), (1, 1, 2)] {
                    let s = match px {
                        None => 0.0,
                        Some(l) => expose(l[c] * scale * v * DNG_NEUTRAL[c], noise, floor, normal),
                    };
                    sensels[(2 * y + dy) * sw + 2 * x + dx] = (black + s * (white - black)).round() as u16;
                }
            }
            let b = self.black_level;
            let mosaic = Mosaic {
                width: sw,
                height: sh,
                cfa: [0, 1, 1, 2],
                sensels: &sensels,
                black: [b; 4],
                white: DNG_WHITE,
                as_shot_neutral: DNG_NEUTRAL,
                exposure_time: Some(exposure_time),
            };
            return write_dng(path, &mosaic);
        }
        let mut signal = Vec::with_capacity(image.len() * 3);
        for (p, px) in image.iter().enumerate() {
            let v = self.vignette(p % width, p / width, width, height);
            for c in 0..3 {
                signal.push(match px {
                    None => 0.0,
                    Some(l) => expose(l[c] * scale * v, noise, 1.0 / 65535.0, normal),
                });
            }
        }
        let time = (self.format == FileFormat::Tiff).then_some(exposure_time);
        let (w, h) = (width as u32, height as u32);
        match bits {
            8 => {
                let bytes: Vec<u8> = signal.iter().map(|&v| (linear_to_srgb(v) * 255.0).round() as u8).collect();
                match self.format {
                    FileFormat::Tiff => write_tiff8(path, width, height, 3, &bytes, time),
                    _ => {
                        image::RgbImage::from_raw(w, h, bytes).expect("size").save(path).map_err(|e| io(e.to_string()))
                    }
                }
            }
            16 => {
                let words: Vec<u16> = signal.iter().map(|&v| (black + v * (65535.0 - black)).round() as u16).collect();
                match self.format {
                    FileFormat::Tiff => write_tiff16(path, width, height, 3, &words, time),
                    _ => image::ImageBuffer::<image::Rgb<u16>, _>::from_raw(w, h, words)
                        .expect("size")
                        .save(path)
                        .map_err(|e| io(e.to_string())),
                }
            }
            _ => {
                let values: Vec<f32> = signal.iter().map(|&v| v as f32).collect();
                crate::capture::openexr::write(path, width, height, 3, &values)
            }
        }
    }

    /// The flat field of an image of `size`, where the camera vignettes: writes `flat.EXT` in
    /// `dir` and returns its name.
    pub fn write_flat_field(
        &self,
        dir: &Path,
        bits: u8,
        size: (usize, usize),
        noise: f64,
        normal: &mut dyn FnMut() -> f64,
    ) -> Result<Option<String>> {
        if self.vignetting == 0.0 {
            return Ok(None);
        }
        let file = format!("flat.{}", self.extension(bits));
        let white = vec![Some([0.8; 3]); size.0 * size.1];
        self.write_frame(&dir.join(&file), bits, size, &white, 1.0, noise / 4.0, normal, 1.0)?;
        Ok(Some(file))
    }
}
