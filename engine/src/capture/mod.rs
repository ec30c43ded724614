//! Capture sets: a folder holding `captures.json` and the images it names, one image per (light,
//! view) direction. By default every pixel (x, y) of every image shows the same point of the
//! sample (rectified views); `"rectified": false` marks a raw oblique view of a distant camera,
//! rectified from its view direction or from the sample's four `corners` in it (`rectify`).
//! `camera_distance_mm` / `light_distance_mm` make the geometry near-field (`near_field`).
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
//!
//! Its pixels become observations in `observations` (bands of texel rows, in bounded memory);
//! `design` says which models its directions determine, `masks` how much of each capture is usable.

pub mod decode;
pub mod design;
pub mod manifest;
pub mod masks;
pub mod near_field;
pub mod rectify;

use std::path::{Path, PathBuf};

use glam::DVec3;

pub use self::decode::srgb_to_linear;
pub use self::manifest::{Encoding, ImageEntry, Manifest, Sample, FORMAT, MANIFEST};
use self::near_field::NearField;
use self::rectify::{distant_corners, Plane};
pub use crate::geometry::Angles;
use crate::{Error, Result};

/// A checked capture set; its pixels are read by `observations::Bands`.
#[derive(Clone, Debug)]
pub struct CaptureSet {
    pub dir: PathBuf,
    pub manifest: Manifest,
}

impl CaptureSet {
    /// Reads and checks `DIR/captures.json` and that every image it names exists (their pixels
    /// are read by `observations::Bands`).
    pub fn open(dir: &Path) -> Result<CaptureSet> {
        let manifest = Manifest::read(dir)?;
        let root = std::fs::canonicalize(dir).map_err(|e| Error::io(dir, e))?;
        for (j, im) in manifest.images.iter().enumerate() {
            let file = dir.join(&im.file);
            if !file.is_file() {
                return Err(Error::invalid(
                    file.display().to_string(),
                    format!("named by {MANIFEST} images[{j}], does not exist"),
                ));
            }
            // The name is inside the set (checked with the manifest); a link may still lead out.
            let resolved = std::fs::canonicalize(&file).map_err(|e| Error::io(&file, e))?;
            if !resolved.starts_with(&root) {
                return Err(Error::invalid(
                    file.display().to_string(),
                    format!(
                        "named by {MANIFEST} images[{j}], is a link to {}, outside the capture set",
                        resolved.display()
                    ),
                ));
            }
        }
        Ok(CaptureSet { dir: dir.to_path_buf(), manifest })
    }

    /// (light, view) of each capture, from the sample's centre.
    pub fn directions(&self) -> Vec<(DVec3, DVec3)> {
        self.manifest.images.iter().map(|im| (im.light.direction(), im.view.direction())).collect()
    }

    pub fn near_field(&self) -> NearField {
        NearField {
            camera_mm: self.manifest.sample.camera_distance_mm,
            light_mm: self.manifest.sample.light_distance_mm,
        }
    }

    /// (light, view) of each capture as texel `i` of a `grid` sees them.
    pub fn texel_directions(&self, grid: (usize, usize), i: usize) -> Vec<(DVec3, DVec3)> {
        let s = &self.manifest.sample;
        let p = NearField::texel_position(i % grid.0, i / grid.0, grid, (s.width_mm, s.height_mm));
        self.near_field().texel_pairs(&self.directions(), p)
    }

    fn is_rectified(im: &ImageEntry) -> bool {
        im.rectified != Some(false)
    }

    /// The texel grid (width, height) and channel count (1 if every image is gray, else 3), from
    /// the images' headers: the size of the rectified images, which must all agree; with none,
    /// the first image's width and the sample's aspect ratio.
    pub fn grid(&self) -> Result<(usize, usize, usize)> {
        use rayon::prelude::*;
        let headers: Vec<(usize, usize, usize)> =
            self.manifest.images.par_iter().map(|im| decode::probe(&self.dir.join(&im.file))).collect::<Result<_>>()?;
        let channels = if headers.iter().all(|h| h.2 == 1) { 1 } else { 3 };
        let images = &self.manifest.images;
        let first = images.iter().position(Self::is_rectified);
        let grid = match first {
            Some(f) => {
                let (width, height) = (headers[f].0, headers[f].1);
                for (h, im) in headers.iter().zip(images).filter(|(_, im)| Self::is_rectified(im)) {
                    if (h.0, h.1) != (width, height) {
                        return Err(Error::invalid(
                            self.dir.join(&im.file).display().to_string(),
                            format!(
                                "is {}×{} pixels; the first image, {}, is {width}×{height}",
                                h.0, h.1, images[f].file
                            ),
                        ));
                    }
                }
                (width, height)
            }
            None => {
                let s = &self.manifest.sample;
                let width = headers[0].0;
                (width, ((width as f64 * s.height_mm / s.width_mm).round() as usize).max(1))
            }
        };
        Ok((grid.0, grid.1, channels))
    }

    /// Image j decoded and, if raw, rectified onto the texel grid.
    pub(crate) fn rectified_plane(&self, j: usize, grid: (usize, usize)) -> Result<Plane> {
        let im = &self.manifest.images[j];
        let path = self.dir.join(&im.file);
        let plane = decode::decode(&path, im)?;
        if Self::is_rectified(im) {
            return Ok(plane);
        }
        let s = &self.manifest.sample;
        let corners = im.corners.unwrap_or_else(|| {
            distant_corners(im.view.direction(), s.width_mm, s.height_mm, (plane.width, plane.height))
        });
        plane.rectify(corners, grid.0, grid.1).ok_or_else(|| {
            Error::invalid(
                path.display().to_string(),
                format!("images[{j}]: its corners {corners:?} cannot be rectified"),
            )
        })
    }
}
