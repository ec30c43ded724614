//! `tson captures init`: the manifest of a folder of photographs, from a table of each file's
//! light and view directions (or a rig's stage angles, turned into directions by the drivers) and
//! what the files themselves say — size, bit depth, a RAW file's black and white levels, the
//! exposure time from EXIF or the RAW metadata. Rows with the same light and view are one
//! capture's exposure bracket.
//!
//! The directions table is CSV with a header: `file,theta_i,phi_i,theta_r,phi_r` and optionally
//! `exposure` (degrees; the light's θ, φ, then the view's; a relative exposure).

use std::io::BufReader;
use std::path::Path;

use super::decode::{self, Kind};
use super::manifest::{BracketFrame, ChannelLevels, Encoding, ImageEntry, Manifest, Sample, EXPOSURE_RANGE};
use super::raw;
use crate::geometry::Angles;
use crate::table::CsvTable;
use crate::{Error, Result};

/// One photograph's place in the set: its file (relative to the set's folder), directions and,
/// where the table gives it, exposure; `at` names its row in messages.
#[derive(Clone, Debug, PartialEq)]
pub struct CaptureRow {
    pub file: String,
    pub light: Angles,
    pub view: Angles,
    pub exposure: Option<f64>,
    pub at: String,
}

/// The columns of a directions table.
pub const DIRECTIONS_HEADER: &str = "file,theta_i,phi_i,theta_r,phi_r[,exposure]";

/// Reads a directions table (`DIRECTIONS_HEADER`); errors name the file, line and column.
pub fn read_directions(path: &Path) -> Result<Vec<CaptureRow>> {
    let table = CsvTable::read(path, DIRECTIONS_HEADER)?;
    let file = table.require("file")?;
    let directions = table.direction_columns()?;
    let exposure = table.column("exposure");
    table
        .records
        .iter()
        .map(|r| {
            let [ti, pi, tr, pr] = table.directions(r, &directions)?;
            let exposure = exposure.map(|c| table.number(r, c, "exposure")).transpose()?;
            Ok(CaptureRow {
                file: r.get(file).unwrap_or("").to_string(),
                light: Angles { theta: ti, phi: pi },
                view: Angles { theta: tr, phi: pr },
                exposure,
                at: table.at(r, "file"),
            })
        })
        .collect()
}

/// What `init` found in one file.
#[derive(Clone, Debug, PartialEq)]
pub struct FileFacts {
    pub file: String,
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    /// "16-bit TIFF", "camera RAW (binned 2×2)", …
    pub format: String,
    pub encoding: Encoding,
    /// Exposure time from the file's EXIF or RAW metadata, seconds.
    pub exposure_time: Option<f64>,
    /// A RAW file's levels.
    pub black_level: Option<[f64; 3]>,
    pub white_level: Option<f64>,
}

/// Reads what a file says about itself.
pub fn file_facts(dir: &Path, file: &str) -> Result<FileFacts> {
    let path = dir.join(file);
    if !path.is_file() {
        return Err(Error::invalid(path.display().to_string(), "does not exist"));
    }
    if decode::kind_of(&path) == Kind::CameraRaw {
        let raw::RawMetadata { levels, exposure_time, size: (width, height, channels) } = raw::metadata(&path)?;
        return Ok(FileFacts {
            file: file.to_string(),
            width,
            height,
            channels,
            format: if channels == 3 { "camera RAW, binned 2×2".into() } else { "camera RAW".into() },
            encoding: Encoding::Linear,
            exposure_time,
            black_level: levels.black,
            white_level: levels.white,
        });
    }
    let d = decode::describe(&path)?;
    Ok(FileFacts {
        file: file.to_string(),
        width: d.width,
        height: d.height,
        channels: d.channels,
        format: d.format,
        encoding: d.encoding,
        exposure_time: if decode::kind_of(&path) == Kind::Image { exif_exposure_time(&path) } else { None },
        black_level: None,
        white_level: None,
    })
}

/// The EXIF exposure time of a TIFF, JPEG or PNG, seconds, where it has one.
fn exif_exposure_time(path: &Path) -> Option<f64> {
    let mut reader = BufReader::new(std::fs::File::open(path).ok()?);
    let exif = exif::Reader::new().read_from_container(&mut reader).ok()?;
    let field = exif.get_field(exif::Tag::ExposureTime, exif::In::PRIMARY)?;
    match &field.value {
        exif::Value::Rational(v) => v.first().map(|r| r.to_f64()).filter(|t| t.is_finite() && *t > 0.0),
        _ => None,
    }
}

/// How `init` writes the manifest.
#[derive(Clone, Debug)]
pub struct InitOptions {
    pub sample: Sample,
    /// Every photograph is a raw oblique view of a distant camera (`"rectified": false`).
    pub unrectified: bool,
}

/// The manifest of the photographs `rows` name in `dir`, and what each file said.
pub fn init(dir: &Path, rows: &[CaptureRow], options: &InitOptions) -> Result<(Manifest, Vec<FileFacts>)> {
    use rayon::prelude::*;
    let facts: Vec<FileFacts> = rows.par_iter().map(|r| file_facts(dir, &r.file)).collect::<Result<_>>()?;
    // Exposures: the table's where it has the column, else the files' own, for every file or none.
    let from_table = rows.iter().any(|r| r.exposure.is_some());
    let exposures: Vec<Option<f64>> = if from_table {
        rows.iter().map(|r| r.exposure).collect()
    } else {
        let times: Vec<Option<f64>> = facts.iter().map(|f| f.exposure_time).collect();
        if let Some(k) = times.iter().position(Option::is_some) {
            if let Some(j) = times.iter().position(Option::is_none) {
                return Err(Error::invalid(
                    &rows[j].at,
                    format!(
                        "{} records no exposure time, and {} does: give every file's in an `exposure` column",
                        rows[j].file, rows[k].file
                    ),
                ));
            }
        }
        times
    };
    for (r, e) in rows.iter().zip(&exposures) {
        if let Some(e) = e.filter(|e| !(EXPOSURE_RANGE.0..=EXPOSURE_RANGE.1).contains(e)) {
            return Err(Error::invalid(
                &r.at,
                format!("{}: exposure {e} is outside [{:e}, {:e}]", r.file, EXPOSURE_RANGE.0, EXPOSURE_RANGE.1),
            ));
        }
    }
    let mut images: Vec<ImageEntry> = Vec::new();
    // The image each row went into, to find a bracket's first row.
    let mut first_row: Vec<usize> = Vec::new();
    for (k, ((row, fact), exposure)) in rows.iter().zip(&facts).zip(&exposures).enumerate() {
        let same =
            images.iter().position(|im| im.light.same_direction(&row.light) && im.view.same_direction(&row.view));
        if let Some(j) = same {
            let head = first_row[j];
            let (Some(e), Some(_)) = (exposure, exposures[head]) else {
                return Err(Error::invalid(
                    &row.at,
                    format!(
                        "{} has the light and view of {}: a bracket, whose exposures must be given (an `exposure` \
                         column or EXIF exposure times)",
                        row.file, rows[head].file
                    ),
                ));
            };
            let bracket_entry = &mut images[j];
            if bracket_entry.frames().any(|(_, other)| other == *e) {
                return Err(Error::invalid(
                    &row.at,
                    format!("{}: a second exposure of {e} in the bracket of {}", row.file, rows[head].file),
                ));
            }
            let head_fact = &facts[head];
            if (fact.width, fact.height, fact.channels) != (head_fact.width, head_fact.height, head_fact.channels) {
                return Err(Error::invalid(
                    &row.at,
                    format!(
                        "{} is {}×{} with {} channel(s); {}, of the same bracket, is {}×{} with {}",
                        row.file,
                        fact.width,
                        fact.height,
                        fact.channels,
                        head_fact.file,
                        head_fact.width,
                        head_fact.height,
                        head_fact.channels
                    ),
                ));
            }
            bracket_entry.bracket.push(BracketFrame { file: row.file.clone(), exposure: *e });
            continue;
        }
        let levels = |b: [f64; 3]| {
            if b[0] == b[1] && b[1] == b[2] {
                ChannelLevels::All(b[0])
            } else {
                ChannelLevels::PerChannel(b)
            }
        };
        images.push(ImageEntry {
            exposure: *exposure,
            encoding: Some(fact.encoding),
            black_level: fact.black_level.map(levels),
            white_level: fact.white_level,
            rectified: options.unrectified.then_some(false),
            ..ImageEntry::new(row.file.clone(), row.light, row.view)
        });
        first_row.push(k);
    }
    let manifest = Manifest::new(options.sample.clone(), images);
    manifest.check(&dir.join(super::MANIFEST))?;
    Ok((manifest, facts))
}
