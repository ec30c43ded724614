//! `tson kernel`: the WGSL module of the GPU fit kernel a batch runs, as it is generated for a
//! design — to read it, diff it, or profile it outside tson.

use std::path::PathBuf;

use clap::Args;
use tson_engine::capture::CaptureSet;
use tson_engine::fit::{Design, FitConfig, Form, ModelChoice, Refine};
use tson_engine::gpu::fit::{self as gpu_fit, colour};

use super::{FitModelArg, SolverArg};
use crate::error::{CliError, CliResult};

/// Write the WGSL module of the GPU fit kernel for a design: the model's shader files, then the
/// constants, loads and observation passes generated for the batch (the design's direction-only
/// constants as literals), then the solver. --verbose reports the operations each pass runs per
/// observation, as `tson bench` counts them.
#[derive(Args, Debug)]
pub struct KernelArgs {
    /// The directions: `paper69` (the paper's 69 captures), a number N of equal-area faces (`tson
    /// plan --faces N`), a plan file (`tson plan --json`), or a capture set's folder.
    #[arg(long, default_value = "paper69")]
    pub design: String,
    /// The model the batch fits.
    #[arg(long, value_enum, default_value = "tson")]
    pub model: FitModelArg,
    /// The solver (default: the GPU's, plain LM).
    #[arg(long, value_enum)]
    pub solver: Option<SolverArg>,
    /// The kernel of a batch with weights given (a capture set's masked pixels run in a kernel
    /// that reads its 0/1 weights from the values, otherwise the same).
    #[arg(long)]
    pub weights: bool,
    /// The colour kernel (σ and the specular weight shared, the albedo per channel).
    #[arg(long)]
    pub rgb: bool,
    /// BRDF values (the design's 1/cos θi folded into the constants).
    #[arg(long)]
    pub brdf: bool,
    /// Oren–Nayar's interreflection term in D.
    #[arg(long)]
    pub interreflection: bool,
    /// Write the module to this file (default: standard output).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

pub fn run(args: KernelArgs, verbose: bool) -> CliResult {
    let pairs = match std::path::Path::new(&args.design) {
        dir if dir.join(tson_engine::capture::MANIFEST).is_file() => CaptureSet::open(dir)?.directions(),
        _ => {
            let angles = |(t, p): (f64, f64)| tson_engine::geometry::direction(t.to_radians(), p.to_radians());
            super::views_arg("--design", &args.design)?.into_iter().map(|(l, v)| (angles(l), angles(v))).collect()
        }
    };
    let form = if args.brdf { Form::ScaledBrdf } else { Form::Scaled };
    let design = Design::new(&pairs, form, args.interreflection);
    let config = gpu_fit::gpu_config(&FitConfig {
        model: ModelChoice::from(args.model),
        solver: args.solver.map_or(gpu_fit::DEFAULT_SOLVER, Into::into),
        refine: Refine::BestStart,
        interreflection: args.interreflection,
        ..Default::default()
    });
    let source = if args.rgb {
        colour::kernel_source(&design, &config, args.weights, false)
    } else {
        gpu_fit::kernel_source(&design, &config, args.weights, false)
    };
    if verbose && !args.rgb {
        let ops = gpu_fit::kernel_ops(&design, &config, args.weights);
        if let Some(scan) = ops.start_scan {
            eprintln!("tson: start scan: {} flops per fit", scan.flops);
        }
        for (name, pass) in [("normal_tson", ops.normal_tson), ("normal_on", ops.normal_on)] {
            eprintln!(
                "tson: {name}: {} flops and {} exp per observation, {} flops per pass",
                pass.per_observation.flops, pass.per_observation.exps, pass.per_pass.flops
            );
        }
    }
    match &args.out {
        Some(path) => tson_engine::files::write_atomic(path, &source)?,
        None => {
            use std::io::Write;
            std::io::stdout()
                .write_all(source.as_bytes())
                .map_err(|e| CliError::Failure(format!("standard output: {e}")))?;
        }
    }
    Ok(())
}
