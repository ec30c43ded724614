//! `tson fit`: a capture set to per-texel maps (maps.exr) and summary.json.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use tson_engine::capture::CaptureSet;
use tson_engine::files::OutputFolder;
use tson_engine::fit::{FitConfig, ModelChoice, Refine};
use tson_engine::maps::fit::{fit_to_folder, load_for_fit, require_design, FolderFit};

use super::FitModelArg;
use crate::backend::{self, BackendArg};
use crate::error::{CliError, CliResult};

/// Fit every texel of a capture set and write MAPS/maps.exr (layers sigma, k, albedo — or
/// albedo.R/G/B and specular with --rgb —, rms, status, model, sigma_stderr, k_stderr, n_valid), a
/// colour-mapped PNG preview of each layer (scale in summary.json) and MAPS/summary.json.
///
/// A model the capture set's directions cannot determine is refused before fitting (exit 2,
/// saying what is missing and what the set can fit instead). Warnings about the maps (texels that did not converge, an albedo above 1, captures
/// mostly saturated or dark) go to standard error and summary.json.
#[derive(Args, Debug)]
pub struct FitArgs {
    /// Capture-set folder (captures.json and its images); only read.
    pub dir: PathBuf,
    /// The maps folder to write (maps.exr, previews, summary.json). An existing folder is replaced
    /// only if tson wrote it, and never the capture set or a folder holding or inside it.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace --out even if tson did not write it (the capture set is still never replaced).
    #[arg(long)]
    pub force: bool,
    /// The model fitted to every texel; `auto` keeps, per texel, the lowest BIC of Lambert,
    /// Oren–Nayar and TSON.
    #[arg(long, value_enum, default_value = "tson")]
    pub model: FitModelArg,
    /// Where the texels are fitted.
    #[arg(long, value_enum, default_value = "gpu")]
    pub backend: BackendArg,
    /// Fit the three channels (σ and the specular weight shared, the albedo per channel).
    #[arg(long)]
    pub rgb: bool,
    /// Working memory for the pixels of one band of texel rows, MiB: larger sets are decoded
    /// once to a scratch file and fitted band by band.
    #[arg(long, default_value_t = tson_engine::observations::DEFAULT_BAND_MIB, value_parser = clap::value_parser!(u64).range(1..))]
    pub band_mib: u64,
    /// Exit with code 3 when the fit warns (the maps are still written, warnings and all).
    #[arg(long)]
    pub strict: bool,
}

pub fn run(args: FitArgs, verbose: bool) -> CliResult {
    let started = Instant::now();
    let set = CaptureSet::open(&args.dir)?;
    let inputs = [args.dir.as_path()];
    let out = OutputFolder { target: &args.out, kind: "maps", inputs: &inputs, force: args.force };
    out.check()?;
    let model = ModelChoice::from(args.model);
    // By the directions alone before anything is decoded; the fit checks again with the masks.
    require_design(&set, &[], model)?;
    let style = |unit: &str| {
        indicatif::ProgressStyle::with_template(&format!(
            "{{msg:>8}} [{{bar:40}}] {{pos}}/{{len}} {unit}, {{eta}} left"
        ))
        .expect("template")
        .progress_chars("=> ")
    };
    let bar = indicatif::ProgressBar::new(set.manifest.images.len() as u64).with_style(style("images"));
    bar.set_message("loading");
    if args.rgb && set.grid()?.2 != 3 {
        return Err(CliError::input(format!("--rgb: the images of {} are gray", args.dir.display())));
    }
    let opened = tson_engine::stages::time("load: open device", || backend::open(args.backend, verbose))?;
    let solver = opened.backend().default_solver();
    let config = FitConfig { model, solver, refine: Refine::BestStart, ..Default::default() };
    let request = FolderFit {
        config,
        rgb: args.rgb,
        model: args.model.name().into(),
        previews: true,
        command_line: std::env::args().collect(),
    };
    let band_bytes = (args.band_mib as usize).saturating_mul(1 << 20);
    let bands = load_for_fit(&set, opened.backend(), &request, band_bytes, &|_| bar.inc(1))?;
    bar.finish_and_clear();
    let load_s = started.elapsed().as_secs_f64();
    let texels = bands.width * bands.height;
    let bar = indicatif::ProgressBar::new(texels as u64).with_style(style("texels"));
    bar.set_message("fitting");
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let summary =
        fit_to_folder(&set, &bands, opened.backend(), &request, out, load_s, &|done| bar.set_position(done as u64))?;
    bar.finish_and_clear();
    if verbose {
        eprint!("{}", summary.timings_table());
    }
    let fit_s = summary.timings_s.fit;
    println!(
        "fitted {} texels × {} captures in {fit_s:.2} s on {}; wrote {}/maps.exr and summary.json",
        texels,
        bands.captures,
        opened.describe(),
        args.out.display()
    );
    println!(
        "median σ {:.4} rad, k {:.4}, albedo {:.4}, rms {:.2e}; status {:?}",
        summary.stats.median_sigma,
        summary.stats.median_k,
        summary.stats.median_albedo,
        summary.stats.median_rms,
        summary.stats.status
    );
    for w in &summary.warnings {
        eprintln!("tson: warning: {}", w.message);
    }
    if args.strict && !summary.warnings.is_empty() {
        return Err(CliError::Warnings(format!(
            "--strict: the fit gave {} warning{} (the maps are written: {})",
            summary.warnings.len(),
            if summary.warnings.len() == 1 { "" } else { "s" },
            args.out.display()
        )));
    }
    Ok(())
}
