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
//! Its pixels become observations in `observations` (bands of texel rows, in bounded memory).

pub mod decode;
pub mod near_field;
pub mod rectify;

use std::path::{Path, PathBuf};

use glam::DVec3;
use serde::Deserialize;

pub use self::decode::srgb_to_linear;
use self::near_field::NearField;
use self::rectify::{distant_corners, Plane};
pub use crate::geometry::Angles;
use crate::{Error, Result};

pub const FORMAT: &str = "tson-captures/1";
pub const MANIFEST: &str = "captures.json";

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

/// A checked capture set; its pixels are read by `observations::Bands`.
#[derive(Clone, Debug)]
pub struct CaptureSet {
    pub dir: PathBuf,
    pub manifest: Manifest,
}

fn manifest_error(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::invalid(path.display().to_string(), what.to_string())
}

impl CaptureSet {
    /// Reads and checks `DIR/captures.json` and that every image it names exists (their pixels
    /// are read by `observations::Bands`).
    pub fn open(dir: &Path) -> Result<CaptureSet> {
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path).map_err(|e| manifest_error(&path, format!("cannot read it: {e}")))?;
        let manifest: Manifest = serde_json::from_str(&text).map_err(|e| manifest_error(&path, e))?;
        if manifest.format != FORMAT {
            return Err(manifest_error(&path, format!("field `format` is `{}`; expected `{FORMAT}`", manifest.format)));
        }
        let s = &manifest.sample;
        for (name, v) in [
            ("sample.width_mm", Some(s.width_mm)),
            ("sample.height_mm", Some(s.height_mm)),
            ("sample.camera_distance_mm", s.camera_distance_mm),
            ("sample.light_distance_mm", s.light_distance_mm),
        ] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(manifest_error(&path, format!("field `{name}` must be a positive number, got {v}")));
            }
        }
        let half_diagonal = 0.5 * s.width_mm.hypot(s.height_mm);
        for (name, v) in
            [("sample.camera_distance_mm", s.camera_distance_mm), ("sample.light_distance_mm", s.light_distance_mm)]
        {
            if let Some(v) = v.filter(|&v| v <= half_diagonal) {
                return Err(manifest_error(
                    &path,
                    format!(
                        "field `{name}` = {v} mm is within the sample (its half diagonal is {half_diagonal:.1} mm)"
                    ),
                ));
            }
        }
        if manifest.images.is_empty() {
            return Err(manifest_error(&path, "field `images` is empty"));
        }
        for (j, im) in manifest.images.iter().enumerate() {
            let at = |field: &str| format!("images[{j}] ({}): field `{field}`", im.file);
            for (field, a) in [("light", im.light), ("view", im.view)] {
                if !(0.0..=90.0).contains(&a.theta) {
                    return Err(manifest_error(
                        &path,
                        format!("{} = {}° is outside [0°, 90°]", at(&format!("{field}.theta")), a.theta),
                    ));
                }
                if !a.phi.is_finite() {
                    return Err(manifest_error(&path, format!("{} must be finite", at(&format!("{field}.phi")))));
                }
            }
            if let Some(e) = im.exposure {
                if !(e.is_finite() && e > 0.0) {
                    return Err(manifest_error(
                        &path,
                        format!("{} must be a positive number, got {e}", at("exposure")),
                    ));
                }
            }
            for (field, v) in [("saturation", im.saturation), ("black", im.black)] {
                if v.is_some_and(|v| !v.is_finite()) {
                    return Err(manifest_error(&path, format!("{} must be finite", at(field))));
                }
            }
            if let Some(corners) = im.corners {
                if im.rectified != Some(false) {
                    return Err(manifest_error(
                        &path,
                        format!("{}: corners are for unrectified images (add \"rectified\": false)", at("corners")),
                    ));
                }
                if corners.iter().flatten().any(|c| !c.is_finite())
                    || rectify::Homography::square_to_quad(corners).is_none()
                {
                    return Err(manifest_error(
                        &path,
                        format!("{} = {corners:?} is not a convex quadrilateral (top-left, top-right, bottom-right, bottom-left)", at("corners")),
                    ));
                }
            }
            if im.rectified == Some(false) && im.corners.is_none() && im.view.theta >= 89.0 {
                return Err(manifest_error(
                    &path,
                    format!(
                        "{}: a view at θ = {}° cannot be rectified without corners",
                        at("rectified"),
                        im.view.theta
                    ),
                ));
            }
            if im.file.is_empty() || Path::new(&im.file).is_absolute() || im.file.split(['/', '\\']).any(|p| p == "..")
            {
                return Err(manifest_error(&path, format!("{} must name a file inside the capture set", at("file"))));
            }
            let file = dir.join(&im.file);
            if !file.is_file() {
                return Err(Error::invalid(
                    file.display().to_string(),
                    format!("named by {MANIFEST} images[{j}], does not exist"),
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
