//! `tson fit-many`: many capture sets fitted on a Dask cluster, one task per set. Dask runs in
//! Python, so this command runs the tson Python package's `tson.distributed` (python/tson), which
//! does the work, with the same arguments: the command is for those who do not write Python.

use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::Command;

use clap::{Args, ValueEnum};

use crate::error::{CliError, CliResult};

/// Fit every capture set DIR on a Dask cluster (a running scheduler, or a local cluster of N
/// worker processes), one task per set, each into OUT/<name>/ as `tson fit` writes it; prints a
/// table of the sets and writes OUT/summary.json. A set that fails is reported and the others go
/// on (exit 2 if any failed); a rerun skips the sets whose maps are complete and whose inputs are
/// unchanged. Runs the tson Python package with Dask (`pip install './python[distributed]'`),
/// found in the Python that TSON_PYTHON names (default: python3). See docs/scale-out.md.
#[derive(Args, Debug)]
pub struct FitManyArgs {
    /// Capture-set folders, each with its captures.json; their folder names must differ.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Folder of the maps folders (one per set, named as the set's folder) and summary.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Address of a running Dask scheduler, e.g. tcp://head:8786.
    #[arg(long, conflicts_with = "local", required_unless_present = "local")]
    pub scheduler: Option<String>,
    /// Start a local cluster of N worker processes (each with GPU=1 unless --backend cpu).
    #[arg(long, value_name = "N")]
    pub local: Option<u32>,
    /// Fit the three channels (σ and the specular weight shared, the albedo per channel).
    #[arg(long)]
    pub rgb: bool,
    /// The model fitted to every texel.
    #[arg(long, value_enum, default_value = "tson")]
    pub model: ManyModel,
    /// Force a backend (default: the GPU on workers with the resource GPU=1, else the CPU).
    #[arg(long, value_enum)]
    pub backend: Option<ManyBackend>,
    /// Show Dask's progress bar.
    #[arg(long)]
    pub progress: bool,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ManyModel {
    /// Torrance–Sparrow plus Oren–Nayar.
    Tson,
    /// Oren–Nayar alone.
    On,
    /// Lambert alone.
    Lambert,
    /// The three, the lowest BIC kept per texel.
    Auto,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ManyBackend {
    /// Each worker's GPU (f32).
    Gpu,
    /// Each worker's CPU cores (f64).
    Cpu,
}

/// The Python that runs `tson.distributed`.
fn python() -> String {
    std::env::var("TSON_PYTHON").unwrap_or_else(|_| "python3".to_string())
}

pub fn run(args: FitManyArgs, _verbose: bool) -> CliResult {
    let python = python();
    let probe = Command::new(&python).args(["-c", "import tson.distributed, distributed"]).output();
    let missing = match probe {
        Ok(p) if p.status.success() => None,
        Ok(p) => Some(String::from_utf8_lossy(&p.stderr).lines().last().unwrap_or_default().to_string()),
        Err(e) => Some(e.to_string()),
    };
    if let Some(why) = missing {
        return Err(CliError::input(format!(
            "tson fit-many runs on Dask through the tson Python package, which {python} cannot import ({why}): \
             install it with `pip install './python[distributed]'` from tson's repository, or set TSON_PYTHON \
             to a Python that has it"
        )));
    }
    let mut argv: Vec<String> = vec!["-m".into(), "tson.distributed".into()];
    argv.extend(args.dirs.iter().map(|d| d.display().to_string()));
    argv.extend(["--out".into(), args.out.display().to_string()]);
    if let Some(s) = &args.scheduler {
        argv.extend(["--scheduler".into(), s.clone()]);
    }
    if let Some(n) = args.local {
        argv.extend(["--local".into(), n.to_string()]);
    }
    if args.rgb {
        argv.push("--rgb".into());
    }
    let name = |v: &dyn Fn() -> Option<clap::builder::PossibleValue>| v().map(|p| p.get_name().to_string());
    argv.extend(["--model".into(), name(&|| args.model.to_possible_value()).expect("a model")]);
    if let Some(b) = args.backend {
        argv.extend(["--backend".into(), name(&|| b.to_possible_value()).expect("a backend")]);
    }
    if args.progress {
        argv.push("--progress".into());
    }
    // The Python process takes this one's place: its output, signals and exit code are the command's.
    let e = Command::new(&python).args(&argv).exec();
    Err(CliError::Failure(format!("cannot run {python}: {e}")))
}
