//! Fitting the models to measurements (docs/fitting.md): one sample's few hundred points or millions of
//! texels that share one set of directions.
//!
//! - Forms: **scaled** (y ≈ a·L, or a·L/cos θi for BRDF data; parameters σ, k, a) and
//!   **normalized** (the paper's: y = L/L(θr = 0) per incident direction; parameters σ, k).
//! - Models: Lambert (a), Oren–Nayar (σ, a), TSON (σ, k, a), or the best of them per fit by BIC
//!   ([`select`]).
//! - Solvers: the **separable** one (`separable`: Levenberg–Marquardt over σ alone, with the linear
//!   parameters a·k and a·(1−k) solved exactly by non-negative least squares at every σ) and the
//!   **plain** one (`lm`: Levenberg–Marquardt over all parameters with box constraints). Both start
//!   from every σ in `FitConfig::sigma_starts` (`Refine::AllStarts`, keeping the lowest cost) or
//!   refine only the start of lowest cost (`Refine::BestStart`).
//! - Every fit reports its cost ½Σw·r² (SciPy's convention), RMS residual, iterations, status,
//!   parameters on a bound, and standard errors from s²(JᵀJ)⁻¹.
//!
//! The CPU path here (f64, all cores) is the reference; `gpu::fit` runs the same algorithms in f32.

pub mod damping;
pub mod golden;
pub mod hard_cases;
pub mod lm;
pub mod nnls;
pub mod rgb;
pub mod select;
pub mod separable;
pub mod sigma;
pub mod stats;
pub mod sums;

use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::geometry::NORMAL;
use crate::model::ObservationGeometry;

/// The models a fit can choose between ("model only what a scene needs").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FitModel {
    /// a · cos θi / π.
    Lambert,
    /// a · D(σ).
    #[serde(rename = "on")]
    OrenNayar,
    /// a · (k S(σ) + (1 − k) D(σ)).
    Tson,
}

impl FitModel {
    pub const ALL: [FitModel; 3] = [FitModel::Lambert, FitModel::OrenNayar, FitModel::Tson];

    pub fn name(self) -> &'static str {
        match self {
            FitModel::Lambert => "lambert",
            FitModel::OrenNayar => "on",
            FitModel::Tson => "tson",
        }
    }

    /// The identifier stored in maps and used by the kernels (`FIT_MODEL_*` in
    /// shaders/constants.wgsl): 0 Lambert, 1 Oren–Nayar, 2 TSON.
    pub fn code(self) -> u32 {
        match self {
            FitModel::Lambert => crate::constants::FIT_MODEL_LAMBERT,
            FitModel::OrenNayar => crate::constants::FIT_MODEL_OREN_NAYAR,
            FitModel::Tson => crate::constants::FIT_MODEL_TSON,
        }
    }

    pub fn from_code(code: u32) -> FitModel {
        match code {
            crate::constants::FIT_MODEL_LAMBERT => FitModel::Lambert,
            crate::constants::FIT_MODEL_OREN_NAYAR => FitModel::OrenNayar,
            _ => FitModel::Tson,
        }
    }

    /// The parameters the model fits in a form, in the order of the Jacobian's columns.
    pub fn fitted_params(self, form: Form) -> &'static [&'static str] {
        match (self, form == Form::Normalized) {
            (FitModel::Tson, false) => &["sigma", "k", "scale"],
            (FitModel::OrenNayar, false) => &["sigma", "scale"],
            (FitModel::Lambert, false) => &["scale"],
            (FitModel::Tson, true) => &["sigma", "k"],
            (FitModel::OrenNayar, true) => &["sigma"],
            (FitModel::Lambert, true) => &[],
        }
    }

    /// Number of free parameters in `form`.
    pub fn n_params(self, form: Form) -> usize {
        let nonlinear = match self {
            FitModel::Lambert => 0,
            FitModel::OrenNayar => 1,
            FitModel::Tson => 2,
        };
        nonlinear + usize::from(form != Form::Normalized)
    }
}

/// What the values are.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Form {
    /// Relative radiance: y ≈ a · L.
    Scaled,
    /// Relative BRDF: y ≈ a · L / cos θi.
    ScaledBrdf,
    /// L / L(θr = 0) for the same light: y ≈ L(σ, k) / L0(σ, k); no scale.
    Normalized,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Solver {
    Separable,
    Plain,
}

/// Which model to fit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModelChoice {
    Fixed(FitModel),
    /// Lambert, Oren–Nayar and TSON, the lowest BIC kept.
    Auto,
}

impl Solver {
    pub const ALL: [Solver; 2] = [Solver::Separable, Solver::Plain];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Solver::Separable => "separable",
            Solver::Plain => "plain",
        }
    }

    pub fn from_name(name: &str) -> Option<Solver> {
        Solver::ALL.into_iter().find(|s| s.name() == name)
    }
}

impl ModelChoice {
    pub const ALL: [ModelChoice; 4] = [
        ModelChoice::Fixed(FitModel::Tson),
        ModelChoice::Fixed(FitModel::OrenNayar),
        ModelChoice::Fixed(FitModel::Lambert),
        ModelChoice::Auto,
    ];

    /// The name used on the command line and in files: a model's name, or `auto`.
    pub fn name(self) -> &'static str {
        match self {
            ModelChoice::Fixed(m) => m.name(),
            ModelChoice::Auto => "auto",
        }
    }

    pub fn from_name(name: &str) -> Option<ModelChoice> {
        ModelChoice::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// Lower bound of σ by default, radians: below it a lobe is narrower than any measurement resolves.
pub const SIGMA_MIN: f64 = 1e-3;
/// Upper bound of σ, radians (docs/fitting.md).
pub const SIGMA_MAX: f64 = 1.5;
/// Default σ starts, radians: from a glaze (0.05) to the roughest surfaces, roughly log-spaced. The
/// optimum in σ can be multimodal (a narrow specular lobe or a broad one), so every start is run.
pub const DEFAULT_SIGMA_STARTS: [f64; 6] = [0.05, 0.1, 0.2, 0.35, 0.6, 1.0];
/// The CPU's default solver. In f64 both reach the same optimum at about the same speed
/// (`tson bench fit` measures both); the separable one solves the linear parameters exactly at
/// every σ, which makes it the reference the GPU's f32 fits are checked against.
pub const DEFAULT_SOLVER: Solver = Solver::Separable;
/// Default iteration cap (the GPU caps it further, see `gpu::fit::GPU_MAX_ITERATIONS`).
pub const DEFAULT_MAX_ITERATIONS: u32 = 200;

/// Which starts are refined.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Refine {
    /// Every start is run to convergence and the lowest cost kept (point fits: robust against
    /// local minima, as SciPy with several starts).
    AllStarts,
    /// The cost is evaluated at every start and only the lowest one refined (texel maps: one
    /// refinement per texel).
    BestStart,
}

impl Refine {
    /// The starts to refine: all of them, or the one of lowest `cost` (each start costed once).
    pub fn select<T>(self, starts: impl IntoIterator<Item = T>, cost: impl Fn(&T) -> f64) -> Vec<T> {
        match self {
            Refine::AllStarts => starts.into_iter().collect(),
            Refine::BestStart => starts
                .into_iter()
                .map(|s| (cost(&s), s))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|(_, s)| s)
                .into_iter()
                .collect(),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct FitConfig {
    pub form: Form,
    pub model: ModelChoice,
    pub solver: Solver,
    pub refine: Refine,
    pub sigma_starts: Vec<f64>,
    pub sigma_min: f64,
    pub max_iterations: u32,
    /// Stop when an accepted step lowers the cost by less than `ftol` relative.
    pub ftol: f64,
    /// Stop when a step moves the parameters by less than `xtol` relative.
    pub xtol: f64,
    /// Stop when the projected gradient is below `gtol` relative to the cost.
    pub gtol: f64,
    /// Oren–Nayar's interreflection term in D.
    pub interreflection: bool,
    /// `ModelChoice::Auto` skips TSON where the lobe probe shows it cannot pay (`select`); off, it
    /// fits all three models everywhere (to measure what the probe saves).
    pub lobe_probe: bool,
}

impl FitConfig {
    /// Every setting a caller chooses in its domain; errors name the command line's flag.
    pub fn check(&self) -> crate::Result<()> {
        if !(self.sigma_min > 0.0 && self.sigma_min < SIGMA_MAX) {
            return Err(crate::Error::invalid(
                "--sigma-min",
                format!("must lie in (0, {SIGMA_MAX}), got {}", self.sigma_min),
            ));
        }
        if self.sigma_starts.is_empty() {
            return Err(crate::Error::invalid("--starts", "give at least one σ"));
        }
        if let Some(s) =
            self.sigma_starts.iter().find(|s| !(s.is_finite() && **s >= self.sigma_min && **s <= SIGMA_MAX))
        {
            return Err(crate::Error::invalid(
                "--starts",
                format!("σ = {s} is outside [{}, {SIGMA_MAX}] rad", self.sigma_min),
            ));
        }
        if self.max_iterations == 0 {
            return Err(crate::Error::invalid("--max-iterations", "must be at least 1"));
        }
        Ok(())
    }
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            form: Form::Scaled,
            model: ModelChoice::Fixed(FitModel::Tson),
            solver: DEFAULT_SOLVER,
            refine: Refine::AllStarts,
            sigma_starts: DEFAULT_SIGMA_STARTS.to_vec(),
            sigma_min: SIGMA_MIN,
            max_iterations: DEFAULT_MAX_ITERATIONS,
            ftol: 1e-15,
            xtol: 1e-12,
            gtol: 1e-14,
            interreflection: false,
            lobe_probe: true,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// A convergence test held (relative cost change, step size or gradient).
    Converged,
    /// The iteration cap was reached first.
    IterationLimit,
    /// The data do not determine every parameter (JᵀJ is singular at the solution): the
    /// undetermined ones keep their start values and have no standard error.
    Singular,
    /// NaN or infinite values or weights, negative weights, or fewer valid observations than
    /// parameters. Nothing was fitted; every number reported is 0.
    InvalidInput,
}

impl Status {
    /// The identifier stored in maps and used by the kernels (`FIT_STATUS_*` in
    /// shaders/constants.wgsl).
    pub fn code(self) -> u32 {
        match self {
            Status::Converged => crate::constants::FIT_STATUS_CONVERGED,
            Status::IterationLimit => crate::constants::FIT_STATUS_ITERATION_LIMIT,
            Status::Singular => crate::constants::FIT_STATUS_SINGULAR,
            Status::InvalidInput => crate::constants::FIT_STATUS_INVALID_INPUT,
        }
    }

    pub const ALL: [Status; 4] = [Status::Converged, Status::IterationLimit, Status::Singular, Status::InvalidInput];

    pub fn from_code(code: u32) -> Option<Status> {
        Status::ALL.into_iter().find(|s| s.code() == code)
    }

    /// The name `summary.json` and `fit-points` write.
    pub fn name(self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::IterationLimit => "iteration_limit",
            Status::Singular => "singular",
            Status::InvalidInput => "invalid_input",
        }
    }
}

/// Standard errors; `None` where a parameter is not fitted, sits on a bound, or is undetermined.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct StdErrors {
    pub sigma: Option<f64>,
    pub k: Option<f64>,
    pub scale: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FitResult {
    pub model: FitModel,
    pub sigma: f64,
    pub k: f64,
    pub scale: f64,
    /// ½ Σ w r².
    pub cost: f64,
    /// √(Σ w r² / Σ w) over valid observations.
    pub rms: f64,
    pub iterations: u32,
    pub status: Status,
    pub stderr: StdErrors,
    pub at_bound: Vec<&'static str>,
    pub n_valid: usize,
    /// Bayesian information criterion n ln(2·cost/n) + p ln n, for model selection.
    pub bic: f64,
    /// The covariance s²(JᵀJ)⁻¹ over (σ, k, scale), rows and columns of the parameters that are
    /// not fitted or sit on a bound zero; None where it is undefined (singular, no degrees of
    /// freedom left).
    pub covariance: Option<[[f64; 3]; 3]>,
}

impl FitResult {
    pub fn invalid(model: FitModel, n_valid: usize) -> Self {
        FitResult {
            model,
            sigma: 0.0,
            k: 0.0,
            scale: 0.0,
            cost: 0.0,
            rms: 0.0,
            iterations: 0,
            status: Status::InvalidInput,
            stderr: StdErrors::default(),
            at_bound: Vec::new(),
            n_valid,
            bic: f64::MAX,
            covariance: None,
        }
    }
}

/// The observation directions of a fit, shared by every fit of a batch, with everything the
/// models need from them computed once in f64.
#[derive(Clone, Debug)]
pub struct Design {
    pub form: Form,
    pub interreflection: bool,
    pub geometry: Vec<ObservationGeometry>,
    /// The same light with the normal view (the normalized form's denominator).
    pub normal_geometry: Vec<ObservationGeometry>,
    /// 1/cos θi for BRDF data, else 1.
    pub factor: Vec<f64>,
}

impl Design {
    /// `pairs` are (light, view) unit vectors. For BRDF data every light must be above grazing.
    pub fn new(pairs: &[(DVec3, DVec3)], form: Form, interreflection: bool) -> Design {
        Design {
            form,
            interreflection,
            geometry: pairs.iter().map(|&(l, v)| ObservationGeometry::new(l, v)).collect(),
            normal_geometry: pairs.iter().map(|&(l, _)| ObservationGeometry::new(l, NORMAL)).collect(),
            factor: pairs.iter().map(|&(l, _)| if form == Form::ScaledBrdf { 1.0 / l.z } else { 1.0 }).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.geometry.len()
    }

    pub fn is_empty(&self) -> bool {
        self.geometry.is_empty()
    }

    /// The model's prediction at observation j.
    pub fn predict(&self, j: usize, model: FitModel, sigma: f64, k: f64, scale: f64) -> f64 {
        let g = &self.geometry[j];
        let ir = self.interreflection;
        let radiance = |g: &ObservationGeometry| match model {
            FitModel::Lambert => g.lambert(),
            FitModel::OrenNayar => g.on.value(sigma, ir),
            FitModel::Tson => g.tson(sigma, k, ir),
        };
        match self.form {
            Form::Normalized => radiance(g) / radiance(&self.normal_geometry[j]),
            _ => scale * self.factor[j] * radiance(g),
        }
    }
}

/// The values and weights of one fit; weight 0 masks an observation out.
#[derive(Clone, Copy, Debug)]
pub struct Data<'a> {
    pub values: &'a [f64],
    pub weights: Option<&'a [f64]>,
}

impl Data<'_> {
    pub fn weight(&self, j: usize) -> f64 {
        self.weights.map_or(1.0, |w| w[j])
    }

    /// Number of observations with positive weight, or None if any value or weight is invalid
    /// (a NaN or infinite value that is not masked, a NaN, infinite or negative weight).
    pub fn n_valid(&self) -> Option<usize> {
        let mut n = 0;
        for (j, &y) in self.values.iter().enumerate() {
            let w = self.weight(j);
            if !w.is_finite() || w < 0.0 {
                return None;
            }
            if w > 0.0 {
                if !y.is_finite() {
                    return None;
                }
                n += 1;
            }
        }
        Some(n)
    }
}

/// Fits one set of values. Data far from unit magnitude (the scaled forms) are fitted divided by a
/// power of two (`data_scale`: exact in binary floating point) and the result scaled back, so that
/// 10⁻³⁰ and 10³⁰ radiances fit as well as unit ones.
pub fn fit(design: &Design, data: Data<'_>, config: &FitConfig) -> FitResult {
    let s = if design.form == Form::Normalized { 1.0 } else { data_scale(data.values, data.weights) };
    let scaled: Vec<f64>;
    let data = if s != 1.0 {
        scaled = data.values.iter().map(|v| v / s).collect();
        Data { values: &scaled, weights: data.weights }
    } else {
        data
    };
    let mut r = match config.model {
        ModelChoice::Fixed(model) => fit_model(design, data, model, config),
        ModelChoice::Auto => select::fit_auto(design, data, config),
    };
    rescale(&mut r, s);
    r
}

/// Data whose largest valid magnitude lies outside [2⁻²⁰, 2²⁰] are fitted divided by the power of
/// two nearest to it; others as they are (1).
pub fn data_scale(values: &[f64], weights: Option<&[f64]>) -> f64 {
    let mut largest = 0f64;
    for (j, &y) in values.iter().enumerate() {
        if weights.is_none_or(|w| w[j] > 0.0) && y.is_finite() {
            largest = largest.max(y.abs());
        }
    }
    scale_for(largest)
}

/// The power of two `data_scale` divides by, for a largest magnitude.
pub fn scale_for(largest: f64) -> f64 {
    const RANGE: f64 = 1_048_576.0; // 2^20
    if !(largest.is_finite() && largest > 0.0) || (1.0 / RANGE..=RANGE).contains(&largest) {
        return 1.0;
    }
    2f64.powi(largest.log2().round() as i32)
}

/// A result of data divided by `s`, as the result of the data themselves.
pub fn rescale(r: &mut FitResult, s: f64) {
    if s == 1.0 || r.status == Status::InvalidInput {
        return;
    }
    r.scale *= s;
    r.cost *= s * s;
    r.rms *= s;
    r.stderr.scale = r.stderr.scale.map(|e| e * s);
    // BIC = n ln(2·cost/n) + p ln n.
    r.bic += r.n_valid as f64 * (s * s).ln();
}

/// Fits `values` (n_fits × design.len(), row-major) on every core.
pub fn fit_batch(design: &Design, values: &[f64], weights: Option<&[f64]>, config: &FitConfig) -> Vec<FitResult> {
    let m = design.len().max(1);
    values
        .par_chunks(m)
        .enumerate()
        .map(|(i, y)| fit(design, Data { values: y, weights: weights.map(|w| &w[i * m..(i + 1) * m]) }, config))
        .collect()
}

/// Fits one model.
pub fn fit_model(design: &Design, data: Data<'_>, model: FitModel, config: &FitConfig) -> FitResult {
    let p = model.n_params(design.form);
    let n_valid = match data.n_valid() {
        Some(n) if n >= p.max(1) => n,
        Some(n) => return FitResult::invalid(model, n),
        None => return FitResult::invalid(model, 0),
    };
    let mut result = match (design.form, config.solver, model) {
        (Form::Normalized, _, _) => lm::fit_normalized(design, data, model, config),
        (_, _, FitModel::Lambert) => separable::fit_lambert(design, data),
        (_, Solver::Separable, _) => separable::fit_separable(design, data, model, config),
        (_, Solver::Plain, _) => lm::fit_plain(design, data, model, config),
    };
    result.n_valid = n_valid;
    finish(design, data, &mut result, config);
    result
}

/// Cost, RMS, bounds, standard errors, BIC and the singular status, from the final parameters.
pub(crate) fn finish(design: &Design, data: Data<'_>, r: &mut FitResult, config: &FitConfig) {
    let stats = stats::jacobian_stats(design, data, r.model, r.sigma, r.k, r.scale);
    finish_from_stats(r, &stats, design.form, config);
}

/// `finish` from the statistics of a final pass (computed here or by the GPU kernel): `stats.jtj`
/// over the columns of `FitModel::fitted_params`.
pub fn finish_from_stats(r: &mut FitResult, stats: &stats::Stats, form: Form, config: &FitConfig) {
    r.cost = stats.cost;
    r.rms = if stats.weight_sum > 0.0 { (2.0 * stats.cost / stats.weight_sum).sqrt() } else { 0.0 };
    let mut at_bound = Vec::new();
    let fitted = r.model.fitted_params(form);
    // On a bound to within the step tolerance (f32 leaves k a rounding away from 1).
    let tol = config.xtol.max(1e-12);
    let bound = |name: &str| match name {
        "sigma" => r.sigma <= config.sigma_min * (1.0 + tol) || r.sigma >= SIGMA_MAX * (1.0 - tol),
        "k" => r.k <= tol || r.k >= 1.0 - tol,
        _ => r.scale <= 0.0,
    };
    for name in fitted {
        if bound(name) {
            at_bound.push(*name);
        }
    }
    // Covariance over the parameters off their bounds: s² (JᵀJ)⁻¹, s² = 2·cost/(n − p).
    let mut free_buf = [0usize; 3];
    let mut n_free = 0;
    for (i, name) in fitted.iter().enumerate() {
        if !at_bound.contains(name) {
            free_buf[n_free] = i;
            n_free += 1;
        }
    }
    let free = &free_buf[..n_free];
    let dof = r.n_valid as f64 - fitted.len() as f64;
    let s2 = if dof > 0.0 { 2.0 * stats.cost / dof } else { f64::NAN };
    let mut stderr = StdErrors::default();
    // Where each fitted parameter sits in (σ, k, scale).
    let slot = |name: &str| match name {
        "sigma" => 0,
        "k" => 1,
        _ => 2,
    };
    let mut covariance = None;
    match stats::invert_sub(&stats.jtj, free) {
        Some(inv) => {
            for (a, &i) in free.iter().enumerate() {
                let se = (s2 * inv[a][a]).sqrt();
                let se = if se.is_finite() { Some(se) } else { None };
                match fitted[i] {
                    "sigma" => stderr.sigma = se,
                    "k" => stderr.k = se,
                    _ => stderr.scale = se,
                }
            }
            let mut c = [[0.0; 3]; 3];
            for (a, &i) in free.iter().enumerate() {
                for (b, &j) in free.iter().enumerate() {
                    c[slot(fitted[i])][slot(fitted[j])] = s2 * inv[a][b];
                }
            }
            covariance = (!free.is_empty() && c.iter().flatten().all(|v| v.is_finite())).then_some(c);
        }
        None => {
            if !free.is_empty() {
                r.status = Status::Singular;
            }
        }
    }
    r.stderr = stderr;
    r.covariance = covariance;
    r.at_bound = at_bound;
    let n = r.n_valid as f64;
    r.bic = n * (2.0 * stats.cost / n).max(1e-300).ln() + fitted.len() as f64 * n.ln();
}
