//! `tson acquire`: runs a measurement plan on a rig, journaled and resumable, into a points file
//! for `tson fit-points` (radiometer rigs).

use std::path::PathBuf;

use clap::Args;
use tson_drivers::acquire::{self, Progress, Record, JOURNAL};
use tson_drivers::adaptive::{AdaptiveOptions, AdaptiveRun, Stop};
use tson_drivers::rig::{Rig, RigConfig};
use tson_drivers::DriverError;
use tson_engine::backend::Backend;
use tson_engine::capture::CaptureSet;
use tson_engine::files::OutputFolder;
use tson_engine::fit::{FitConfig, Refine};
use tson_engine::maps::fit::{fit_to_folder, load_for_fit, require_design, FolderFit};
use tson_engine::plan::{self, Plan};
use tson_engine::points::LiveFit;

use crate::error::{CliError, CliResult};

/// Run a plan (`paper`: the paper's 69 captures, or a plan file of `tson plan --json`) on the rig
/// of rig.toml, or with --adaptive let the fit choose each next capture. Each measurement is
/// appended to DIR/journal.jsonl and synced before the next move; --resume continues an
/// interrupted run of the same plan; DIR/points.csv holds the reached directions and integrated
/// radiances at the end. Ctrl-C stops all motion (exit code 130).
#[derive(Args, Debug)]
pub struct AcquireArgs {
    /// The plan: `paper` (the paper's 69 captures) or a plan file of `tson plan --json`.
    #[arg(long, required_unless_present = "adaptive", conflicts_with = "adaptive")]
    pub plan: Option<String>,
    /// Camera rigs: take a 6-capture seed, then after each refit the capture that most increases
    /// the information about σ, k and the albedo (`tson plan next`), until --budget or
    /// --target-stderr (sequence in DIR/adaptive.json).
    #[arg(long, requires = "budget")]
    pub adaptive: bool,
    /// With --adaptive: captures at most, the seed's included.
    #[arg(long, requires = "adaptive")]
    pub budget: Option<usize>,
    /// With --adaptive: stop once the 95th percentile over the texels of the standard errors of σ
    /// (radians) and of k are both at most this.
    #[arg(long, requires = "adaptive", allow_negative_numbers = true)]
    pub target_stderr: Option<f64>,
    /// With --adaptive: candidates are the pairs of an equal-area sampling of this many faces that
    /// the rig reaches.
    #[arg(long, requires = "adaptive", default_value_t = 60)]
    pub faces: usize,
    /// With --adaptive: clusters of fitted texels to plan for.
    #[arg(long, requires = "adaptive", default_value_t = tson_engine::planning::DEFAULT_REPRESENTATIVES)]
    pub representatives: usize,
    /// With --adaptive: what each pick maximizes (as `tson plan next --criterion`).
    #[arg(long, requires = "adaptive", value_enum, default_value = "a")]
    pub criterion: super::plan::CriterionArg,
    /// The rig file (rig.toml: devices, axes, kinematics), as docs/drivers.md describes it.
    #[arg(long)]
    pub rig: PathBuf,
    /// The run's folder: journal.jsonl as it goes, points.csv at the end (a camera rig: the
    /// capture set).
    #[arg(long)]
    pub out: PathBuf,
    /// Continue the run whose journal is in --out.
    #[arg(long)]
    pub resume: bool,
    /// Refit TSON after every measurement (DIR/live.json).
    #[arg(long)]
    pub live: bool,
}

struct Bar {
    bar: indicatif::ProgressBar,
    live: Option<PathBuf>,
}

impl Progress for Bar {
    fn start(&self, total: usize, done: usize) {
        self.bar.set_length(total as u64);
        self.bar.set_position(done as u64);
        self.bar.reset_eta();
    }

    fn stage(&self, what: &str) {
        self.bar.set_message(what.to_string());
    }

    fn record(&self, record: &Record, done: usize) {
        self.bar.set_position(done as u64);
        let exposure = record.image.as_ref().and_then(|im| im.exposure).filter(|&e| e != 1.0);
        self.bar.set_message(format!(
            "θi {:.1} θr {:.1} φr {:.1}{}",
            record.reached.light.theta,
            record.reached.view.theta,
            record.reached.view.phi,
            exposure.map_or(String::new(), |e| format!(" at exposure {e:.3}"))
        ));
        if let Some(dir) = &self.live {
            if let Err(e) = live_fit(dir) {
                self.bar.println(format!("live fit: {e}"));
            }
        }
    }
}

/// Refits the journal so far into DIR/live.json (radiometer rigs: scaled TSON on the CPU) or
/// DIR/live-maps/ (camera rigs: every texel, with the capture set of the images so far), each
/// written under a temporary name and renamed.
fn live_fit(dir: &std::path::Path) -> Result<(), String> {
    let records = acquire::read_journal(&dir.join(JOURNAL)).map_err(|e| e.to_string())?;
    if records.len() < 4 {
        return Ok(());
    }
    if records.iter().any(|r| r.image.is_some()) {
        return live_maps(dir, &records);
    }
    LiveFit::of(&acquire::points_of(&records)).write(dir).map_err(|e| e.to_string())
}

fn live_maps(dir: &std::path::Path, records: &[Record]) -> Result<(), String> {
    acquire::write_capture_set(dir, records, "live").map_err(|e| e.to_string())?;
    let set = CaptureSet::open(dir).map_err(|e| e.to_string())?;
    let request = FolderFit {
        config: FitConfig { refine: Refine::BestStart, ..Default::default() },
        rgb: false,
        model: "tson".into(),
        previews: false,
        command_line: std::env::args().collect(),
    };
    // Until the captures so far can determine TSON (the specular lobe sampled, enough
    // directions) there is nothing to show yet.
    if require_design(&set, &[], request.config.model).is_err() {
        return Ok(());
    }
    let bands = load_for_fit(&set, Backend::Cpu, &request, 256 << 20, &|_| {}).map_err(|e| e.to_string())?;
    // The run's own folder holds its capture set and these maps: neither is a user's input.
    let target = dir.join("live-maps");
    let out = OutputFolder { target: &target, kind: "maps", inputs: &[], force: false };
    fit_to_folder(&set, &bands, Backend::Cpu, &request, out, 0.0, &|_| {}).map_err(|e| e.to_string())?;
    Ok(())
}

fn bar(len: usize) -> indicatif::ProgressBar {
    indicatif::ProgressBar::new(len as u64).with_style(
        indicatif::ProgressStyle::with_template("{pos}/{len} [{bar:40}] {elapsed} elapsed, {eta} left  {msg}")
            .expect("template")
            .progress_chars("=> "),
    )
}

/// Runs `work` on the rig until it ends or Ctrl-C, which stops all motion (exit code 130).
fn on_rig<T>(
    config: RigConfig,
    work: impl AsyncFnOnce(
        &mut Rig,
        &mut std::pin::Pin<Box<dyn std::future::Future<Output = ()>>>,
    ) -> tson_drivers::Result<T>,
) -> CliResult<Option<T>> {
    let runtime =
        tokio::runtime::Runtime::new().map_err(|e| CliError::Failure(format!("cannot start the runtime: {e}")))?;
    let result = runtime.block_on(async {
        let mut rig = Rig::open(config);
        let mut interrupt: std::pin::Pin<Box<dyn std::future::Future<Output = ()>>> = Box::pin(async {
            let _ = tokio::signal::ctrl_c().await;
        });
        work(&mut rig, &mut interrupt).await
    });
    match result {
        Ok(t) => Ok(Some(t)),
        Err(DriverError::Interrupted) => Ok(None),
        Err(e) => Err(CliError::from(e)),
    }
}

fn interrupted() -> ! {
    eprintln!(
        "tson: interrupted: motion stopped; the journal holds every finished measurement (continue with --resume)"
    );
    std::process::exit(130);
}

fn adaptive(args: AcquireArgs, config: RigConfig) -> CliResult {
    let options = AdaptiveOptions {
        budget: args.budget.expect("clap: --adaptive requires --budget"),
        target_stderr: args.target_stderr,
        faces: args.faces,
        representatives: args.representatives,
        criterion: args.criterion.into(),
    };
    options.check().map_err(CliError::from)?;
    if config.camera().is_none() {
        return Err(CliError::input(format!(
            "{}: --adaptive needs a camera (kind \"folder-camera\" or \"gphoto2\"): it plans for the texels of a capture set",
            args.rig.display()
        )));
    }
    let journal = args.out.join(JOURNAL);
    let existing = acquire::read_journal(&journal).map_err(CliError::from)?;
    if !existing.is_empty() && !args.resume {
        return Err(CliError::input(format!(
            "{}: a run is there already ({} measurements); continue it with --resume, or choose another --out",
            journal.display(),
            existing.len()
        )));
    }
    if args.resume && existing.is_empty() && AdaptiveRun::read(&args.out).map_err(CliError::from)?.is_none() {
        return Err(CliError::input(format!("--resume: {} does not exist", journal.display())));
    }
    let progress = Bar { bar: bar(options.budget), live: args.live.then(|| args.out.clone()) };
    let out = args.out.clone();
    let result = on_rig(config, async |rig, interrupt| {
        tson_drivers::adaptive::run(rig, &options, &out, &progress, interrupt).await
    });
    progress.bar.finish_and_clear();
    let Some(run) = result? else { interrupted() };
    let why = match run.stopped {
        Some(Stop::Target) => "the target standard error reached",
        Some(Stop::NoCandidate) => "no candidate left adds information",
        _ => "the budget spent",
    };
    let p95 = run
        .stderr_p95
        .map_or(String::new(), |(s, k)| format!("; 95th percentile standard errors σ {s:.2e} rad, k {k:.2e}"));
    println!(
        "{} captures ({why}){p95}; a capture set in {} (captures.json, images/, the sequence in {})",
        run.sequence.len(),
        args.out.display(),
        tson_drivers::adaptive::STATE
    );
    Ok(())
}

pub fn run(args: AcquireArgs, _verbose: bool) -> CliResult {
    let config = RigConfig::read(&args.rig).map_err(CliError::from)?;
    if args.adaptive {
        return adaptive(args, config);
    }
    let plan_arg = args.plan.clone().expect("clap: --plan unless --adaptive");
    let captures = if plan_arg == "paper" {
        plan::paper69_degrees()
    } else {
        Plan::read(std::path::Path::new(&plan_arg))?.capture_degrees()
    };
    acquire::check_plan(&captures).map_err(|why| CliError::input(format!("{plan_arg}: {why}")))?;
    if config.radiometer().is_none() && config.camera().is_none() {
        return Err(CliError::input(format!(
            "{}: the rig has neither a radiometer (kind \"pr\") nor a camera (kind \"folder-camera\" or \"gphoto2\")",
            args.rig.display()
        )));
    }
    let journal = args.out.join(JOURNAL);
    // A journal without records (a start that failed before its first measurement) is no run.
    let existing = acquire::parse_journal(&journal).map_err(CliError::from)?;
    let records = existing.as_ref().map_or(0, |c| c.records.len());
    if records > 0 && !args.resume {
        return Err(CliError::input(format!(
            "{}: a run is there already ({records} measurements); continue it with --resume, or choose another --out",
            journal.display()
        )));
    }
    if args.resume && existing.is_none() {
        return Err(CliError::input(format!("--resume: {} does not exist", journal.display())));
    }
    if let Some(c) = &existing {
        acquire::check_journal(&journal, c, &captures).map_err(CliError::from)?;
    }
    let progress = Bar { bar: bar(captures.len()), live: args.live.then(|| args.out.clone()) };
    let out = args.out.clone();
    let result = on_rig(config, async |rig, interrupt| acquire::run(rig, &captures, &out, &progress, interrupt).await);
    progress.bar.finish_and_clear();
    match result? {
        Some(records) => {
            let output = if records.iter().any(|r| r.image.is_some()) {
                "a capture set in it (captures.json, images/)".to_string()
            } else {
                format!("points in {}/{}", args.out.display(), acquire::POINTS)
            };
            println!("{} measurements in {}/{JOURNAL}; {output}", records.len(), args.out.display());
            Ok(())
        }
        None => interrupted(),
    }
}
