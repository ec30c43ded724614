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
//! Images are PNG, TIFF or JPEG (8- or 16-bit, gray or RGB), OpenEXR or float TIFF (RGB), or
//! camera RAW (`raw`: binned 2×2), read as stored (`decode`) and turned into relative radiance
//! with their black and white levels, white balance and the camera's calibration frames
//! (`radiance`, `calibration`); an image may be an exposure bracket, merged per pixel with a
//! weight (`bracket`). Channels saturated or black are masked. `init` writes a manifest for a
//! folder of photographs. Input files are only read; docs/capture-format.md describes every field.
//!
//! Its pixels become observations in `observations` (bands of texel rows, in bounded memory);
//! `design` says which models its directions determine, `masks` how much of each capture is usable.

pub mod bracket;
pub mod calibration;
pub mod check;
pub mod convert;
pub mod decode;
pub mod design;
pub mod dng;
pub mod init;
pub mod manifest;
pub mod masks;
pub mod near_field;
pub mod openexr;
pub mod radiance;
pub mod raw;
pub mod rectify;
pub mod stored;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use glam::DVec3;

pub use self::decode::srgb_to_linear;
pub use self::manifest::{
    BracketFrame, Camera, ChannelLevels, Encoding, ImageEntry, Manifest, Sample, FORMAT, MANIFEST,
};
use self::near_field::NearField;
use self::radiance::{CameraFrames, Given, Radiance};
use self::rectify::{distant_corners, Plane};
use self::stored::FileLevels;
pub use crate::geometry::Angles;
use crate::{Error, Result};

/// A checked capture set; its pixels are read by `observations::Bands`.
#[derive(Clone, Debug)]
pub struct CaptureSet {
    pub dir: PathBuf,
    pub manifest: Manifest,
    /// The cameras' calibration frames, read on first use and shared by every image.
    frames: Arc<Mutex<Option<Arc<FramesByCamera>>>>,
}

/// Each camera's calibration frames, by its name in the manifest.
type FramesByCamera = BTreeMap<String, CameraFrames>;

impl CaptureSet {
    /// Reads and checks `DIR/captures.json` and that every image it names exists (their pixels
    /// are read by `observations::Bands`).
    pub fn open(dir: &Path) -> Result<CaptureSet> {
        let manifest = Manifest::read(dir)?;
        let root = std::fs::canonicalize(dir).map_err(|e| Error::io(dir, e))?;
        for (at, name) in manifest.files() {
            let file = dir.join(name);
            if !file.is_file() {
                return Err(Error::invalid(
                    file.display().to_string(),
                    format!("named by {MANIFEST} {at}, does not exist"),
                ));
            }
            // The name is inside the set (checked with the manifest); a link may still lead out.
            let resolved = std::fs::canonicalize(&file).map_err(|e| Error::io(&file, e))?;
            if !resolved.starts_with(&root) {
                return Err(Error::invalid(
                    file.display().to_string(),
                    format!("named by {MANIFEST} {at}, is a link to {}, outside the capture set", resolved.display()),
                ));
            }
        }
        Ok(CaptureSet { dir: dir.to_path_buf(), manifest, frames: Arc::default() })
    }

    /// Whether any capture is an exposure bracket: its observations then carry weights.
    pub fn has_weights(&self) -> bool {
        self.manifest.images.iter().any(|im| !im.bracket.is_empty())
    }

    fn frames(&self) -> Result<Arc<FramesByCamera>> {
        let mut frames = self.frames.lock().expect("frames");
        if let Some(f) = frames.as_ref() {
            return Ok(f.clone());
        }
        let loaded = Arc::new(calibration::load(&self.dir, &self.manifest)?);
        *frames = Some(loaded.clone());
        Ok(loaded)
    }

    /// Image j's relative radiance as its camera took it (before rectification): its file, or its
    /// exposure bracket merged, read with its levels and its camera's frames.
    pub fn capture_plane(&self, j: usize) -> Result<Plane> {
        self.capture_rows(j, None).map(Radiance::into_plane)
    }

    /// `capture_plane` of the rows `rows` only (None: all), a file without calibration frames or
    /// bracket kept as its raw values (`radiance::radiance`): an OpenEXR file is read by rows
    /// (`decode::read_rows`), the others whole.
    fn capture_rows(&self, j: usize, rows: Option<std::ops::Range<usize>>) -> Result<Radiance> {
        let im = &self.manifest.images[j];
        let frames = self.frames()?;
        let none = CameraFrames::default();
        let camera_frames = self.manifest.camera_name_of(j).and_then(|n| frames.get(n)).unwrap_or(&none);
        let given = Given::of_image(im, self.manifest.camera_of(j));
        let mut frames_read: Vec<(Radiance, f64)> = Vec::with_capacity(1 + im.bracket.len());
        // The first file's size as stored (all its rows): the bracket's others must have it.
        let mut first_size = None;
        for (b, (file, exposure)) in im.frames().enumerate() {
            let path = self.dir.join(file);
            let saturation = |f: &FileLevels| given.saturation(f, None);
            let stored = match &rows {
                None => decode::read(&path, &saturation)?,
                Some(rows) => decode::read_rows(&path, &saturation, rows.clone())?,
            };
            let file_size = (stored.width, stored.file_height, stored.channels);
            let levels = given.resolve(&stored, exposure);
            let read = radiance::radiance(stored, &levels, camera_frames, &path)?;
            if let Some(first) = first_size {
                if file_size != first {
                    return Err(Error::invalid(
                        path.display().to_string(),
                        format!(
                            "images[{j}].bracket[{}]: is {}×{} with {} channel(s); the bracket's first file, {}, \
                             is {}×{} with {}",
                            b - 1,
                            file_size.0,
                            file_size.1,
                            file_size.2,
                            im.file,
                            first.0,
                            first.1,
                            first.2
                        ),
                    ));
                }
            }
            first_size.get_or_insert(file_size);
            frames_read.push((read, exposure));
        }
        if frames_read.len() == 1 {
            return Ok(frames_read.pop().expect("one").0);
        }
        let planes: Vec<(Plane, f64)> = frames_read.into_iter().map(|(r, e)| (r.into_plane(), e)).collect();
        Ok(Radiance::Plane(bracket::merge(&planes, self.manifest.noise_floor_of(j))))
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
        self.rectified_rows(j, grid, 0..grid.1).map(Radiance::into_plane)
    }

    /// The texel rows `rows` of `rectified_plane`: a rectified image read by rows (only an
    /// OpenEXR file's chunks that hold them are decoded) and kept as its raw values where it can
    /// be (`capture_rows`), a raw view rectified whole and cropped.
    pub(crate) fn rectified_rows(
        &self,
        j: usize,
        grid: (usize, usize),
        rows: std::ops::Range<usize>,
    ) -> Result<Radiance> {
        let im = &self.manifest.images[j];
        let path = self.dir.join(&im.file);
        if Self::is_rectified(im) {
            let whole = rows == (0..grid.1);
            return self.capture_rows(j, (!whole).then_some(rows));
        }
        let plane = self.rectified_whole(j, grid, &path)?;
        Ok(Radiance::Plane(if rows == (0..grid.1) { plane } else { plane.rows(rows) }))
    }

    fn rectified_whole(&self, j: usize, grid: (usize, usize), path: &Path) -> Result<Plane> {
        let im = &self.manifest.images[j];
        let plane = self.capture_plane(j)?;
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
