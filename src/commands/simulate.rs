//! `tson simulate`: a capture set of a procedural sample with known truth.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use tson_engine::plan;
use tson_engine::simulate::{write_capture_set, Preset, SimulateOptions};

use super::output::Staged;
use crate::error::{CliError, CliResult};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PresetArg {
    Brick,
    PaintedBrick,
    SmoothTile,
    RoughTile,
    Mixed,
}

/// Write a simulated capture set (16-bit linear or 8-bit sRGB PNGs, captures.json) and its ground
/// truth (truth.exr: sigma, k, albedo, albedo.R/G/B).
#[derive(Args, Debug)]
pub struct SimulateArgs {
    #[arg(long, value_enum)]
    pub preset: PresetArg,
    /// Texels per side.
    #[arg(long, default_value_t = 128)]
    pub size: usize,
    /// Capture directions: `paper69` (the paper's 22 reduced positions and the normal view at
    /// each of its three incident directions).
    #[arg(long, default_value = "paper69")]
    pub views: String,
    /// Noise scale: photon noise noise·√v, read noise noise/10 (v in full-scale units); 0 for none.
    #[arg(long, default_value_t = 0.01)]
    pub noise: f64,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// 16: linear 16-bit PNG; 8: sRGB 8-bit PNG.
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u8).range(8..=16))]
    pub bits: u8,
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: SimulateArgs, _verbose: bool) -> CliResult {
    if args.bits != 8 && args.bits != 16 {
        return Err(CliError::input(format!("--bits: 8 or 16, got {}", args.bits)));
    }
    let views = match args.views.as_str() {
        "paper69" => plan::paper69_degrees(),
        other => {
            return Err(CliError::input(format!(
                "--views: `{other}` is not supported yet (only `paper69`; plan files come with `tson plan`)"
            )))
        }
    };
    let preset = match args.preset {
        PresetArg::Brick => Preset::Brick,
        PresetArg::PaintedBrick => Preset::PaintedBrick,
        PresetArg::SmoothTile => Preset::SmoothTile,
        PresetArg::RoughTile => Preset::RoughTile,
        PresetArg::Mixed => Preset::Mixed,
    };
    let staged = Staged::new(&args.out)?;
    let options = SimulateOptions { preset, size: args.size, views, noise: args.noise, seed: args.seed, bits: args.bits };
    write_capture_set(staged.path(), &options)?;
    staged.commit()?;
    println!(
        "wrote {}: {} captures of a {}×{} `{}` sample, its truth in truth.exr",
        args.out.display(),
        options.views.len(),
        args.size,
        args.size,
        preset.name()
    );
    Ok(())
}
