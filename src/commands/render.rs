//! `tson render`: a fitted sample relit under one light and view direction, drawn with wgpu from
//! its maps (shaders/relight.wgsl, the same functions the viewer's page runs in the browser).

use std::path::PathBuf;

use clap::Args;
use tson_engine::geometry::Angles;
use tson_engine::gpu::render::{render, Output, Scene};
use tson_engine::maps::Maps;
use tson_engine::relight;

use super::parse_direction;
use crate::backend::{self, BackendArg};
use crate::error::{CliError, CliResult};

/// Relight MAPS/maps.exr under --light and --view (THETA,PHI in degrees) at --exposure; writes a
/// PNG (8-bit sRGB) or an OpenEXR (linear RGB × exposure), one pixel per texel.
#[derive(Args, Debug)]
pub struct RenderArgs {
    pub maps: PathBuf,
    #[arg(long, value_name = "THETA,PHI", allow_hyphen_values = true)]
    pub light: String,
    #[arg(long, value_name = "THETA,PHI", allow_hyphen_values = true)]
    pub view: String,
    /// Radiance (for unit head-on irradiance) that maps to white.
    #[arg(long, allow_negative_numbers = true, default_value_t = 2.0)]
    pub exposure: f64,
    /// The lamp's distance from the sample's centre, mm (default: distant).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub light_distance: Option<f64>,
    /// The camera's distance from the sample's centre, mm (default: distant).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub camera_distance: Option<f64>,
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: RenderArgs, verbose: bool) -> CliResult {
    let light = parse_direction("--light", &args.light)?;
    let view = parse_direction("--view", &args.view)?;
    if !(args.exposure.is_finite() && args.exposure > 0.0) {
        return Err(CliError::input(format!("--exposure: must be positive, got {}", args.exposure)));
    }
    let ext = args.out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let output = match ext.as_deref() {
        Some("png") => Output::Display,
        Some("exr") => Output::Linear,
        _ => return Err(CliError::input(format!("--out {}: the file must end in .png or .exr", args.out.display()))),
    };
    tson_engine::files::check_file_target(&args.out)?;
    tson_engine::files::remove_stale_partials(&args.out);
    let path = if args.maps.is_dir() { args.maps.join("maps.exr") } else { args.maps.clone() };
    let maps = Maps::read_exr(&path).map_err(|e| CliError::input(e.to_string()))?;
    let texels = relight::texels(&maps).map_err(|e| CliError::input(format!("{}: {e}", path.display())))?;
    let opened = backend::open(BackendArg::Gpu, verbose)?;
    let ctx = opened.gpu().ok_or_else(|| CliError::Failure("tson render draws on the GPU".into()))?;
    let a = |(theta, phi): (f64, f64)| Angles { theta, phi }.direction();
    let dir = if args.maps.is_dir() {
        args.maps.clone()
    } else {
        args.maps.parent().map(|p| p.to_path_buf()).unwrap_or_default()
    };
    let (size_mm, warning) = relight::sample_size_mm(&dir, &maps);
    if let Some(why) = warning {
        eprintln!("tson: warning: {why}");
    }
    // A lamp or camera at or inside the sample's half diagonal would be among the texels.
    let half_diagonal = 0.5 * size_mm.0.hypot(size_mm.1);
    for (flag, d) in [("--light-distance", args.light_distance), ("--camera-distance", args.camera_distance)] {
        if d.is_some_and(|d| !(d.is_finite() && d > half_diagonal)) {
            return Err(CliError::input(format!(
                "{flag}: {} mm is within the {:.0} mm × {:.0} mm sample (must exceed its half diagonal, {half_diagonal:.1} mm)",
                d.unwrap_or_default(),
                size_mm.0,
                size_mm.1
            )));
        }
    }
    let scene = Scene {
        light: a(light),
        view: a(view),
        light_distance_mm: args.light_distance,
        camera_distance_mm: args.camera_distance,
        size_mm,
        grid: (maps.width, maps.height),
    };
    let pixels = render(ctx, &texels, &scene, args.exposure, output)?;
    let partial = tson_engine::files::partial_path(&args.out);
    tson_engine::files::register_partial(&partial);
    let (w, h) = (maps.width, maps.height);
    let written = match output {
        Output::Display => {
            let bytes: Vec<u8> =
                pixels.iter().flat_map(|p| p.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8)).collect();
            image::RgbImage::from_raw(w as u32, h as u32, bytes)
                .expect("size")
                .save_with_format(&partial, image::ImageFormat::Png)
                .map_err(|e| e.to_string())
        }
        Output::Linear => exr::prelude::write_rgb_file(&partial, w, h, |x, y| {
            let p = pixels[y * w + x];
            (p[0], p[1], p[2])
        })
        .map_err(|e| e.to_string()),
    };
    let result = written.and_then(|_| std::fs::rename(&partial, &args.out).map_err(|e| e.to_string()));
    let _ = std::fs::remove_file(&partial);
    tson_engine::files::unregister_partial(&partial);
    result.map_err(|e| CliError::Failure(format!("{}: {e}", args.out.display())))?;
    println!(
        "rendered {w}×{h} texels lit from ({}°, {}°), seen from ({}°, {}°), on {}: {}",
        light.0,
        light.1,
        view.0,
        view.1,
        opened.describe(),
        args.out.display()
    );
    Ok(())
}
