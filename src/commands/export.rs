//! `tson export`: a maps folder written out for another renderer (docs/export.md).

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use tson_engine::export::{export_fitted, export_mitsuba, ExportView, Fitted};
use tson_engine::files::OutputFolder;
use tson_engine::geometry::Angles;
use tson_engine::maps::Maps;

use super::parse_direction;
use crate::backend::{self, BackendArg};
use crate::error::{CliError, CliResult};

/// `--to`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ExportTarget {
    /// Mitsuba 3 with the TSON BSDF of the Python package (tson.mitsuba3): the exact model.
    Mitsuba,
    /// glTF 2.0: a textured quad with each texel's fitted GGX dielectric (KHR_materials_specular).
    Gltf,
    /// MaterialX: standard_surface (σ as the Oren–Nayar diffuse roughness) and open_pbr_surface
    /// (the EON diffuse fitted) documents with the same specular fit.
    Materialx,
    /// Blender: the same fit, the EON diffuse fitted, and a script building a Principled BSDF
    /// material.
    Blender,
}

/// Write MAPS (a maps folder or its maps.exr) for another renderer: with `--to mitsuba`, the σ,
/// specular and albedo textures and a Mitsuba 3 scene lit from --light and seen from --view
/// (THETA,PHI in degrees), one texel per pixel; with `--to gltf`, a glTF 2.0 quad with each
/// texel's fitted material and the per-texel conversion error.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The maps: a folder of `tson fit` (or `tson simulate`'s truth.exr, or any maps.exr).
    pub maps: PathBuf,
    /// The renderer or format to write for (docs/export.md gives each mapping).
    #[arg(long, value_enum)]
    pub to: ExportTarget,
    /// The scene's light direction.
    #[arg(long, value_name = "THETA,PHI", allow_hyphen_values = true, default_value = "45,180")]
    pub light: String,
    /// The scene's view direction (θ below 90°).
    #[arg(long, value_name = "THETA,PHI", allow_hyphen_values = true, default_value = "45,0")]
    pub view: String,
    /// The folder to write: the textures, the scene or document, and export.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing --out folder that tson did not write.
    #[arg(long)]
    pub force: bool,
    /// Where the fitted targets' searches run (the GGX roughness; for materialx and blender the
    /// EON albedo too): on the GPU in f32, each texel finished in f64; or all in f64 on the CPU.
    #[arg(long, value_enum, default_value = "gpu")]
    pub backend: BackendArg,
}

pub fn run(args: ExportArgs, verbose: bool) -> CliResult {
    let light = parse_direction("--light", &args.light)?;
    let view = parse_direction("--view", &args.view)?;
    if view.0 >= 90.0 {
        return Err(CliError::input(format!("--view: θ = {}° sees the sample edge-on; choose θ below 90°", view.0)));
    }
    let path = if args.maps.is_dir() { args.maps.join(tson_engine::maps::MAPS_FILE) } else { args.maps.clone() };
    let maps = Maps::read_exr(&path).map_err(|e| CliError::input(e.to_string()))?;
    let a = |(theta, phi): (f64, f64)| Angles { theta, phi }.direction();
    let export_view = ExportView { light: a(light), view: a(view) };
    let inputs = [args.maps.as_path()];
    let out = OutputFolder { target: &args.out, kind: "export", inputs: &inputs, force: args.force };
    let exported = match args.to {
        ExportTarget::Mitsuba => export_mitsuba(&path, &maps, &export_view, out)?,
        ExportTarget::Gltf | ExportTarget::Materialx | ExportTarget::Blender => {
            let target = match args.to {
                ExportTarget::Gltf => Fitted::Gltf,
                ExportTarget::Materialx => Fitted::MaterialX,
                _ => Fitted::Blender,
            };
            let opened = backend::open(args.backend, verbose)?;
            let (exported, summary) = export_fitted(target, opened.backend(), &path, &maps, out)?;
            let e = summary.conversion_error;
            println!(
                "conversion error (relative RMS over the hemisphere) over {} texels: median {:.4}, 95th percentile {:.4}, max {:.4}; fitted in {:.2} s",
                e.texels, e.median, e.p95, e.max, summary.fit_s
            );
            if let Some(d) = summary.diffuse_conversion_error {
                println!(
                    "EON diffuse against TSON's diffuse part (relative RMS): median {:.4}, 95th percentile {:.4}, max {:.4}",
                    d.median, d.p95, d.max
                );
            }
            exported
        }
    };
    if let Some(why) = exported.warning {
        eprintln!("tson: warning: {why}");
    }
    println!(
        "exported {}×{} texels for {:?} into {}: {}",
        exported.width,
        exported.height,
        args.to,
        args.out.display(),
        exported.files.join(", ")
    );
    Ok(())
}
