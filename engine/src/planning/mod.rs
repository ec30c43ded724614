//! Choosing the next captures from the maps' own uncertainty (docs/planning.md): among candidate
//! (light, view) pairs, the ones that most increase the information about σ, k and the albedo,
//! summed over representative texels weighted by area — a greedy A- or D-optimal design over the
//! Fisher information JᵀWJ each texel's fit already has, with the predicted pixel checked
//! against the camera's saturation at the planned exposure (Lensch et al. 2003 chose views to
//! "minimize the uncertainty in the estimated parameters" in the same spirit).
//!
//! - `information`: the Jacobian rows, JᵀWJ and the rank-one gain of a candidate;
//! - `representatives`: the fitted texels clustered by their parameters, weighed by area;
//! - `camera`: exposure, saturation and the weight of a measurement;
//! - `candidates`: equal-area pairs, plan files, and which candidates repeat a capture taken;
//! - `greedy`: the choice itself;
//! - `seed`: an adaptive run's first captures and its stopping rule.
//!
//! [`next`] is the whole step for a capture set and its maps: the one call a front end (the
//! command line, a Python binding) makes.

pub mod camera;
pub mod candidates;
pub mod greedy;
pub mod information;
pub mod representatives;
pub mod seed;

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

pub use self::camera::Camera;
pub use self::greedy::{choose, Criterion, Pick, Problem, Taken};
pub use self::representatives::{cluster, fitted_params, Representative};
use crate::backend::Backend;
use crate::capture::CaptureSet;
use crate::fit::{FitConfig, Refine};
use crate::maps::fit::{fit_capture_set, load_for_fit, FolderFit};
use crate::maps::summary::Summary;
use crate::maps::{Maps, MAPS_FILE};
use crate::plan::{Capture, Plan};
use crate::{Error, Result};

/// Representative texels by default.
pub const DEFAULT_REPRESENTATIVES: usize = 16;
/// The shortest exposure a pick may be given by default, as a fraction of the planned one.
pub const DEFAULT_SHORTEST: f64 = 1.0 / 64.0;

/// How the next captures are chosen.
#[derive(Clone, Debug, PartialEq)]
pub struct NextOptions {
    /// Captures to choose.
    pub count: usize,
    /// Clusters of texels to plan for.
    pub representatives: usize,
    /// The exposure captures are planned at (None: the set's last image's).
    pub exposure: Option<f64>,
    /// The shortest exposure a pick may be given (None: `DEFAULT_SHORTEST` of the planned one;
    /// the planned one itself: a pick that would saturate is never shortened).
    pub min_exposure: Option<f64>,
    pub criterion: Criterion,
}

impl Default for NextOptions {
    fn default() -> Self {
        NextOptions {
            count: 1,
            representatives: DEFAULT_REPRESENTATIVES,
            exposure: None,
            min_exposure: None,
            criterion: Criterion::default(),
        }
    }
}

impl NextOptions {
    /// Every option in its domain; errors name the flag.
    pub fn check(&self) -> Result<()> {
        if !(1..=10_000).contains(&self.count) {
            return Err(Error::invalid("--count", format!("must be in 1..=10000, got {}", self.count)));
        }
        if !(1..=1024).contains(&self.representatives) {
            return Err(Error::invalid(
                "--representatives",
                format!("must be in 1..=1024, got {}", self.representatives),
            ));
        }
        for (flag, v) in [("--exposure", self.exposure), ("--min-exposure", self.min_exposure)] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(Error::invalid(flag, format!("must be a positive exposure, got {v}")));
            }
        }
        if let (Some(e), Some(m)) = (self.exposure, self.min_exposure) {
            if m > e {
                return Err(Error::invalid("--min-exposure", format!("{m} is longer than the planned exposure {e}")));
            }
        }
        Ok(())
    }
}

/// Seconds the planner took.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PlannerSeconds {
    pub clustering: f64,
    pub choosing: f64,
}

/// The next captures for a capture set, and what they were chosen from.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NextCaptures {
    pub captures_in_set: usize,
    pub texels_fitted: usize,
    pub candidates: usize,
    /// Candidates left out as repeats of a capture in the set.
    pub repeats_left_out: usize,
    pub camera: Camera,
    pub representatives: Vec<Representative>,
    pub picks: Vec<Pick>,
    pub seconds: PlannerSeconds,
}

impl NextCaptures {
    /// The picks as a plan file (`tson acquire --plan`, `tson simulate --views`).
    pub fn plan(&self) -> Plan {
        let mut plan = Plan { hemisphere: Vec::new(), incident: Vec::new(), reduced: Vec::new(), captures: Vec::new() };
        for p in &self.picks {
            if !plan.incident.iter().any(|a| a.same_direction(&p.capture.light)) {
                plan.incident.push(p.capture.light);
            }
            if !plan.reduced.iter().any(|a| a.same_direction(&p.capture.view)) {
                plan.reduced.push(p.capture.view);
            }
            plan.captures.push(p.capture);
        }
        plan
    }
}

/// The captures of `set` as the planner counts them: directions from the sample's centre, and
/// exposures.
pub fn taken(set: &CaptureSet) -> Vec<Taken> {
    set.manifest
        .images
        .iter()
        .map(|im| Taken {
            light: im.light.direction(),
            view: im.view.direction(),
            exposure: Some(im.exposure.unwrap_or(1.0)),
        })
        .collect()
}

/// Fits every texel of `set` (TSON, the best start refined) in memory.
pub fn fit_set(set: &CaptureSet, backend: Backend<'_>) -> Result<Maps> {
    let request = FolderFit {
        config: FitConfig { refine: Refine::BestStart, solver: backend.default_solver(), ..Default::default() },
        rgb: false,
        model: "tson".into(),
        previews: false,
        command_line: std::env::args().collect(),
    };
    let bands = load_for_fit(set, backend, &request, 256 << 20, &|_| {})?;
    fit_capture_set(set, &bands, backend, &request.config, false, &|_| {})
}

/// The maps of the folder `maps_dir`, which must have been fitted to `set` as it is now (the same
/// folder, as many captures, the same grid).
pub fn read_fit(set: &CaptureSet, maps_dir: &Path) -> Result<Maps> {
    let summary = Summary::read(maps_dir)?;
    let named = maps_dir.display().to_string();
    let canonical = |p: &Path| std::fs::canonicalize(p).ok();
    if canonical(&summary.captures_dir(maps_dir)) != canonical(&set.dir) {
        return Err(Error::invalid(
            named,
            format!("was fitted to {}, not to {}", summary.captures_dir(maps_dir).display(), set.dir.display()),
        ));
    }
    if summary.n_captures != set.manifest.images.len() {
        return Err(Error::invalid(
            named,
            format!(
                "was fitted to {} captures; {} has {} now: fit it again (`tson fit`), or leave out --maps to fit now",
                summary.n_captures,
                set.dir.display(),
                set.manifest.images.len()
            ),
        ));
    }
    Maps::read_exr(&maps_dir.join(MAPS_FILE))
}

/// The next captures for `set`, whose current fit is `maps`, among `candidates`: the whole planning
/// step (clustering, the camera of the set, the greedy choice).
pub fn next(set: &CaptureSet, maps: &Maps, candidates: &[Capture], options: &NextOptions) -> Result<NextCaptures> {
    options.check()?;
    if candidates.is_empty() {
        return Err(Error::invalid("candidates", "there are none (the rig reaches none of them?)"));
    }
    let started = Instant::now();
    let texels = fitted_params(maps, "the maps")?;
    if texels.is_empty() {
        return Err(Error::invalid(
            set.dir.display().to_string(),
            "no texel of its fit has parameters to plan for (every fit invalid: too few captures?)",
        ));
    }
    let representatives = cluster(&texels, options.representatives);
    let clustering = started.elapsed().as_secs_f64();
    let set_camera = Camera::of_set(set)?;
    let exposure = options.exposure.unwrap_or(set_camera.exposure);
    let min_exposure = options.min_exposure.unwrap_or(exposure * DEFAULT_SHORTEST).min(exposure);
    let camera = Camera { exposure, min_exposure, ..set_camera };
    let taken = taken(set);
    let problem = Problem {
        representatives: &representatives,
        taken: &taken,
        candidates,
        camera: Some(camera),
        isotropic: set.near_field().is_far(),
        criterion: options.criterion,
    };
    let started = Instant::now();
    let repeats_left_out = problem.available().iter().filter(|a| !**a).count();
    let picks = choose(&problem, options.count);
    Ok(NextCaptures {
        captures_in_set: taken.len(),
        texels_fitted: texels.len(),
        candidates: candidates.len(),
        repeats_left_out,
        camera,
        representatives,
        picks,
        seconds: PlannerSeconds { clustering, choosing: started.elapsed().as_secs_f64() },
    })
}
