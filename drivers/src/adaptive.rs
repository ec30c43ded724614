//! Adaptive acquisition (docs/planning.md#adaptive-acquisition): a camera rig takes a small seed
//! plan spread over the hemisphere, then after each capture the set so far is refitted and the
//! next capture chosen from the fit's own uncertainty (`tson_engine::planning`, one greedy pick
//! among the candidates the rig reaches), until the budget is spent or the 95th percentile of the
//! texels' standard errors of σ and k is at the target.
//!
//! The run is journaled as `acquire::run` journals a plan, and the sequence chosen so far is kept
//! in `adaptive.json` (written to a temporary name and renamed before the capture it adds is
//! taken). A resume measures what the sequence lacks, then goes on choosing; a kill between a
//! measurement and the next choice loses nothing either, as the fit and the choice are
//! deterministic: the resumed run continues the same sequence.

use std::path::Path;

use serde::{Deserialize, Serialize};
use tson_engine::backend::Backend;
use tson_engine::capture::CaptureSet;
use tson_engine::geometry::Angles;
use tson_engine::plan::{Capture, CaptureDegrees};
use tson_engine::planning::{self, candidates, seed, Camera, Criterion, NextOptions};

use crate::acquire::{self, Header, Progress, Record, JOURNAL, JOURNAL_FORMAT, JOURNAL_VERSION};
use crate::error::{DriverError, Result};
use crate::rig::Rig;

/// The sequence file in the run's folder.
pub const STATE: &str = "adaptive.json";
pub const STATE_FORMAT: &str = "tson-adaptive-run";
/// Version 2 keeps each pick's exposure; version 1 files (no exposures) are read as well.
pub const STATE_VERSION: u32 = 2;

/// What an adaptive run is asked to do.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveOptions {
    /// Captures at most, the seed's included.
    pub budget: usize,
    /// Stop once the 95th percentile of the standard errors of σ (radians) and of k are both at
    /// or below this.
    pub target_stderr: Option<f64>,
    /// Candidates: every (light, view) pair of an equal-area sampling of this many faces that the
    /// rig reaches.
    pub faces: usize,
    pub representatives: usize,
    pub criterion: Criterion,
}

impl AdaptiveOptions {
    /// Every option in its domain; errors name the flag.
    pub fn check(&self) -> Result<()> {
        let bad = |flag: &str, why: String| Err(DriverError::Config(format!("{flag}: {why}")));
        if !(seed::SEED.len()..=10_000).contains(&self.budget) {
            return bad(
                "--budget",
                format!("must be in {}..=10000 (the seed's captures and more), got {}", seed::SEED.len(), self.budget),
            );
        }
        if let Some(t) = self.target_stderr.filter(|t| !(t.is_finite() && *t > 0.0)) {
            return bad("--target-stderr", format!("must be a positive standard error, got {t}"));
        }
        if !(2..=400).contains(&self.faces) {
            return bad("--faces", format!("must be in 2..=400, got {}", self.faces));
        }
        if !(1..=1024).contains(&self.representatives) {
            return bad("--representatives", format!("must be in 1..=1024, got {}", self.representatives));
        }
        Ok(())
    }
}

/// One capture of the sequence.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Step {
    pub light: Angles,
    pub view: Angles,
    /// The planner's expected gain (None: a seed capture).
    pub gain: Option<f64>,
    /// The exposure relative to the rig's base exposure 1 that the planner chose, where the
    /// camera's exposure is the rig's to set (None: the base exposure).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exposure: Option<f64>,
}

/// Why a run stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stop {
    /// Every capture of the budget taken.
    Budget,
    /// The target standard error reached.
    Target,
    /// No candidate left would add information.
    NoCandidate,
}

/// `adaptive.json`: the options and the sequence so far (its one reader and writer).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveRun {
    pub format: String,
    pub version: u32,
    pub options: AdaptiveOptions,
    /// The seed, then each pick, in the order taken.
    pub sequence: Vec<Step>,
    /// The 95th percentiles of the standard errors of σ and k after the last refit.
    pub stderr_p95: Option<(f64, f64)>,
    /// Set once the run has stopped.
    pub stopped: Option<Stop>,
}

fn file_error(path: &Path, e: impl std::fmt::Display) -> DriverError {
    DriverError::File { path: path.display().to_string(), why: e.to_string() }
}

impl AdaptiveRun {
    fn new(options: AdaptiveOptions) -> AdaptiveRun {
        let angles = |(theta, phi): (f64, f64)| Angles { theta, phi };
        AdaptiveRun {
            format: STATE_FORMAT.into(),
            version: STATE_VERSION,
            options,
            sequence: seed::SEED
                .iter()
                .map(|&(l, v)| Step { light: angles(l), view: angles(v), gain: None, exposure: None })
                .collect(),
            stderr_p95: None,
            stopped: None,
        }
    }

    /// The run in `dir`, or None where there is none.
    pub fn read(dir: &Path) -> Result<Option<AdaptiveRun>> {
        let path = dir.join(STATE);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(file_error(&path, e)),
        };
        let run: AdaptiveRun = serde_json::from_str(&text).map_err(|e| file_error(&path, e))?;
        if run.format != STATE_FORMAT || !(1..=STATE_VERSION).contains(&run.version) {
            return Err(file_error(
                &path,
                format!(
                    "format {:?} version {}; this tson reads {STATE_FORMAT:?} versions 1 to {STATE_VERSION}",
                    run.format, run.version
                ),
            ));
        }
        Ok(Some(run))
    }

    /// Written to a temporary name and renamed.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join(STATE);
        let text = serde_json::to_string_pretty(self).expect("json") + "\n";
        tson_engine::files::write_atomic(&path, text).map_err(|e| file_error(&path, e))
    }

    /// The sequence as a plan, (light, view) in degrees.
    pub fn plan(&self) -> Vec<CaptureDegrees> {
        self.sequence.iter().map(|s| ((s.light.theta, s.light.phi), (s.view.theta, s.view.phi))).collect()
    }

    /// The relative exposure of each capture of the sequence.
    pub fn exposures(&self) -> Vec<f64> {
        self.sequence.iter().map(|s| s.exposure.unwrap_or(1.0)).collect()
    }
}

/// The journal header of an adaptive run: its seed, budget and candidates, and the shortest
/// exposure its camera may be given (None: no exposure control), not the captures so far (they
/// grow as it goes), so that only the same adaptive run resumes it.
pub fn header(options: &AdaptiveOptions, min_exposure: Option<f64>) -> Header {
    use sha2::Digest;
    let mut hash = sha2::Sha256::new();
    hash.update(b"adaptive");
    for n in [options.budget, options.faces, options.representatives] {
        hash.update((n as u64).to_le_bytes());
    }
    hash.update(options.target_stderr.unwrap_or(-1.0).to_le_bytes());
    hash.update(options.criterion.name().as_bytes());
    // Left out without exposure control, so that the runs of a fixed-exposure camera keep the
    // header they had before cameras had exposure control.
    if let Some(e) = min_exposure {
        hash.update(b"min_exposure");
        hash.update(e.to_le_bytes());
    }
    hash.update(acquire::plan_digest(&seed::SEED).as_bytes());
    Header {
        format: JOURNAL_FORMAT.into(),
        version: JOURNAL_VERSION,
        plan_sha256: hash.finalize().iter().map(|b| format!("{b:02x}")).collect(),
        captures: options.budget,
    }
}

/// Reports the whole budget as the run's length (each step runs the plan so far).
struct OfBudget<'a> {
    inner: &'a dyn Progress,
    budget: usize,
}

impl Progress for OfBudget<'_> {
    fn start(&self, _total: usize, done: usize) {
        self.inner.start(self.budget, done);
    }
    fn stage(&self, what: &str) {
        self.inner.stage(what);
    }
    fn record(&self, record: &Record, done: usize) {
        self.inner.record(record, done);
    }
}

/// Runs (or resumes) an adaptive acquisition on `rig` into `dir`; returns the run as it stopped.
/// A run of other options there, or a plain run's journal, is refused before anything moves.
pub async fn run(
    rig: &mut Rig,
    options: &AdaptiveOptions,
    dir: &Path,
    progress: &dyn Progress,
    interrupt: &mut (impl std::future::Future<Output = ()> + Unpin),
) -> Result<AdaptiveRun> {
    options.check()?;
    if rig.camera.is_none() {
        return Err(DriverError::Config(
            "--adaptive: the rig has no camera (kind \"folder-camera\" or \"gphoto2\"): the planner chooses captures for the \
             texels of a capture set"
                .into(),
        ));
    }
    let journal = dir.join(JOURNAL);
    let records = acquire::read_journal(&journal)?;
    let mut state = match AdaptiveRun::read(dir)? {
        Some(s) if s.options != *options => {
            return Err(DriverError::Config(format!(
                "{}: the adaptive run there was started with {:?}, not {:?}: resume it with its own options, or choose \
                 another --out",
                dir.join(STATE).display(),
                s.options,
                options
            )))
        }
        Some(s) => AdaptiveRun { version: STATE_VERSION, ..s },
        None if !records.is_empty() => {
            return Err(DriverError::Config(format!(
                "{}: a run of a plan is there, not an adaptive run: choose another --out",
                journal.display()
            )))
        }
        None => AdaptiveRun::new(options.clone()),
    };
    let all = candidates::face_pairs(options.faces).map_err(|e| DriverError::Config(e.to_string()))?;
    let reachable = crate::reach::reachable(&rig.config, &all, true);
    if reachable.is_empty() {
        return Err(DriverError::Config(format!("the rig reaches none of the {} candidates", all.len())));
    }
    std::fs::create_dir_all(dir).map_err(|e| file_error(dir, e))?;
    state.stopped = None;
    state.write(dir)?;
    let header = header(options, rig.exposure.as_ref().map(|c| c.min_exposure));
    let progress = OfBudget { inner: progress, budget: options.budget };
    let mut homed = false;
    loop {
        acquire::run_of(rig, &state.plan(), Some(&state.exposures()), &header, dir, &progress, interrupt, &mut homed)
            .await?;
        if state.sequence.len() >= options.budget {
            state.stopped = Some(Stop::Budget);
            break;
        }
        progress.stage("refitting");
        let set = CaptureSet::open(dir).map_err(|e| file_error(dir, e))?;
        let maps = planning::fit_set(&set, Backend::Cpu).map_err(|e| file_error(dir, e))?;
        let p95 = seed::stderr_p95(&maps);
        state.stderr_p95 = Some(p95);
        if options.target_stderr.is_some_and(|t| p95.0 <= t && p95.1 <= t) {
            state.stopped = Some(Stop::Target);
            break;
        }
        progress.stage("choosing");
        // A camera whose exposure the rig sets takes a pick that would saturate at the base
        // exposure 1 at the one that brings its brightest texel under the headroom, down to its
        // `min_exposure`; any other takes every capture at the set's exposure, and a pick's
        // saturated texels count for nothing.
        let (exposure, min_exposure) = match &rig.exposure {
            Some(control) => (1.0, control.min_exposure),
            None => {
                let e = Camera::of_set(&set).map_err(|e| file_error(dir, e))?.exposure;
                (e, e)
            }
        };
        let next_options = NextOptions {
            count: 1,
            representatives: options.representatives,
            exposure: Some(exposure),
            min_exposure: Some(min_exposure),
            criterion: options.criterion,
        };
        // The set's directions are the reached ones, off the requested by the axes' resolution:
        // the candidates requested already are left out here, so that none is taken twice.
        let vectors = |l: Angles, v: Angles| (l.direction(), v.direction());
        let fresh: Vec<Capture> = reachable
            .iter()
            .filter(|c| {
                !state
                    .sequence
                    .iter()
                    .any(|s| candidates::same_capture(vectors(s.light, s.view), vectors(c.light, c.view), true))
            })
            .copied()
            .collect();
        if fresh.is_empty() {
            state.stopped = Some(Stop::NoCandidate);
            break;
        }
        let next = planning::next(&set, &maps, &fresh, &next_options).map_err(|e| file_error(dir, e))?;
        let Some(pick) = next.picks.first() else {
            state.stopped = Some(Stop::NoCandidate);
            break;
        };
        let Capture { light, view } = pick.capture;
        let exposure = pick.exposure.filter(|_| rig.exposure.is_some());
        state.sequence.push(Step { light, view, gain: Some(pick.gain), exposure });
        state.write(dir)?;
    }
    state.write(dir)?;
    Ok(state)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options() -> AdaptiveOptions {
        AdaptiveOptions { budget: 12, target_stderr: None, faces: 12, representatives: 16, criterion: Criterion::A }
    }

    /// A version 1 file (no exposures) reads, its steps at the base exposure; a later version is
    /// refused naming the file and what this tson reads; and the journal header changes with the
    /// camera's exposure control, so that a run is resumed only with the control it began with.
    #[test]
    fn older_sequences_read_and_the_header_holds_the_exposure_control() {
        let dir = tempfile::tempdir().unwrap();
        let mut run = AdaptiveRun::new(options());
        run.version = 1;
        run.write(dir.path()).unwrap();
        let text = std::fs::read_to_string(dir.path().join(STATE)).unwrap();
        assert!(!text.contains("exposure"), "{text}");
        let read = AdaptiveRun::read(dir.path()).unwrap().unwrap();
        assert_eq!(read.exposures(), vec![1.0; seed::SEED.len()]);
        std::fs::write(dir.path().join(STATE), text.replace("\"version\": 1", "\"version\": 3")).unwrap();
        let e = AdaptiveRun::read(dir.path()).unwrap_err().to_string();
        assert!(e.contains(STATE) && e.contains("versions 1 to 2"), "{e}");
        let [fixed, short, shorter] = [None, Some(0.25), Some(0.125)].map(|m| header(&options(), m).plan_sha256);
        assert!(fixed != short && short != shorter && fixed != shorter);
    }
}
