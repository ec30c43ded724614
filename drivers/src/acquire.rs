//! Measurement runs: a plan of (light, view) captures executed on a rig, each record (requested and
//! reached geometry, the raw and parsed reply or the image and its checksum, times) appended to a
//! journal of JSON lines and synced to disk before the next move. The journal's first line is a
//! header with the plan's digest, written with the first record (a start that fails before it
//! leaves no journal). Radiometer rigs give a points file for `tson fit-points`; camera rigs a
//! capture set (`captures.json` and the images). `--resume` reads the journal back (dropping a
//! torn last line left by a crash, and keeping the last record of a capture recorded twice),
//! refuses a plan other than the journal's, and continues with the captures it lacks, so none is
//! lost or recorded twice; Ctrl-C stops all motion between two steps and leaves the journal as it
//! was.

use std::collections::{BTreeMap, BTreeSet};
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
/// The `format` of a journal's header.
pub const JOURNAL_FORMAT: &str = "tson-acquire-journal";
pub const JOURNAL_VERSION: u32 = 1;

/// The journal's first line: which plan the run is of.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    /// `JOURNAL_FORMAT`.
    pub format: String,
    pub version: u32,
    /// `plan_digest` of the run's plan.
    pub plan_sha256: String,
    /// How many captures the plan has.
    pub captures: usize,
}

impl Header {
    pub fn of(plan: &[tson_engine::plan::CaptureDegrees]) -> Header {
        Header {
            format: JOURNAL_FORMAT.into(),
            version: JOURNAL_VERSION,
            plan_sha256: plan_digest(plan),
            captures: plan.len(),
        }
    }
}

/// The SHA-256 (hex) of a plan's captures, in order, each as the four little-endian IEEE-754
/// doubles θi, φi, θr, φr (degrees).
pub fn plan_digest(plan: &[tson_engine::plan::CaptureDegrees]) -> String {
    use sha2::Digest;
    let mut hash = sha2::Sha256::new();
    for &((ti, pi), (tr, pr)) in plan {
        for x in [ti, pi, tr, pr] {
            hash.update(x.to_le_bytes());
        }
    }
    hash.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// Why a plan cannot be run, if it cannot: θ outside [0°, 90°], φ not a number within
/// ±`limits::MAX_DEGREES`.
pub fn check_plan(plan: &[tson_engine::plan::CaptureDegrees]) -> std::result::Result<(), String> {
    use crate::limits;
    if plan.is_empty() {
        return Err("the plan has no captures".into());
    }
    for (i, &(l, v)) in plan.iter().enumerate() {
        for (name, (theta, phi)) in [("light", l), ("view", v)] {
            limits::polar(theta).map_err(|why| format!("capture {i}: {name} θ {why}"))?;
            limits::angle(phi).map_err(|why| format!("capture {i}: {name} φ {why}"))?;
        }
    }
    Ok(())
}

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
    /// The exposure it was taken at, relative to the rig's base exposure 1, where the camera's
    /// exposure is set by the rig (`exposure_command`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exposure: Option<f64>,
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

/// What a journal holds: its header (none in journals of runs before it had one), its complete
/// records, the last of each capture, in capture order, and how long its complete lines are.
#[derive(Clone, Debug)]
pub struct Contents {
    pub header: Option<Header>,
    pub records: Vec<Record>,
    /// Bytes of complete lines: more in the file is a torn last line (a crash mid-write).
    pub complete: u64,
    /// Bytes in the file.
    pub len: u64,
}

/// The journal at `path`, or `None` where there is none. A last line without its newline (a crash
/// mid-write) is left out; any other unreadable line is an error naming it. A capture recorded
/// twice counts once, by its last record. Nothing is written.
pub fn parse_journal(path: &Path) -> Result<Option<Contents>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(file_error(path, e)),
    };
    let complete = text.rfind('\n').map_or(0, |i| i + 1);
    let mut header = None;
    let mut latest: BTreeMap<usize, Record> = BTreeMap::new();
    for (i, line) in text[..complete].lines().enumerate() {
        if i == 0 {
            if let Ok(h) = serde_json::from_str::<Header>(line) {
                header = Some(h);
                continue;
            }
        }
        let record: Record =
            serde_json::from_str(line).map_err(|e| file_error(path, format!("line {}: {e}", i + 1)))?;
        latest.insert(record.capture, record);
    }
    Ok(Some(Contents {
        header,
        records: latest.into_values().collect(),
        complete: complete as u64,
        len: text.len() as u64,
    }))
}

/// The journal's complete records (the last of each capture, in capture order); none where there
/// is no journal.
pub fn read_journal(path: &Path) -> Result<Vec<Record>> {
    Ok(parse_journal(path)?.map(|c| c.records).unwrap_or_default())
}

/// Whether the journal at `path`, as `contents` holds it, can go on with `plan`: its header's digest
/// is the plan's, and each record is of a capture of the plan with the plan's geometry. A journal
/// without a header (from a run before tson wrote one) goes on where its records alone show it
/// is of this plan. A journal without records is no run, and holds nothing to check.
pub fn check_journal(path: &Path, contents: &Contents, plan: &[tson_engine::plan::CaptureDegrees]) -> Result<()> {
    check_journal_of(path, contents, plan, &Header::of(plan))
}

/// `check_journal` for a run whose header is `ours` (an adaptive run's names its seed and budget,
/// not the captures so far, which grow as it goes).
pub fn check_journal_of(
    path: &Path,
    contents: &Contents,
    plan: &[tson_engine::plan::CaptureDegrees],
    ours: &Header,
) -> Result<()> {
    if contents.records.is_empty() {
        return Ok(());
    }
    let refuse = |why: String| DriverError::Config(format!("{}: {why}", path.display()));
    let short = |d: &str| d.chars().take(12).collect::<String>();
    match &contents.header {
        Some(h) if h.format != JOURNAL_FORMAT || h.version != JOURNAL_VERSION => {
            return Err(refuse(format!(
                "a journal of format {:?} version {}; this tson writes {JOURNAL_FORMAT:?} version {JOURNAL_VERSION}",
                h.format, h.version
            )))
        }
        Some(h) if h.plan_sha256 != ours.plan_sha256 => {
            return Err(refuse(format!(
                "the run there is of another plan (SHA-256 {}…, {} captures) than this one (SHA-256 {}…, {} captures): \
                 resume it with the plan it was started with, or choose another --out",
                short(&h.plan_sha256),
                h.captures,
                short(&ours.plan_sha256),
                ours.captures
            )))
        }
        _ => {}
    }
    let legacy = if contents.header.is_none() {
        " (the journal has no plan digest, being from before tson wrote one: its records must match the plan)"
    } else {
        ""
    };
    for r in &contents.records {
        let Some(&(l, v)) = plan.get(r.capture) else {
            return Err(refuse(format!("capture {} is not in this plan of {}{legacy}", r.capture, plan.len())));
        };
        let same = |a: Angles, (theta, phi): (f64, f64)| (a.theta - theta).abs() <= 1e-9 && (a.phi - phi).abs() <= 1e-9;
        if !same(r.requested.light, l) || !same(r.requested.view, v) {
            return Err(refuse(format!(
                "capture {} was light ({}°, {}°), view ({}°, {}°); this plan's is light {l:?}, view {v:?}{legacy}",
                r.capture, r.requested.light.theta, r.requested.light.phi, r.requested.view.theta, r.requested.view.phi
            )));
        }
    }
    Ok(())
}

/// Appends records, each synced before `append` returns. A new journal is written on the first
/// record, its header with it, so that a run that fails before its first measurement leaves no
/// journal.
pub struct Journal {
    path: PathBuf,
    file: Option<std::fs::File>,
    header: Header,
}

impl Journal {
    /// Appends to the journal at `path`, which holds records.
    pub fn open(path: &Path, header: Header) -> Result<Journal> {
        let file = std::fs::OpenOptions::new().append(true).open(path).map_err(|e| file_error(path, e))?;
        Ok(Journal { path: path.to_path_buf(), file: Some(file), header })
    }

    /// A journal at `path` that the first record creates (replacing a journal without records).
    pub fn create(path: &Path, header: Header) -> Journal {
        Journal { path: path.to_path_buf(), file: None, header }
    }

    pub fn append(&mut self, record: &Record) -> Result<()> {
        let mut text = String::new();
        let created = self.file.is_none();
        if created {
            let file = std::fs::OpenOptions::new()
                .create(true)
                .write(true)
                .truncate(true)
                .open(&self.path)
                .map_err(|e| file_error(&self.path, e))?;
            self.file = Some(file);
            text = serde_json::to_string(&self.header).expect("json");
            text.push('\n');
        }
        text += &serde_json::to_string(record).expect("json");
        text.push('\n');
        let file = self.file.as_mut().expect("opened");
        // One write of the whole text, then fsync: a crash leaves at most a torn last line.
        file.write_all(text.as_bytes()).map_err(|e| file_error(&self.path, e))?;
        file.sync_data().map_err(|e| file_error(&self.path, e))?;
        if created {
            // The new file's name, too, is on disk before the next move.
            if let Some(dir) = self.path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::File::open(dir).and_then(|d| d.sync_all()).map_err(|e| file_error(dir, e))?;
            }
        }
        Ok(())
    }
}

/// The last record of each capture, in capture order.
fn latest(records: &[Record]) -> Vec<&Record> {
    let mut by_capture: BTreeMap<usize, &Record> = BTreeMap::new();
    for r in records {
        by_capture.insert(r.capture, r);
    }
    by_capture.into_values().collect()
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

/// The journal's records as points, in plan order, one per capture (its last record; a
/// radiometer's integrated radiance, NaN for a record without one).
pub fn points_of(records: &[Record]) -> Points {
    let sorted = latest(records);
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
/// directions and its exposure (16-bit linear PNGs; exposure 1 unless the rig set another),
/// written under a temporary name and renamed.
pub fn write_capture_set(dir: &Path, records: &[Record], sample: &str) -> Result<()> {
    let sorted: Vec<&Record> = latest(records).into_iter().filter(|r| r.image.is_some()).collect();
    let images = sorted
        .iter()
        .map(|r| {
            let image = r.image.as_ref().expect("filtered");
            ImageEntry {
                exposure: image.exposure,
                ..ImageEntry::new(image.file.clone(), r.reached.light, r.reached.view)
            }
        })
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
    /// What the rig is doing between records (homing).
    fn stage(&self, _what: &str) {}
    fn record(&self, record: &Record, done: usize);
}

/// Runs `plan` ((light, view) in degrees) on `rig` into `dir`: every capture the journal lacks,
/// in order. Returns the journal's records (all of them). A plan out of range, unreachable
/// captures and a journal of another plan (`check_journal`) are refused before anything moves;
/// `interrupt` resolving stops the axes and returns `Interrupted`.
pub async fn run(
    rig: &mut Rig,
    plan: &[tson_engine::plan::CaptureDegrees],
    dir: &Path,
    progress: &dyn Progress,
    interrupt: &mut (impl std::future::Future<Output = ()> + Unpin),
) -> Result<Vec<Record>> {
    run_of(rig, plan, None, &Header::of(plan), dir, progress, interrupt, &mut false).await
}

/// `run` under the journal header `header`, homing first unless `homed` (which it then sets), each
/// capture at its relative exposure in `exposures` (1 where None; set only where the rig's camera
/// has exposure control): an adaptive run calls it once per capture chosen, with the plan so far.
#[allow(clippy::too_many_arguments)]
pub async fn run_of(
    rig: &mut Rig,
    plan: &[tson_engine::plan::CaptureDegrees],
    exposures: Option<&[f64]>,
    header: &Header,
    dir: &Path,
    progress: &dyn Progress,
    interrupt: &mut (impl std::future::Future<Output = ()> + Unpin),
    homed: &mut bool,
) -> Result<Vec<Record>> {
    check_plan(plan).map_err(DriverError::Config)?;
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
    let header = header.clone();
    let contents = parse_journal(&journal_path)?;
    let (mut records, mut journal) = match contents {
        Some(c) if !c.records.is_empty() => {
            check_journal_of(&journal_path, &c, plan, &header)?;
            if c.complete < c.len {
                // A torn last line (a crash mid-write) is cut off before anything is appended.
                let f = std::fs::OpenOptions::new()
                    .write(true)
                    .open(&journal_path)
                    .map_err(|e| file_error(&journal_path, e))?;
                f.set_len(c.complete).map_err(|e| file_error(&journal_path, e))?;
                f.sync_all().map_err(|e| file_error(&journal_path, e))?;
            }
            (c.records, Journal::open(&journal_path, header)?)
        }
        // No journal, or one without records (a start that failed, a crash while its first record
        // was written): no run; the first record replaces it.
        _ => (Vec::new(), Journal::create(&journal_path, header)),
    };
    // An image whose file is gone or changed since it was recorded is taken again.
    records
        .retain(|r| r.image.as_ref().is_none_or(|im| sha256(&dir.join(&im.file)).is_ok_and(|(h, _)| h == im.sha256)));
    let done: BTreeSet<usize> = records.iter().map(|r| r.capture).collect();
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

    if done.len() < plan.len() && !*homed {
        progress.stage("homing");
        interruptible!(rig.home())?;
        *homed = true;
    }
    for (i, &(l, v)) in plan.iter().enumerate() {
        if done.contains(&i) {
            continue;
        }
        let move_started = now();
        let exposure = rig.exposure.is_some().then(|| exposures.and_then(|e| e.get(i).copied()).unwrap_or(1.0));
        if let (Some(control), Some(e)) = (rig.exposure.as_ref(), exposure) {
            interruptible!(control.set(e))?;
        }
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
                Some(ImageRecord { file, sha256, bytes, exposure })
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

#[cfg(test)]
mod tests {
    use super::*;

    const PLAN: [tson_engine::plan::CaptureDegrees; 3] =
        [((30.0, 180.0), (0.0, 0.0)), ((30.0, 180.0), (45.0, 0.0)), ((30.0, 180.0), (45.0, 90.0))];

    fn record(capture: usize, value: f64) -> Record {
        let ((ti, pi), (tr, pr)) = PLAN[capture];
        let (light, view) = (Angles { theta: ti, phi: pi }, Angles { theta: tr, phi: pr });
        Record {
            capture,
            requested: RequestedGeometry { light, view },
            targets: BTreeMap::new(),
            reached: ReachedGeometry { axes: BTreeMap::new(), light, view },
            spectrum: Some(SpectrumRecord {
                raw: String::new(),
                peak_nm: 560.0,
                integrated: value,
                wavelength_nm: vec![],
                radiance: vec![],
            }),
            image: None,
            move_started: 0.0,
            measured: 0.0,
        }
    }

    fn line<T: Serialize>(x: &T) -> String {
        serde_json::to_string(x).unwrap() + "\n"
    }

    /// A capture recorded twice counts once, by its last record: one point per capture.
    #[test]
    fn a_capture_recorded_twice_counts_once_by_its_last_record() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(JOURNAL);
        let text = [line(&Header::of(&PLAN)), line(&record(0, 1.0)), line(&record(1, 2.0)), line(&record(0, 3.0))];
        std::fs::write(&path, text.concat()).unwrap();
        let records = read_journal(&path).unwrap();
        assert_eq!(records.iter().map(|r| r.capture).collect::<Vec<_>>(), [0, 1]);
        let points = points_of(&records);
        assert_eq!(points.values, [3.0, 2.0]);
        // points_of keeps one per capture of whatever it is given.
        assert_eq!(points_of(&[record(2, 1.0), record(2, 5.0)]).values, [5.0]);
    }

    /// The header carries the plan's digest: the same plan goes on, another is refused (naming
    /// both), and nothing is refused in a journal without records.
    #[test]
    fn a_journal_goes_on_only_with_its_own_plan() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(JOURNAL);
        std::fs::write(&path, [line(&Header::of(&PLAN)), line(&record(0, 1.0))].concat()).unwrap();
        let contents = parse_journal(&path).unwrap().unwrap();
        assert_eq!(contents.header, Some(Header::of(&PLAN)));
        check_journal(&path, &contents, &PLAN).unwrap();
        let mut other = PLAN;
        other[2].1 .1 = 91.0;
        let e = check_journal(&path, &contents, &other).unwrap_err();
        assert!(e.is_input_error() && e.to_string().contains("another plan") && e.to_string().contains("--out"), "{e}");
        assert!(check_journal(&path, &contents, &PLAN[..2]).is_err(), "a plan cut short is another plan");
        // A header alone (a crash while the first record was written) is no run.
        std::fs::write(&path, line(&Header::of(&PLAN))).unwrap();
        check_journal(&path, &parse_journal(&path).unwrap().unwrap(), &other).unwrap();
    }

    /// A journal from before the header goes on where its records are the plan's own captures, and
    /// is refused, saying why, where they are not.
    #[test]
    fn a_journal_without_a_digest_goes_on_only_where_its_records_match_the_plan() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(JOURNAL);
        std::fs::write(&path, [line(&record(0, 1.0)), line(&record(2, 1.0))].concat()).unwrap();
        let contents = parse_journal(&path).unwrap().unwrap();
        assert_eq!(contents.header, None);
        check_journal(&path, &contents, &PLAN).unwrap();
        let mut other = PLAN;
        other[2].1 .0 = 60.0;
        let e = check_journal(&path, &contents, &other).unwrap_err().to_string();
        assert!(e.contains("capture 2") && e.contains("no plan digest"), "{e}");
        let e = check_journal(&path, &contents, &PLAN[..2]).unwrap_err().to_string();
        assert!(e.contains("capture 2 is not in this plan of 2"), "{e}");
    }

    /// A new journal is written with its first record, the header with it: until then there is no
    /// file, and a torn last line is left out of what is read without the file being changed.
    #[test]
    fn a_journal_is_written_whole_with_its_first_record() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(JOURNAL);
        let mut journal = Journal::create(&path, Header::of(&PLAN));
        assert!(!path.exists());
        journal.append(&record(0, 1.0)).unwrap();
        journal.append(&record(1, 1.0)).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 3);
        assert_eq!(serde_json::from_str::<Header>(text.lines().next().unwrap()).unwrap(), Header::of(&PLAN));
        let torn = "{\"capture\": 2, \"requ";
        std::fs::write(&path, text.clone() + torn).unwrap();
        let c = parse_journal(&path).unwrap().unwrap();
        let whole = (text.len() + torn.len()) as u64;
        assert_eq!((c.records.len(), c.complete, c.len), (2, text.len() as u64, whole));
        assert_eq!(std::fs::metadata(&path).unwrap().len(), whole, "reading changes nothing");
        // A journal without records is replaced by the first record of a new run.
        std::fs::write(&path, "{\"format\": \"tson-acq").unwrap();
        Journal::create(&path, Header::of(&PLAN)).append(&record(2, 1.0)).unwrap();
        assert_eq!(read_journal(&path).unwrap().len(), 1);
    }

    #[test]
    fn a_plan_out_of_range_is_refused_naming_the_capture() {
        check_plan(&PLAN).unwrap();
        for (bad, needle) in [
            (((30.0, 1e308), (0.0, 0.0)), "capture 1: light φ"),
            (((30.0, 180.0), (f64::NAN, 0.0)), "capture 1: view θ"),
            (((30.0, 180.0), (10.0, f64::INFINITY)), "capture 1: view φ"),
        ] {
            let e = check_plan(&[PLAN[0], bad]).unwrap_err();
            assert!(e.contains(needle), "{e}");
        }
        assert!(check_plan(&[]).is_err());
    }
}
