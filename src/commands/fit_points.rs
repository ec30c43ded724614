//! `tson fit-points`: fit a model to the measurements of one sample (a points CSV).

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use serde_json::json;
use tson_engine::fit::{self, lm, Data, Design, FitConfig, Form, ModelChoice};
use tson_engine::points::Points;

use super::{FitModelArg, SolverArg};
use crate::backend::{self, BackendArg};
use crate::error::{CliError, CliResult};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FormArg {
    /// Relative radiance (or BRDF with --brdf): model scale·L; parameters σ, k, scale.
    Scaled,
    /// The paper's form: values are L/L(θr = 0) for the same light; parameters σ, k.
    Normalized,
}

/// Fit a model to one sample's measurements.
///
/// INPUT has theta_i,phi_i,theta_r,phi_r (degrees) and value, and may have weight (≥ 0; 0 masks a
/// row out). Prints one JSON object with the parameters, cost ½Σw·r², RMS, iterations, status,
/// standard errors and the parameters on a bound.
#[derive(Args, Debug)]
pub struct FitPointsArgs {
    #[arg(long, value_enum, default_value = "scaled")]
    pub form: FormArg,
    /// The values are BRDF (scaled form: model scale·L/cos θi).
    #[arg(long)]
    pub brdf: bool,
    #[arg(long, value_enum, default_value = "tson")]
    pub model: FitModelArg,
    /// Solver; by default the faster one measured for the backend (`tson bench fit`): separable on
    /// the CPU, plain on the GPU.
    #[arg(long, value_enum)]
    pub solver: Option<SolverArg>,
    /// σ starts in radians, comma-separated; every start is run and the lowest cost kept.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true, default_values_t = fit::DEFAULT_SIGMA_STARTS.to_vec())]
    pub starts: Vec<f64>,
    /// Lower bound of σ, radians.
    #[arg(long, allow_negative_numbers = true, default_value_t = fit::SIGMA_MIN)]
    pub sigma_min: f64,
    #[arg(long, default_value_t = 200)]
    pub max_iterations: u32,
    /// Add Oren–Nayar's interreflection term to D.
    #[arg(long)]
    pub interreflection: bool,
    /// cpu: f64 (the reference); gpu: the batched f32 kernel (scaled forms).
    #[arg(long, value_enum, default_value = "cpu")]
    pub backend: BackendArg,
    /// Points CSV, or `-` for standard input.
    pub input: PathBuf,
}

pub fn run(args: FitPointsArgs, verbose: bool) -> CliResult {
    if args.brdf && args.form == FormArg::Normalized {
        return Err(CliError::input("--brdf applies to --form scaled only (the normalized form is a ratio)"));
    }
    let form = match (args.form, args.brdf) {
        (FormArg::Normalized, _) => Form::Normalized,
        (FormArg::Scaled, true) => Form::ScaledBrdf,
        (FormArg::Scaled, false) => Form::Scaled,
    };

    let model = ModelChoice::from(args.model);
    let config = FitConfig {
        form,
        model,
        solver: match args.solver {
            Some(s) => s.into(),
            None if args.backend == BackendArg::Gpu => tson_engine::gpu::fit::DEFAULT_SOLVER,
            None => fit::DEFAULT_SOLVER,
        },
        sigma_starts: args.starts.clone(),
        sigma_min: args.sigma_min,
        max_iterations: args.max_iterations,
        interreflection: args.interreflection,
        ..Default::default()
    };
    config.check()?;
    let points = Points::read(&args.input, form)?;
    let (pairs, values) = (points.pairs(), &points.values);
    let design = Design::new(&pairs, form, args.interreflection);
    let data = Data { values, weights: points.weights.as_deref() };
    let n_valid = (0..points.len()).filter(|&i| points.weight(i) > 0.0).count();
    let opened = backend::open(args.backend, verbose)?;
    let result = opened.backend().fit_one(&design, data, &config)?;
    if result.status == fit::Status::InvalidInput {
        let p = match model {
            ModelChoice::Fixed(m) => m.n_params(form),
            ModelChoice::Auto => 1,
        };
        return Err(CliError::input(format!(
            "{}: {n_valid} observations with weight > 0; the model has {p} parameters",
            args.input.display()
        )));
    }
    let starts: Vec<_> = lm::starts(&design, data, result.model, &config)
        .into_iter()
        .map(|[s, k, a]| json!({"sigma": s, "k": k, "scale": a}))
        .collect();
    let mut out = serde_json::to_value(&result).expect("serializable");
    let extra = json!({
        "form": form, "solver": config.solver, "starts": starts, "backend": opened.describe(),
        "n_observations": values.len(),
    });
    if let (Some(o), Some(e)) = (out.as_object_mut(), extra.as_object()) {
        o.extend(e.clone());
    }
    println!("{}", serde_json::to_string_pretty(&out).expect("serializable"));
    Ok(())
}
