//! `tson fit`: a capture set to per-texel maps (maps.exr) and summary.json.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use serde_json::json;
use tson_engine::capture::CaptureSet;
use tson_engine::fit::{FitConfig, FitModel, ModelChoice, Refine};
use tson_engine::maps::fit::fit_capture_set;
use tson_engine::observations::Bands;

use super::fit_points::FitModelArg;
use super::output::Staged;
use crate::backend::{self, BackendArg};
use crate::error::{CliError, CliResult};

/// Fit every texel of a capture set and write MAPS/maps.exr (layers sigma, k, albedo — or
/// albedo.R/G/B and specular with --rgb —, rms, status, model, sigma_stderr, k_stderr, n_valid), a
/// colour-mapped PNG preview of each layer (scale in summary.json) and MAPS/summary.json.
#[derive(Args, Debug)]
pub struct FitArgs {
    /// Capture-set folder (captures.json and its images).
    pub dir: PathBuf,
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, value_enum, default_value = "tson")]
    pub model: FitModelArg,
    #[arg(long, value_enum, default_value = "gpu")]
    pub backend: BackendArg,
    /// Fit the three channels (σ and the specular weight shared, the albedo per channel).
    #[arg(long)]
    pub rgb: bool,
    /// Working memory for the pixels of one band of texel rows, MiB: larger sets are decoded
    /// once to a scratch file and fitted band by band.
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u64).range(1..))]
    pub band_mib: u64,
}

pub fn run(args: FitArgs, verbose: bool) -> CliResult {
    let started = Instant::now();
    let set = CaptureSet::open(&args.dir)?;
    let style = |unit: &str| {
        indicatif::ProgressStyle::with_template(&format!(
            "{{msg:>8}} [{{bar:40}}] {{pos}}/{{len}} {unit}, {{eta}} left"
        ))
        .expect("template")
        .progress_chars("=> ")
    };
    let bar = indicatif::ProgressBar::new(set.manifest.images.len() as u64).with_style(style("images"));
    bar.set_message("loading");
    let bands = Bands::load(&set, (args.band_mib as usize).saturating_mul(1 << 20), &|_| bar.inc(1))?;
    bar.finish_and_clear();
    let load_s = started.elapsed().as_secs_f64();
    if args.rgb && bands.channels != 3 {
        return Err(CliError::input(format!("--rgb: the images of {} are gray", args.dir.display())));
    }
    let texels = bands.width * bands.height;
    let opened = backend::open(args.backend, verbose)?;
    let model = match args.model {
        FitModelArg::Tson => ModelChoice::Fixed(FitModel::Tson),
        FitModelArg::On => ModelChoice::Fixed(FitModel::OrenNayar),
        FitModelArg::Lambert => ModelChoice::Fixed(FitModel::Lambert),
        FitModelArg::Auto => ModelChoice::Auto,
    };
    let solver = opened.backend().default_solver();
    let config = FitConfig { model, solver, refine: Refine::BestStart, ..Default::default() };
    let staged = Staged::new(&args.out)?;
    let fit_started = Instant::now();
    let bar = indicatif::ProgressBar::new(texels as u64).with_style(style("texels"));
    bar.set_message("fitting");
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    let (maps, stats) =
        fit_capture_set(&set, &bands, opened.backend(), &config, args.rgb, &|done| bar.set_position(done as u64))?;
    bar.finish_and_clear();
    let fit_s = fit_started.elapsed().as_secs_f64();
    let write_started = Instant::now();
    maps.write_exr(&staged.path().join("maps.exr"))?;
    let previews = maps.write_previews(staged.path())?;
    let summary = json!({
        "format": "tson-maps/1",
        // Absolute, so that `tson report MAPS` finds the captures from anywhere.
        "captures": std::fs::canonicalize(&args.dir).unwrap_or_else(|_| args.dir.clone()).display().to_string(),
        "sample": set.manifest.sample.name,
        "width": bands.width, "height": bands.height, "channels": if args.rgb { 3 } else { 1 },
        "n_captures": bands.captures,
        "bands": bands.count(),
        "near_field": !set.near_field().is_far(),
        "unrectified_images": set.manifest.images.iter().filter(|im| im.rectified == Some(false)).count(),
        "backend": opened.describe(),
        "model": format!("{:?}", args.model).to_lowercase(),
        "solver": config.solver,
        "layers": maps.layers.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>(),
        "timings_s": {"load": load_s, "fit": fit_s, "write": write_started.elapsed().as_secs_f64()},
        "previews": previews,
        "stats": stats,
    });
    let summary_path = staged.path().join("summary.json");
    std::fs::write(&summary_path, serde_json::to_string_pretty(&summary).expect("json") + "\n")
        .map_err(|e| CliError::Failure(format!("{}: {e}", summary_path.display())))?;
    staged.commit()?;
    println!(
        "fitted {} texels × {} captures in {fit_s:.2} s on {}; wrote {}/maps.exr and summary.json",
        texels,
        bands.captures,
        opened.describe(),
        args.out.display()
    );
    println!(
        "median σ {:.4} rad, k {:.4}, albedo {:.4}, rms {:.2e}; status {:?}",
        stats.median_sigma, stats.median_k, stats.median_albedo, stats.median_rms, stats.status
    );
    Ok(())
}
