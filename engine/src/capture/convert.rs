//! A capture set rewritten once as OpenEXR, so that a band of its texel rows can be read alone
//! (`openexr::read` decodes only the chunks that hold the rows). PNG, TIFF, JPEG and camera RAW
//! compress an image as one stream whose rows can only be reached by decoding those above them:
//! a distributed fit in N bands decodes each such image N times, the converted set once in all
//! (its rectified images; a raw oblique view is rectified whole, in any format).
//!
//! Every file the manifest names (images, bracket frames, flat fields, dark frames) becomes a
//! float OpenEXR of the values it stores — raw values, exactly (every 16-bit integer is an f32),
//! a RAW file's after its 2×2 binning — and each entry states the levels the original was read
//! with, so that the converted set means the same, value for value:
//!
//! ```text
//! black_level, white_balance, encoding   explicit (as resolved from the entry, its camera, the file)
//! white_level                            explicit where the original had one (given, file, format)
//! saturation                             every raw value at or above it written as +∞ (saturated)
//! black, exposure, corners, …            unchanged (raw units, or not levels at all)
//! ```
//!
//! A flat field is written as the radiance it is read as, and its camera's levels are dropped (the
//! images state theirs); dark frames hold raw offsets and are written as they are.

use std::collections::BTreeSet;
use std::path::Path;

use super::decode;
use super::manifest::{ChannelLevels, Encoding};
use super::openexr;
use super::radiance::{to_radiance, CameraFrames, Given, Levels};
use super::stored::{Stored, Values};
use super::CaptureSet;
use crate::files::{OutputFolder, StagedDir};
use crate::{Error, Result};

/// What a conversion did.
#[derive(Clone, Debug, PartialEq)]
pub struct Converted {
    /// Files written (images, bracket frames, calibration frames).
    pub files: usize,
    /// Bytes of raw pixel data decoded from the originals.
    pub decoded_bytes: u64,
    /// Bytes of the OpenEXR files written.
    pub written_bytes: u64,
}

/// The levels of an image's files, less the exposure (which each frame keeps).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Stated {
    black_level: [f64; 3],
    white_level: Option<f64>,
    saturation: f64,
    encoding: Encoding,
    white_balance: [f64; 3],
}

impl Stated {
    /// The fields where `self` differs from `other`, named with both values.
    fn differences(&self, other: &Stated) -> String {
        let mut out = Vec::new();
        let mut field = |name: &str, a: String, b: String| {
            if a != b {
                out.push(format!("{name} {a} here, {b} there"));
            }
        };
        field("black_level", format!("{:?}", self.black_level), format!("{:?}", other.black_level));
        field("white_level", format!("{:?}", self.white_level), format!("{:?}", other.white_level));
        field("saturation", format!("{}", self.saturation), format!("{}", other.saturation));
        field("encoding", format!("{:?}", self.encoding), format!("{:?}", other.encoding));
        field("white_balance", format!("{:?}", self.white_balance), format!("{:?}", other.white_balance));
        out.join(", ")
    }

    fn of(levels: &Levels, given: &Given, stored: &Stored) -> Stated {
        Stated {
            black_level: levels.black_level,
            white_level: given.white_of(stored),
            saturation: levels.saturation,
            encoding: levels.encoding,
            white_balance: levels.white_balance,
        }
    }
}

/// Writes `set` converted to OpenEXR into the folder `out` (whole or not at all).
pub fn convert_to_openexr(set: &CaptureSet, out: OutputFolder<'_>) -> Result<Converted> {
    let staged = StagedDir::new(OutputFolder { kind: "captures", ..out })?;
    let original = &set.manifest;
    let mut manifest = original.clone();
    let mut done = Converted { files: 0, decoded_bytes: 0, written_bytes: 0 };
    let mut names = BTreeSet::new();
    let mut write = |file: &str, stored: &Stored, saturation: f64, done: &mut Converted| -> Result<String> {
        let name = Path::new(file).with_extension("exr").to_string_lossy().into_owned();
        if !names.insert(name.clone()) {
            return Err(Error::invalid(
                set.dir.join(file).display().to_string(),
                format!("converts to {name}, as another file of the set does: rename one of them"),
            ));
        }
        let path = staged.path().join(&name);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        let raw = |v: f32| if f64::from(v) >= saturation { f32::INFINITY } else { v };
        let values: Vec<f32> = match &stored.values {
            Values::Int { values, .. } => values.iter().map(|&v| raw(f32::from(v))).collect(),
            Values::Float(values) => values.iter().map(|&v| raw(v)).collect(),
        };
        openexr::write(&path, stored.width, stored.height, stored.channels, &values)?;
        done.files += 1;
        done.decoded_bytes += stored.raw_bytes;
        done.written_bytes += std::fs::metadata(&path).map_err(|e| Error::io(&path, e))?.len();
        Ok(name)
    };
    for camera in manifest.cameras.values_mut() {
        let given = Given::of_frame(camera);
        if let Some(file) = camera.dark_frame.clone() {
            let stored = decode::read(&set.dir.join(&file), &|f| given.saturation(f, None))?;
            camera.dark_frame = Some(write(&file, &stored, f64::INFINITY, &mut done)?);
        }
        if let Some(file) = camera.flat_field.clone() {
            // The flat field as the radiance it is read as (its normalization is linear): raw
            // values of black 0 and no white level, which the converted camera states.
            let path = set.dir.join(&file);
            let stored = decode::read(&path, &|f| given.saturation(f, None))?;
            let plane = to_radiance(&stored, &given.resolve(&stored, 1.0), &CameraFrames::default(), &path)?;
            let radiance = Stored { values: Values::Float(plane.values), ..stored };
            camera.flat_field = Some(write(&file, &radiance, f64::INFINITY, &mut done)?);
        }
        // The images state their own levels; the camera's would now apply to the flat alone.
        camera.black_level = None;
        camera.white_level = None;
    }
    for (j, im) in manifest.images.iter_mut().enumerate() {
        let given = Given::of_image(&original.images[j], original.camera_of(j));
        let mut first: Option<Stated> = None;
        let frames: Vec<(String, f64)> = original.images[j].frames().map(|(f, e)| (f.to_string(), e)).collect();
        let mut written = Vec::with_capacity(frames.len());
        for (b, (file, exposure)) in frames.iter().enumerate() {
            let path = set.dir.join(file);
            let stored = decode::read(&path, &|f| given.saturation(f, None))?;
            let stated = Stated::of(&given.resolve(&stored, *exposure), &given, &stored);
            match first {
                Some(f) if f != stated => {
                    return Err(Error::invalid(
                        path.display().to_string(),
                        format!(
                            "images[{j}].bracket[{}]: is read with other levels than the bracket's first file, {} \
                             ({}); one entry cannot state both: give the entry its levels",
                            b - 1,
                            frames[0].0,
                            stated.differences(&f)
                        ),
                    ))
                }
                _ => first = Some(stated),
            }
            written.push(write(file, &stored, stated.saturation, &mut done)?);
        }
        let stated = first.expect("an image has a file");
        im.file = written[0].clone();
        for (frame, name) in im.bracket.iter_mut().zip(&written[1..]) {
            frame.file = name.clone();
        }
        im.black_level = Some(ChannelLevels::PerChannel(stated.black_level));
        im.white_level = stated.white_level;
        im.white_balance = Some(stated.white_balance);
        im.encoding = Some(stated.encoding);
        // Raw values at or above the saturation are +∞ in the files: none is left to judge.
        im.saturation = None;
    }
    manifest.write(staged.path())?;
    staged.commit()?;
    Ok(done)
}
