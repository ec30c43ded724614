//! The capture manifest, `captures.json` (format `tson-captures/1`): the sample, the cameras'
//! calibration frames, and per image its file (or exposure bracket), light and view directions and
//! how to read its pixels. One set of types with one
//! reader (`Manifest::read`, which checks every field and names the one at fault) and one writer
//! (`Manifest::write`, whole or not at all); `tson simulate` and `tson acquire` write it, the fit,
//! the analyses and the viewer read it. Every field is described in docs/capture-format.md.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::rectify;
pub use crate::geometry::Angles;
use crate::{Error, Result};

pub const FORMAT: &str = "tson-captures/1";
pub const MANIFEST: &str = "captures.json";

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    Srgb,
    Linear,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sample {
    pub name: String,
    pub width_mm: f64,
    pub height_mm: f64,
    /// Near-field geometry: the light and view directions then vary over the texels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_distance_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub light_distance_mm: Option<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ImageEntry {
    pub file: String,
    pub light: Angles,
    pub view: Angles,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exposure: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub encoding: Option<Encoding>,
    /// Raw pixel value at or above which a channel is saturated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub saturation: Option<f64>,
    /// Raw pixel value at or below which a channel is black (no signal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub black: Option<f64>,
    /// false: a raw oblique view of a distant camera, to be rectified from the view direction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rectified: Option<bool>,
    /// The sample's four corners in an unrectified image, pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corners: Option<[[f64; 2]; 4]>,
    /// The camera (a key of `Manifest::cameras`) whose levels and calibration frames apply.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<String>,
    /// Raw value of no light, subtracted per channel (else the camera's, else the RAW file's, else 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub black_level: Option<ChannelLevels>,
    /// Raw value of full scale (else the camera's, else the RAW file's, else the format's maximum).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub white_level: Option<f64>,
    /// Per-channel multipliers (else the camera's, else a RAW file's as-shot balance, else 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub white_balance: Option<[f64; 3]>,
    /// Further exposures of the same capture, merged with `file` per pixel (`capture::bracket`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bracket: Vec<BracketFrame>,
    /// In a bracket, the signal (fraction of full scale) below which an exposure is left out where
    /// another measured the pixel above it (else the camera's, else `bracket::NOISE_FLOOR`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_floor: Option<f64>,
}

/// One more exposure of a capture: its file and exposure (relative, as `ImageEntry::exposure`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BracketFrame {
    pub file: String,
    pub exposure: f64,
}

/// A level given once for every channel or per channel (red, green, blue).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum ChannelLevels {
    All(f64),
    PerChannel([f64; 3]),
}

impl ChannelLevels {
    pub fn per_channel(self) -> [f64; 3] {
        match self {
            ChannelLevels::All(v) => [v; 3],
            ChannelLevels::PerChannel(v) => v,
        }
    }
}

/// A camera's levels and calibration frames, shared by the images that name it.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub black_level: Option<ChannelLevels>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub white_level: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub white_balance: Option<[f64; 3]>,
    /// An image of a uniform white target through the same lens and lamp: divided out (normalized
    /// to 1 at its centre per channel), it removes vignetting and the lamp's non-uniformity.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flat_field: Option<String>,
    /// An exposure with no light (lens capped, at the images' exposure time): subtracted pixel by
    /// pixel from each image in place of its black level.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dark_frame: Option<String>,
    /// The noise floor of its images' brackets (`ImageEntry::noise_floor`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_floor: Option<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub format: String,
    pub sample: Sample,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub cameras: BTreeMap<String, Camera>,
    pub images: Vec<ImageEntry>,
}

impl ImageEntry {
    /// An image of `file` under `light` and `view`, everything else by default.
    pub fn new(file: impl Into<String>, light: Angles, view: Angles) -> ImageEntry {
        ImageEntry {
            file: file.into(),
            light,
            view,
            exposure: None,
            encoding: None,
            saturation: None,
            black: None,
            rectified: None,
            corners: None,
            camera: None,
            black_level: None,
            white_level: None,
            white_balance: None,
            bracket: Vec::new(),
            noise_floor: None,
        }
    }

    /// Every file of the capture with its exposure: `file`, then the bracket's.
    pub fn frames(&self) -> impl Iterator<Item = (&str, f64)> {
        std::iter::once((self.file.as_str(), self.exposure.unwrap_or(1.0)))
            .chain(self.bracket.iter().map(|b| (b.file.as_str(), b.exposure)))
    }
}

/// The exposures a manifest may give (relative: any unit, one for the whole set).
pub const EXPOSURE_RANGE: (f64, f64) = (1e-9, 1e9);

fn manifest_error(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::invalid(path.display().to_string(), what.to_string())
}

impl Manifest {
    /// A manifest of `images` of `sample`, in this format.
    pub fn new(sample: Sample, images: Vec<ImageEntry>) -> Manifest {
        Manifest { format: FORMAT.to_string(), sample, cameras: BTreeMap::new(), images }
    }

    /// The camera whose levels and frames apply to image j: the one it names, or the set's only
    /// camera (`check` refuses an image without one in a set of several).
    pub fn camera_of(&self, j: usize) -> Option<&Camera> {
        self.camera_name_of(j).and_then(|name| self.cameras.get(name))
    }

    /// The noise floor of image j's bracket: its own, else its camera's, else `bracket::NOISE_FLOOR`.
    pub fn noise_floor_of(&self, j: usize) -> f64 {
        self.images[j]
            .noise_floor
            .or(self.camera_of(j).and_then(|c| c.noise_floor))
            .unwrap_or(super::bracket::NOISE_FLOOR)
    }

    /// The name of image j's camera (see `camera_of`).
    pub fn camera_name_of(&self, j: usize) -> Option<&str> {
        match &self.images[j].camera {
            Some(name) => Some(name.as_str()),
            None if self.cameras.len() == 1 => self.cameras.keys().next().map(String::as_str),
            None => None,
        }
    }

    /// Every file the set names: the images', their brackets', the cameras' frames, each with
    /// where it is named.
    pub fn files(&self) -> Vec<(String, &str)> {
        let mut out = Vec::new();
        for (j, im) in self.images.iter().enumerate() {
            out.push((format!("images[{j}]"), im.file.as_str()));
            for (b, frame) in im.bracket.iter().enumerate() {
                out.push((format!("images[{j}].bracket[{b}]"), frame.file.as_str()));
            }
        }
        for (name, camera) in &self.cameras {
            for (field, file) in [("flat_field", &camera.flat_field), ("dark_frame", &camera.dark_frame)] {
                if let Some(file) = file {
                    out.push((format!("cameras.{name}.{field}"), file.as_str()));
                }
            }
        }
        out
    }

    /// Reads and checks `DIR/captures.json` (the fields only: `CaptureSet::open` checks the files).
    pub fn read(dir: &Path) -> Result<Manifest> {
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path).map_err(|e| manifest_error(&path, format!("cannot read it: {e}")))?;
        let manifest: Manifest = serde_json::from_str(&text).map_err(|e| manifest_error(&path, e))?;
        manifest.check(&path)?;
        Ok(manifest)
    }

    /// Writes `DIR/captures.json` whole or not at all.
    pub fn write(&self, dir: &Path) -> Result<()> {
        self.check(&dir.join(MANIFEST))?;
        let text = serde_json::to_string_pretty(self).expect("a manifest serializes") + "\n";
        crate::files::write_atomic(&dir.join(MANIFEST), text)
    }

    /// Every field in its domain; `path` names the file in the messages.
    pub fn check(&self, path: &Path) -> Result<()> {
        let manifest = self;
        if manifest.format != FORMAT {
            return Err(manifest_error(path, format!("field `format` is `{}`; expected `{FORMAT}`", manifest.format)));
        }
        let s = &manifest.sample;
        for (name, v) in [
            ("sample.width_mm", Some(s.width_mm)),
            ("sample.height_mm", Some(s.height_mm)),
            ("sample.camera_distance_mm", s.camera_distance_mm),
            ("sample.light_distance_mm", s.light_distance_mm),
        ] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(manifest_error(path, format!("field `{name}` must be a positive number, got {v}")));
            }
        }
        let half_diagonal = 0.5 * s.width_mm.hypot(s.height_mm);
        for (name, v) in
            [("sample.camera_distance_mm", s.camera_distance_mm), ("sample.light_distance_mm", s.light_distance_mm)]
        {
            if let Some(v) = v.filter(|&v| v <= half_diagonal) {
                return Err(manifest_error(
                    path,
                    format!(
                        "field `{name}` = {v} mm is within the sample (its half diagonal is {half_diagonal:.1} mm)"
                    ),
                ));
            }
        }
        if manifest.images.is_empty() {
            return Err(manifest_error(path, "field `images` is empty"));
        }
        for (j, im) in manifest.images.iter().enumerate() {
            let at = |field: &str| format!("images[{j}] ({}): field `{field}`", im.file);
            for (field, a) in [("light", im.light), ("view", im.view)] {
                if !(0.0..=90.0).contains(&a.theta) {
                    return Err(manifest_error(
                        path,
                        format!("{} = {}° is outside [0°, 90°]", at(&format!("{field}.theta")), a.theta),
                    ));
                }
                if !(a.phi.abs() <= 360.0) {
                    return Err(manifest_error(
                        path,
                        format!("{} = {}° is outside [−360°, 360°]", at(&format!("{field}.phi")), a.phi),
                    ));
                }
            }
            if let Some(e) = im.exposure {
                if !(EXPOSURE_RANGE.0..=EXPOSURE_RANGE.1).contains(&e) {
                    return Err(manifest_error(
                        path,
                        format!(
                            "{} = {e} is outside [{:e}, {:e}] (a relative exposure: the pixel value is divided by it)",
                            at("exposure"),
                            EXPOSURE_RANGE.0,
                            EXPOSURE_RANGE.1
                        ),
                    ));
                }
            }
            check_noise_floor(path, &at("noise_floor"), im.noise_floor)?;
            for (field, v) in [("saturation", im.saturation), ("black", im.black)] {
                if v.is_some_and(|v| !v.is_finite()) {
                    return Err(manifest_error(path, format!("{} must be finite", at(field))));
                }
            }
            if let (Some(s), Some(b)) = (im.saturation, im.black) {
                if s <= b {
                    return Err(manifest_error(
                        path,
                        format!(
                            "{}: saturation {s} is at or below the black level {b}: every pixel would be masked",
                            at("saturation")
                        ),
                    ));
                }
            }
            if let Some(k) = manifest.images[..j]
                .iter()
                .position(|other| other.light.same_direction(&im.light) && other.view.same_direction(&im.view))
            {
                return Err(manifest_error(
                    path,
                    format!(
                        "images[{j}] ({}): the same light and view as images[{k}] ({})",
                        im.file, manifest.images[k].file
                    ),
                ));
            }
            if let Some(corners) = im.corners {
                if im.rectified != Some(false) {
                    return Err(manifest_error(
                        path,
                        format!("{}: corners are for unrectified images (add \"rectified\": false)", at("corners")),
                    ));
                }
                if corners.iter().flatten().any(|c| !c.is_finite())
                    || rectify::Homography::square_to_quad(corners).is_none()
                {
                    return Err(manifest_error(
                        path,
                        format!("{} = {corners:?} is not a convex quadrilateral (top-left, top-right, bottom-right, bottom-left)", at("corners")),
                    ));
                }
            }
            if im.rectified == Some(false) && im.corners.is_none() && im.view.theta >= 89.0 {
                return Err(manifest_error(
                    path,
                    format!(
                        "{}: a view at θ = {}° cannot be rectified without corners",
                        at("rectified"),
                        im.view.theta
                    ),
                ));
            }
            check_levels(path, &|field| at(field), im.black_level, im.white_level, im.white_balance)?;
            if im.encoding == Some(Encoding::Srgb) && im.black_level.is_some_and(|b| b.per_channel() != [0.0; 3]) {
                return Err(manifest_error(
                    path,
                    format!(
                        "{}: a black level is subtracted from linear values; an sRGB image's black is 0 \
                         (give \"encoding\": \"linear\" or leave the level out)",
                        at("black_level")
                    ),
                ));
            }
            match &im.camera {
                Some(name) if !manifest.cameras.contains_key(name) => {
                    return Err(manifest_error(
                        path,
                        format!(
                            "{} = `{name}` is not a key of `cameras` (which has: {})",
                            at("camera"),
                            manifest.cameras.keys().cloned().collect::<Vec<_>>().join(", ")
                        ),
                    ));
                }
                None if manifest.cameras.len() > 1 => {
                    return Err(manifest_error(
                        path,
                        format!("{}: the set has {} cameras; name this image's", at("camera"), manifest.cameras.len()),
                    ));
                }
                _ => {}
            }
            for (b, frame) in im.bracket.iter().enumerate() {
                if !(EXPOSURE_RANGE.0..=EXPOSURE_RANGE.1).contains(&frame.exposure) {
                    return Err(manifest_error(
                        path,
                        format!(
                            "{} = {} is outside [{:e}, {:e}]",
                            at(&format!("bracket[{b}].exposure")),
                            frame.exposure,
                            EXPOSURE_RANGE.0,
                            EXPOSURE_RANGE.1
                        ),
                    ));
                }
            }
        }
        for (name, camera) in &manifest.cameras {
            let at = |field: &str| format!("cameras.{name}: field `{field}`");
            check_levels(path, &|field| at(field), camera.black_level, camera.white_level, camera.white_balance)?;
            check_noise_floor(path, &at("noise_floor"), camera.noise_floor)?;
        }
        let files = manifest.files();
        for (k, (at, file)) in files.iter().enumerate() {
            if file.is_empty() || Path::new(file).is_absolute() || file.split(['/', '\\']).any(|p| p == "..") {
                return Err(manifest_error(path, format!("{at} ({file}): must name a file inside the capture set")));
            }
            if let Some((earlier, _)) = files[..k].iter().find(|(_, other)| other == file) {
                return Err(manifest_error(path, format!("{at} ({file}): the same file as {earlier}")));
            }
        }
        Ok(())
    }
}

/// A noise floor in [0, 1): a fraction of full scale; `at` names the field.
fn check_noise_floor(path: &Path, at: &str, floor: Option<f64>) -> Result<()> {
    match floor {
        Some(f) if !(0.0..1.0).contains(&f) => {
            Err(manifest_error(path, format!("{at} = {f} is outside [0, 1) (a fraction of full scale)")))
        }
        _ => Ok(()),
    }
}

/// Levels in their domains: a black level finite and at least 0, a white level above it, white
/// balance multipliers positive; `at(field)` names the field.
fn check_levels(
    path: &Path,
    at: &dyn Fn(&str) -> String,
    black: Option<ChannelLevels>,
    white: Option<f64>,
    balance: Option<[f64; 3]>,
) -> Result<()> {
    if let Some(b) = black.map(ChannelLevels::per_channel) {
        if b.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(manifest_error(path, format!("{} = {b:?} must be finite and at least 0", at("black_level"))));
        }
        if let Some(w) = white.filter(|w| b.iter().any(|v| w <= v)) {
            return Err(manifest_error(
                path,
                format!("{}: {w} is at or below the black level {b:?}: no signal would be left", at("white_level")),
            ));
        }
    }
    if let Some(w) = white.filter(|w| !(w.is_finite() && *w > 0.0)) {
        return Err(manifest_error(path, format!("{} = {w} must be a positive number", at("white_level"))));
    }
    if let Some(wb) = balance.filter(|wb| wb.iter().any(|v| !(v.is_finite() && *v > 0.0))) {
        return Err(manifest_error(
            path,
            format!("{} = {wb:?}: each multiplier must be positive", at("white_balance")),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn angles(theta: f64, phi: f64) -> Angles {
        Angles { theta, phi }
    }

    #[test]
    fn a_manifest_round_trips_through_its_file() {
        let dir = tempfile::tempdir().unwrap();
        let sample = Sample {
            name: "brick".into(),
            width_mm: 50.0,
            height_mm: 40.0,
            camera_distance_mm: Some(150.0),
            light_distance_mm: None,
        };
        let full = ImageEntry {
            exposure: Some(0.25),
            encoding: Some(Encoding::Srgb),
            saturation: Some(250.0),
            black: Some(2.0),
            rectified: Some(false),
            corners: Some([[1.0, 2.0], [30.0, 2.0], [30.0, 25.0], [1.0, 25.0]]),
            ..ImageEntry::new("images/001.png", angles(37.4, 180.0), angles(49.9, -85.3))
        };
        let plain = ImageEntry::new("000.png", angles(17.5, 180.0), angles(0.0, 0.0));
        let manifest = Manifest::new(sample, vec![plain, full]);
        manifest.write(dir.path()).unwrap();
        assert_eq!(Manifest::read(dir.path()).unwrap(), manifest);
        // Fields left at their defaults are not written.
        let text = std::fs::read_to_string(dir.path().join(MANIFEST)).unwrap();
        assert_eq!(text.matches("\"exposure\"").count(), 1, "{text}");
        assert!(!text.contains("light_distance_mm"), "{text}");
    }

    #[test]
    fn the_writer_refuses_what_the_reader_would() {
        let dir = tempfile::tempdir().unwrap();
        let bad =
            Manifest::new(small_sample(), vec![ImageEntry::new("../outside.png", angles(10.0, 0.0), angles(0.0, 0.0))]);
        let e = bad.write(dir.path()).unwrap_err().to_string();
        assert!(e.contains("images[0]") && e.contains("inside the capture set"), "{e}");
        assert!(!dir.path().join(MANIFEST).exists());
        // A noise floor is a fraction of full scale, on an image or a camera.
        let image =
            ImageEntry { noise_floor: Some(1.5), ..ImageEntry::new("a.png", angles(10.0, 0.0), angles(0.0, 0.0)) };
        let e = Manifest::new(bad.sample.clone(), vec![image]).write(dir.path()).unwrap_err().to_string();
        assert!(e.contains("images[0] (a.png): field `noise_floor` = 1.5 is outside [0, 1)"), "{e}");
        let mut camera =
            Manifest::new(bad.sample.clone(), vec![ImageEntry::new("a.png", angles(10.0, 0.0), angles(0.0, 0.0))]);
        camera.cameras.insert("lab".into(), Camera { noise_floor: Some(-0.1), ..Camera::default() });
        let e = camera.write(dir.path()).unwrap_err().to_string();
        assert!(e.contains("cameras.lab: field `noise_floor` = -0.1"), "{e}");
    }

    /// A 50 mm square sample.
    fn small_sample() -> Sample {
        Sample { name: "x".into(), width_mm: 50.0, height_mm: 50.0, camera_distance_mm: None, light_distance_mm: None }
    }

    #[test]
    fn a_noise_floor_is_the_image_s_else_its_camera_s_else_the_default() {
        let image = |file: &str, floor: Option<f64>, camera: Option<&str>| ImageEntry {
            noise_floor: floor,
            camera: camera.map(String::from),
            ..ImageEntry::new(file, angles(10.0, 0.0), angles(0.0, 0.0))
        };
        let mut m = Manifest::new(
            small_sample(),
            vec![
                image("own.png", Some(0.01), Some("lab")),
                image("camera.png", None, Some("lab")),
                image("none.png", None, Some("field")),
                image("off.png", Some(0.0), Some("lab")),
            ],
        );
        m.cameras.insert("lab".into(), Camera { noise_floor: Some(0.002), ..Camera::default() });
        m.cameras.insert("field".into(), Camera::default());
        let floors: Vec<f64> = (0..4).map(|j| m.noise_floor_of(j)).collect();
        assert_eq!(floors, [0.01, 0.002, super::super::bracket::NOISE_FLOOR, 0.0]);
        // One camera is every image's without naming it.
        m.cameras.remove("field");
        m.images[2].camera = None;
        assert_eq!(m.noise_floor_of(2), 0.002);
    }
}
