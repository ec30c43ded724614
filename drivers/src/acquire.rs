//! Measurement runs: a plan of (light, view) captures executed on a rig, each record (requested and
//! reached geometry, the raw and parsed reply or the image and its checksum, times) appended to a
//! journal of JSON lines and synced to disk before the next move. Radiometer rigs give a points
//! file for `tson fit-points`; camera rigs a capture set (`captures.json` and the images). `--resume` reads the journal back (dropping a torn last
//! line left by a crash) and continues with the captures it lacks, so none is lost or recorded
//! twice; Ctrl-C stops all motion between two steps and leaves the journal as it was.

use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tson_engine::capture::{ImageEntry, Manifest, Sample, MANIFEST};
use tson_engine::geometry::Angles;
use tson_engine::points::Points;

use crate::error::{DriverError, Result};
use crate::rig::{Reached, Rig};

pub const JOURNAL: &str = "journal.jsonl";
pub const POINTS: &str = "points.csv";

/// One measurement as the journal keeps it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Record {
    /// The capture's index in the plan.
    pub capture: usize,
    pub requested: RequestedGeometry,
    pub targets: std::collections::BTreeMap<String, f64>,
    pub reached: ReachedGeometry,
    /// A radiometer's reading.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spectrum: Option<SpectrumRecord>,
    /// A camera's image.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image: Option<ImageRecord>,
    /// Seconds since the Unix epoch.
    pub move_started: f64,
    pub measured: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SpectrumRecord {
    /// The reply's header line as received.
    pub raw: String,
    pub peak_nm: f64,
    pub integrated: f64,
    pub wavelength_nm: Vec<f64>,
    pub radiance: Vec<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ImageRecord {
    /// Inside the output folder.
    pub file: String,
    pub sha256: String,
    pub bytes: u64,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct RequestedGeometry {
    pub light: Angles,
    pub view: Angles,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ReachedGeometry {
    pub axes: std::collections::BTreeMap<String, f64>,
    pub light: Angles,
    pub view: Angles,
}

impl From<Reached> for ReachedGeometry {
    fn from(r: Reached) -> Self {
        ReachedGeometry { axes: r.axes, light: r.light, view: r.view }
    }
}

fn now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

fn file_error(path: &Path, e: impl std::fmt::Display) -> DriverError {
    DriverError::File { path: path.display().to_string(), why: e.to_string() }
}

/// The journal's complete records. A last line without its newline (a crash mid-write) is cut
/// off the file; any other unreadable line is an error naming it.
pub fn read_journal(path: &Path) -> Result<Vec<Record>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(file_error(path, e)),
    };
    let complete = text.rfind('\n').map_or(0, |i| i + 1);
    if complete < text.len() {
        let f = std::fs::OpenOptions::new().write(true).open(path).map_err(|e| file_error(path, e))?;
        f.set_len(complete as u64).map_err(|e| file_error(path, e))?;
        f.sync_all().map_err(|e| file_error(path, e))?;
    }
    text[..complete]
        .lines()
        .enumerate()
        .map(|(i, line)| serde_json::from_str(line).map_err(|e| file_error(path, format!("line {}: {e}", i + 1))))
        .collect()
}

/// Appends records, each synced before `append` returns.
pub struct Journal {
    path: PathBuf,
    file: std::fs::File,
}

impl Journal {
    pub fn open(path: &Path) -> Result<Journal> {
        let file = std::fs::OpenOptions::new().create(true).append(true).open(path).map_err(|e| file_error(path, e))?;
        Ok(Journal { path: path.to_path_buf(), file })
    }

    pub fn append(&mut self, record: &Record) -> Result<()> {
        let mut line = serde_json::to_string(record).expect("json");
        line.push('\n');
        // One write of the whole line, then fsync: a crash leaves at most a torn last line.
        self.file.write_all(line.as_bytes()).map_err(|e| file_error(&self.path, e))?;
        self.file.sync_data().map_err(|e| file_error(&self.path, e))
    }
}

/// The points file for `tson fit-points` from the journal: reached directions and the integrated
/// radiance, in plan order.
pub fn write_points(dir: &Path, records: &[Record]) -> Result<()> {
    let path = dir.join(POINTS);
    points_of(records).write(&path).map_err(|e| match e {
        tson_engine::Error::Io { source, .. } => file_error(&path, source),
        other => file_error(&path, other),
    })
}

/// The journal's records as points, in plan order (a radiometer's integrated radiance, NaN for a
/// record without one).
pub fn points_of(records: &[Record]) -> Points {
    let mut sorted: Vec<&Record> = records.iter().collect();
    sorted.sort_by_key(|r| r.capture);
    Points {
        degrees: sorted
            .iter()
            .map(|r| [r.reached.light.theta, r.reached.light.phi, r.reached.view.theta, r.reached.view.phi])
            .collect(),
        values: sorted.iter().map(|r| r.spectrum.as_ref().map_or(f64::NAN, |s| s.integrated)).collect(),
        weights: None,
        captures: Some(sorted.iter().map(|r| r.capture).collect()),
    }
}

/// The capture set of a camera rig's run: captures.json naming each image with its reached
/// directions (16-bit linear PNGs, exposure 1), written under a temporary name and renamed.
pub fn write_capture_set(dir: &Path, records: &[Record], sample: &str) -> Result<()> {
    let mut sorted: Vec<&Record> = records.iter().filter(|r| r.image.is_some()).collect();
    sorted.sort_by_key(|r| r.capture);
    let images = sorted
        .iter()
        .map(|r| ImageEntry::new(r.image.as_ref().expect("filtered").file.clone(), r.reached.light, r.reached.view))
        .collect();
    let sample = Sample {
        name: sample.to_string(),
        width_mm: 50.0,
        height_mm: 50.0,
        camera_distance_mm: None,
        light_distance_mm: None,
    };
    let path = dir.join(MANIFEST);
    Manifest::new(sample, images).write(dir).map_err(|e| match e {
        tson_engine::Error::Io { source, .. } => file_error(&path, source),
        other => file_error(&path, other),
    })
}

fn sha256(path: &Path) -> Result<(String, u64)> {
    use sha2::Digest;
    let bytes = std::fs::read(path).map_err(|e| file_error(path, e))?;
    let digest = sha2::Sha256::digest(&bytes);
    Ok((digest.iter().map(|b| format!("{b:02x}")).collect(), bytes.len() as u64))
}

/// What the run reports as it goes.
pub trait Progress {
    fn start(&self, total: usize, done: usize);
    fn record(&self, record: &Record, done: usize);
}

/// Runs `plan` ((light, view) in degrees) on `rig` into `dir`: every capture the journal lacks,
/// in order. Returns the journal's records (all of them). Unreachable captures are refused before
/// anything moves; `interrupt` resolving stops the axes and returns `Interrupted`.
pub async fn run(
    rig: &mut Rig,
    plan: &[tson_engine::plan::CaptureDegrees],
    dir: &Path,
    progress: &dyn Progress,
    interrupt: &mut (impl std::future::Future<Output = ()> + Unpin),
) -> Result<Vec<Record>> {
    let angles = |(theta, phi): (f64, f64)| Angles { theta, phi };
    let mut targets = Vec::with_capacity(plan.len());
    let mut unreachable = Vec::new();
    for (i, &(l, v)) in plan.iter().enumerate() {
        match rig.config.targets(angles(l).direction(), angles(v).direction()) {
            Ok(t) => targets.push(t),
            Err(why) => unreachable.push(format!("capture {i} (light {l:?}, view {v:?}): {why}")),
        }
    }
    if !unreachable.is_empty() {
        return Err(DriverError::Config(format!(
            "{} of {} captures cannot be reached by this rig:\n  {}",
            unreachable.len(),
            plan.len(),
            unreachable.join("\n  ")
        )));
    }
    std::fs::create_dir_all(dir).map_err(|e| file_error(dir, e))?;
    let journal_path = dir.join(JOURNAL);
    let mut records = read_journal(&journal_path)?;
    // An image whose file is gone or changed since it was recorded is taken again.
    records
        .retain(|r| r.image.as_ref().is_none_or(|im| sha256(&dir.join(&im.file)).is_ok_and(|(h, _)| h == im.sha256)));
    let done: BTreeSet<usize> = records.iter().map(|r| r.capture).collect();
    if let Some(r) = records.iter().find(|r| r.capture >= plan.len()) {
        return Err(DriverError::Config(format!(
            "{}: capture {} is not in this plan of {}",
            journal_path.display(),
            r.capture,
            plan.len()
        )));
    }
    let mut journal = Journal::open(&journal_path)?;
    progress.start(plan.len(), done.len());

    macro_rules! interruptible {
        ($e:expr) => {
            tokio::select! {
                biased;
                _ = &mut *interrupt => {
                    rig.stop().await;
                    return Err(DriverError::Interrupted);
                }
                r = $e => r,
            }
        };
    }

    if done.len() < plan.len() {
        interruptible!(rig.home())?;
    }
    for (i, &(l, v)) in plan.iter().enumerate() {
        if done.contains(&i) {
            continue;
        }
        let move_started = now();
        let before = rig.camera.as_ref().map(|c| c.snapshot());
        let reached = interruptible!(rig.set(&targets[i]))?;
        let spectrum = match rig.radiometer.is_some() {
            true => {
                let s = interruptible!(rig.measure())?;
                Some(SpectrumRecord {
                    raw: s.raw_header,
                    peak_nm: s.peak_nm,
                    integrated: s.integrated,
                    wavelength_nm: s.wavelength_nm,
                    radiance: s.radiance,
                })
            }
            false => None,
        };
        let image = match (rig.camera.as_ref(), before) {
            (Some(camera), Some(before)) => {
                let file = format!("images/{i:03}.png");
                std::fs::create_dir_all(dir.join("images")).map_err(|e| file_error(dir, e))?;
                let target = dir.join(&file);
                interruptible!(camera.take(&before, &target))?;
                let (sha256, bytes) = sha256(&dir.join(&file))?;
                Some(ImageRecord { file, sha256, bytes })
            }
            _ => None,
        };
        let record = Record {
            capture: i,
            requested: RequestedGeometry { light: angles(l), view: angles(v) },
            targets: targets[i].clone(),
            reached: reached.into(),
            spectrum,
            image,
            move_started,
            measured: now(),
        };
        journal.append(&record)?;
        records.push(record);
        progress.record(records.last().expect("pushed"), records.len());
    }
    if rig.radiometer.is_some() {
        write_points(dir, &records)?;
    }
    if rig.camera.is_some() {
        write_capture_set(dir, &records, rig.config.name.as_deref().unwrap_or("acquired"))?;
    }
    Ok(records)
}
