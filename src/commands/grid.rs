//! `tson grid`: the model over a dense 4-D grid of directions, written as float32 `.npy`.

use std::path::PathBuf;

use clap::Args;
use tson_engine::grid::{sidecar_path, Axis, GridFile, GridSpec};

use super::ModelArgs;
use crate::backend::{self, BackendArg};
use crate::error::{CliError, CliResult};

/// Evaluate a model over a dense grid [θi, φi, θr, φr] and write it as float32 .npy.
///
/// Each axis is START:STOP:COUNT in degrees, both ends included. The array has shape
/// [nθi, nφi, nθr, nφr] in C order; a JSON sidecar beside it names the axes and parameters.
#[derive(Args, Debug)]
pub struct GridArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Incident polar angles θi: A to B degrees (0 to 90), N values, both ends included.
    #[arg(long = "theta-i", value_name = "A:B:N", allow_hyphen_values = true)]
    pub theta_i: String,
    /// Incident azimuths φi: A to B degrees (−360 to 360), N values, both ends included.
    #[arg(long = "phi-i", value_name = "A:B:N", allow_hyphen_values = true)]
    pub phi_i: String,
    /// Viewing polar angles θr: A to B degrees (0 to 90), N values, both ends included.
    #[arg(long = "theta-r", value_name = "A:B:N", allow_hyphen_values = true)]
    pub theta_r: String,
    /// Viewing azimuths φr: A to B degrees (−360 to 360), N values, both ends included.
    #[arg(long = "phi-r", value_name = "A:B:N", allow_hyphen_values = true)]
    pub phi_r: String,
    /// Where the grid is evaluated.
    #[arg(long, value_enum, default_value = "gpu")]
    pub backend: BackendArg,
    /// Output .npy file (its sidecar is the same name with .json).
    #[arg(long)]
    pub out: PathBuf,
}

/// Parses START:STOP:COUNT (degrees) into a radian axis.
pub fn parse_axis(flag: &str, spec: &str) -> CliResult<Axis> {
    let bad =
        |why: &str| CliError::input(format!("{flag}: {why} (expected START:STOP:COUNT in degrees, got `{spec}`)"));
    let parts: Vec<&str> = spec.split(':').map(str::trim).collect();
    let [a, b, n] = parts[..] else { return Err(bad("three fields separated by `:`")) };
    let number = |s: &str| s.parse::<f64>().ok().filter(|v| v.is_finite());
    let (Some(start), Some(stop)) = (number(a), number(b)) else { return Err(bad("START and STOP must be numbers")) };
    let count: u32 = n.parse().ok().filter(|&c| c >= 1).ok_or_else(|| bad("COUNT must be an integer ≥ 1"))?;
    if count == 1 && start != stop {
        return Err(bad("a single value needs START = STOP"));
    }
    if flag.starts_with("--theta") && (start.min(stop) < 0.0 || start.max(stop) > 90.0) {
        return Err(CliError::input(format!("{flag}: θ must lie in [0°, 90°], got `{spec}`")));
    }
    Ok(Axis { start: start.to_radians(), stop: stop.to_radians(), count })
}

pub fn spec_from_args(model: &ModelArgs, axes: [(&str, &str); 4]) -> CliResult<GridSpec> {
    let m = model.model();
    let sigma = match model.sigma {
        Some(s) => s,
        None if m.uses_sigma() => return Err(CliError::input(format!("--sigma is required for --model {}", m.name()))),
        None => 1.0,
    };
    let k = match model.k {
        Some(k) => k,
        None if m.uses_k() => return Err(CliError::input(format!("--k is required for --model {}", m.name()))),
        None => 0.0,
    };
    let parsed = [
        parse_axis(axes[0].0, axes[0].1)?,
        parse_axis(axes[1].0, axes[1].1)?,
        parse_axis(axes[2].0, axes[2].1)?,
        parse_axis(axes[3].0, axes[3].1)?,
    ];
    let spec = GridSpec { model: m, options: model.options(), sigma, k, axes: parsed };
    spec.validate().map_err(|e| match e {
        tson_engine::Error::Invalid { what, message } if what == "sigma" || what == "k" => {
            CliError::input(format!("--{what}: {message}"))
        }
        other => other.into(),
    })?;
    Ok(spec)
}

pub fn run(args: GridArgs, verbose: bool) -> CliResult {
    let spec = spec_from_args(
        &args.model,
        [
            ("--theta-i", &args.theta_i),
            ("--phi-i", &args.phi_i),
            ("--theta-r", &args.theta_r),
            ("--phi-r", &args.phi_r),
        ],
    )?;
    let opened = backend::open(args.backend, verbose)?;
    let described = opened.describe();
    let mut file = GridFile::create(&spec, &args.out)?;
    opened.backend().grid_tiles(&spec, None, |tile| file.write(tile))?;
    let run = file.finish(&described)?;
    let shape = spec.shape().map(|n| n.to_string()).join("×");
    println!(
        "wrote {} ({} float32 values, shape {shape}) and {}",
        args.out.display(),
        run.values,
        sidecar_path(&args.out).display()
    );
    println!(
        "{:.3} M evaluations/s on {described} ({:.3} s including readback and writing)",
        run.evaluations_per_second / 1e6,
        run.seconds
    );
    if run.non_finite > 0 {
        eprintln!(
            "tson: warning: {} values are not finite (the normalizing L(θr = 0) underflowed to 0)",
            run.non_finite
        );
    }
    Ok(())
}
