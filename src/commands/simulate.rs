//! `tson simulate`: a capture set of a procedural sample with known truth.

use std::path::PathBuf;

use clap::builder::TypedValueParser;
use clap::{Args, ValueEnum};
use tson_engine::capture::near_field::NearField;
use tson_engine::files::OutputFolder;
use tson_engine::simulate::{simulate_into, CameraModel, FileFormat, Preset, SimulateOptions};

use crate::error::CliResult;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PresetArg {
    /// Red brick: σ 0.3524 rad, k 0.0268 (the paper's brick), with mortar joints.
    Brick,
    /// Painted brick: σ 0.3574 rad, k 0.005, nearly white.
    PaintedBrick,
    /// Glazed tile: σ 0.1064 rad, k 0.314 (glossy), with grout lines.
    SmoothTile,
    /// Unglazed tile: σ 0.3819 rad, k 0.0808.
    RoughTile,
    /// Brick on the left, smooth tile on the right.
    Mixed,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    /// PNG (8 or 16 bits; OpenEXR for --bits 32).
    Png,
    /// Uncompressed TIFF (8 or 16 bits), the exposure time in its EXIF.
    Tiff,
    /// Camera RAW: a DNG of a 14-bit RGGB Bayer mosaic at twice the resolution, with its black
    /// and white levels, as-shot white balance and exposure time (--bits 16).
    Dng,
}

/// Write a simulated capture set (16-bit linear or 8-bit sRGB PNGs, captures.json) and its ground
/// truth (truth.exr: sigma, k, albedo, albedo.R/G/B).
#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// The simulated sample.
    #[arg(long, value_enum)]
    pub preset: PresetArg,
    /// Texels per side.
    #[arg(long, default_value_t = 128)]
    pub size: usize,
    /// Capture directions: `paper69` (the paper's 22 reduced positions and the normal view at
    /// each of its three incident directions), a number N (`tson plan --faces N`: an equal-area
    /// sampling of N faces, reduced, at the paper's incident directions) or a plan file
    /// (`tson plan --json`).
    #[arg(long, default_value = "paper69")]
    pub views: String,
    /// Noise scale: photon noise noise·√v, read noise noise/10 (v in full-scale units); 0 for none.
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.01)]
    pub noise: f64,
    /// Seed of the noise and of the sample's texture: the same seed writes the same set.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// 16: linear 16-bit PNG; 8: sRGB 8-bit PNG; 32: linear float OpenEXR (saturated at 1, as
    /// the PNGs are at their maximum).
    #[arg(long, default_value_t = 16,
          value_parser = clap::builder::PossibleValuesParser::new(["8", "16", "32"]).map(|s| s.parse::<u8>().expect("listed")))]
    pub bits: u8,
    /// Write the oblique views (θ > 0) raw, as a distant camera sees them (the sample's corners in
    /// captures.json), for `tson fit` to rectify.
    #[arg(long)]
    pub unrectified: bool,
    /// Near-field geometry: the camera's distance from the sample's centre, mm (the sample is
    /// 50 mm × 50 mm).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub camera_distance: Option<f64>,
    /// Near-field geometry: the lamp's distance from the sample's centre, mm.
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub light_distance: Option<f64>,
    /// Expose for the brightest pixel at 90 % of full scale, so that no specular peak saturates
    /// (the default lets glossy peaks saturate, as a single exposure does).
    #[arg(long)]
    pub unsaturated: bool,
    /// Multiply the set's exposure by F: above 1, more of the glossy peaks saturate (as when
    /// exposing for the diffuse reflection); --brackets adds shorter exposures to it.
    #[arg(long, value_name = "F", default_value_t = 1.0, allow_negative_numbers = true)]
    pub exposure_factor: f64,
    /// The files' format.
    #[arg(long, value_enum, default_value = "png")]
    pub format: FormatArg,
    /// Write each capture as an exposure bracket: its exposure factors, comma-separated, each in
    /// (0, 1] (e.g. 1,0.125,0.015625: the default exposure and two shorter ones).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub brackets: Vec<f64>,
    /// Lens vignetting: the images fall off as 1 − V·r² from the centre (r = 1 at the corners);
    /// the set gets a flat field (flat.EXT) that divides it out.
    #[arg(long, value_name = "V", default_value_t = 0.0, allow_negative_numbers = true)]
    pub vignetting: f64,
    /// Raw value of no light added to every sample (--bits 16 or --format dng): in the manifest's
    /// camera for PNG and TIFF, in the file for DNG.
    #[arg(long, default_value_t = 0)]
    pub black_level: u16,
    /// The capture-set folder to write. An existing folder is replaced only if tson wrote it.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace --out even if tson did not write it (a plan file given to --views is never replaced).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: SimulateArgs, _verbose: bool) -> CliResult {
    let views = super::views_arg("--views", &args.views)?;
    let preset = match args.preset {
        PresetArg::Brick => Preset::Brick,
        PresetArg::PaintedBrick => Preset::PaintedBrick,
        PresetArg::SmoothTile => Preset::SmoothTile,
        PresetArg::RoughTile => Preset::RoughTile,
        PresetArg::Mixed => Preset::Mixed,
    };
    let near_field = NearField { camera_mm: args.camera_distance, light_mm: args.light_distance };
    let options = SimulateOptions {
        preset,
        size: args.size,
        views,
        noise: args.noise,
        seed: args.seed,
        bits: args.bits,
        unrectified: args.unrectified,
        near_field,
        unsaturated: args.unsaturated,
        camera: CameraModel {
            format: match args.format {
                FormatArg::Png => FileFormat::Png,
                FormatArg::Tiff => FileFormat::Tiff,
                FormatArg::Dng => FileFormat::Dng,
            },
            exposure_factor: args.exposure_factor,
            brackets: args.brackets,
            vignetting: args.vignetting,
            black_level: args.black_level,
        },
    };
    let plan = std::path::Path::new(&args.views);
    let inputs: Vec<&std::path::Path> = if plan.is_file() { vec![plan] } else { vec![] };
    simulate_into(OutputFolder { target: &args.out, kind: "captures", inputs: &inputs, force: args.force }, &options)?;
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
