//! One module per subcommand, and the arguments several of them share.

pub mod acquire;
pub mod bench;
pub mod captures;
pub mod captures_check;
pub mod captures_convert;
pub mod captures_init;
pub mod demo;
pub mod eval;
pub mod export;
pub mod fit_many;
pub mod fit_maps;
pub mod fit_points;
pub mod grid;
pub mod instrument;
pub mod kernel;
pub mod plan;
pub mod profile;
pub mod render;
pub mod report;
pub mod sim_devices;
pub mod simulate;
pub mod texture;
pub mod view;

use clap::{Args, ValueEnum};
use tson_engine::fit::{FitModel, ModelChoice, Solver};
use tson_engine::plan as plans;
use tson_engine::{EvalOptions, Model};

use crate::error::{CliError, CliResult};

/// `--model`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ModelArg {
    /// L = kS + (1−k)D (paper eq. 4).
    Tson,
    /// Torrance–Sparrow S alone (eq. 2).
    Ts,
    /// Oren–Nayar D alone (eq. 3).
    On,
    /// cos θi / π.
    Lambert,
}

impl From<ModelArg> for Model {
    fn from(m: ModelArg) -> Model {
        match m {
            ModelArg::Tson => Model::Tson,
            ModelArg::Ts => Model::TorranceSparrow,
            ModelArg::On => Model::OrenNayar,
            ModelArg::Lambert => Model::Lambert,
        }
    }
}

/// The model and the quantity to compute, shared by `eval` and `grid`.
#[derive(Args, Clone, Debug)]
pub struct ModelArgs {
    /// The model evaluated.
    #[arg(long, value_enum, default_value = "tson")]
    pub model: ModelArg,
    /// Facet slope standard deviation σ, radians (0 < σ).
    #[arg(long, allow_negative_numbers = true)]
    pub sigma: Option<f64>,
    /// Specular fraction k, 0 ≤ k ≤ 1.
    #[arg(long, allow_negative_numbers = true)]
    pub k: Option<f64>,
    /// Add Oren–Nayar's interreflection term L2 (off by default, as in the paper).
    #[arg(long)]
    pub interreflection: bool,
    /// Report the BRDF (radiance / cos θi, sr⁻¹) instead of the radiance.
    #[arg(long)]
    pub brdf: bool,
    /// Divide by the value at θr = 0 for the same light direction (the paper's normalized form).
    #[arg(long)]
    pub normalized: bool,
}

impl ModelArgs {
    pub fn model(&self) -> Model {
        self.model.into()
    }

    pub fn options(&self) -> EvalOptions {
        EvalOptions { interreflection: self.interreflection, brdf: self.brdf, normalized: self.normalized }
    }
}

/// Formats a value with the shortest representation that reads back to the same number.
pub fn format_value(v: f64, f32_precision: bool) -> String {
    if f32_precision {
        format!("{}", v as f32)
    } else {
        format!("{v}")
    }
}

/// `--model` of the fits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FitModelArg {
    Tson,
    On,
    Lambert,
    /// Lambert, Oren–Nayar and TSON, the lowest BIC kept.
    Auto,
}

impl From<FitModelArg> for ModelChoice {
    fn from(m: FitModelArg) -> ModelChoice {
        match m {
            FitModelArg::Tson => ModelChoice::Fixed(FitModel::Tson),
            FitModelArg::On => ModelChoice::Fixed(FitModel::OrenNayar),
            FitModelArg::Lambert => ModelChoice::Fixed(FitModel::Lambert),
            FitModelArg::Auto => ModelChoice::Auto,
        }
    }
}

impl FitModelArg {
    /// The name the maps' summary records.
    pub fn name(self) -> &'static str {
        match self {
            FitModelArg::Tson => "tson",
            FitModelArg::On => "on",
            FitModelArg::Lambert => "lambert",
            FitModelArg::Auto => "auto",
        }
    }
}

pub fn parse_direction(flag: &str, text: &str) -> CliResult<(f64, f64)> {
    let bad = || {
        CliError::input(format!("{flag}: `{text}` is not THETA,PHI in degrees with θ in [0, 90] and φ in [−360, 360]"))
    };
    let (t, p) = text.split_once(',').ok_or_else(bad)?;
    let (t, p): (f64, f64) = (t.trim().parse().map_err(|_| bad())?, p.trim().parse().map_err(|_| bad())?);
    if !(0.0..=90.0).contains(&t) || !(p.abs() <= 360.0) {
        return Err(bad());
    }
    Ok((t, p))
}

/// `--solver` of the fits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SolverArg {
    /// LM over σ with the linear parameters solved exactly (variable projection).
    Separable,
    /// LM over all parameters.
    Plain,
}

impl From<SolverArg> for Solver {
    fn from(s: SolverArg) -> Solver {
        match s {
            SolverArg::Separable => Solver::Separable,
            SolverArg::Plain => Solver::Plain,
        }
    }
}

/// The (light, view) pairs, degrees, of a `--views` argument: `paper69`, a number N of
/// equal-area faces (`tson plan --faces N` at the paper's incident directions), or a plan file.
pub fn views_arg(flag: &str, text: &str) -> CliResult<Vec<plans::CaptureDegrees>> {
    match text {
        "paper69" => Ok(plans::paper69_degrees()),
        other => match other.parse::<usize>() {
            Ok(n) => Ok(plans::Plan::equal_area(n, &plans::PAPER_INCIDENT)
                .map_err(|e| CliError::input(format!("{flag} {other}: {e}")))?
                .capture_degrees()),
            Err(_) if std::path::Path::new(other).is_file() => {
                Ok(plans::Plan::read(std::path::Path::new(other))?.capture_degrees())
            }
            Err(_) => Err(CliError::input(format!(
                "{flag}: `{other}` is neither `paper69`, a number of faces, nor a plan file"
            ))),
        },
    }
}
