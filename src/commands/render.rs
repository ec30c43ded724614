//! `tson render`: a fitted sample relit under one light and view direction, drawn with wgpu from
//! its maps (shaders/relight.wgsl, the same functions the viewer's page runs in the browser).

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use tson_engine::geometry::Angles;
use tson_engine::gpu::render::{render, Output, Scene};
use tson_engine::maps::Maps;
use tson_engine::relight;
use tson_engine::relight::exposure::{auto_exposure, AUTO_PERCENTILE};
use tson_engine::relight::resample::{resample, Resample};

use super::parse_direction;
use crate::backend::{self, BackendArg};
use crate::error::{CliError, CliResult};

/// Relight a fitted sample from its maps under one light and one view, on the GPU with the WGSL the
/// viewer runs, and write the picture: a PNG of 8-bit sRGB display values, or an OpenEXR of linear
/// RGB radiance × exposure. The maps are resampled to --size first, so that every pixel is relit
/// at its own position on the sample.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// A maps folder of `tson fit`, or its maps.exr.
    pub maps: PathBuf,
    /// The direction to the lamp from the sample's centre: θ (0 to 90) and φ, degrees.
    #[arg(long, value_name = "THETA,PHI", allow_hyphen_values = true)]
    pub light: String,
    /// The direction to the camera from the sample's centre: θ (0 to 90) and φ, degrees.
    #[arg(long, value_name = "THETA,PHI", allow_hyphen_values = true)]
    pub view: String,
    /// The multiplier E of the radiance (for unit head-on irradiance) before the picture is clipped
    /// to [0, 1]: radiance 1/E shows as white. `auto`: the E that puts the 99th percentile of the
    /// lit pixels' brightest channel at white (printed), so that a glossy highlight clips only
    /// where it is brighter than 99 % of the sample.
    #[arg(long, value_name = "E|auto", default_value = "auto", allow_hyphen_values = true)]
    pub exposure: String,
    /// The picture's size in pixels, W or WxH (default: one pixel per texel; W alone keeps the
    /// maps' aspect ratio). The maps are resampled to it (--resample) and relit at every pixel.
    #[arg(long, value_name = "W[xH]")]
    pub size: Option<String>,
    /// How the maps are resampled to --size.
    #[arg(long, value_enum, default_value = "bicubic")]
    pub resample: ResampleArg,
    /// The lamp's distance from the sample's centre, mm (default: distant).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub light_distance: Option<f64>,
    /// The camera's distance from the sample's centre, mm (default: distant).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub camera_distance: Option<f64>,
    /// The image to write: FILE.png (8-bit sRGB) or FILE.exr (linear RGB × exposure).
    #[arg(long)]
    pub out: PathBuf,
}

/// `--resample`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ResampleArg {
    /// The texel under each pixel's centre: square texels, as the viewer draws them.
    Nearest,
    /// The 2 × 2 texels around each pixel's centre, linearly weighted.
    Bilinear,
    /// The 4 × 4 texels around each pixel's centre, Keys' cubic (Catmull–Rom): sharper edges.
    Bicubic,
}

impl From<ResampleArg> for Resample {
    fn from(r: ResampleArg) -> Resample {
        match r {
            ResampleArg::Nearest => Resample::Nearest,
            ResampleArg::Bilinear => Resample::Bilinear,
            ResampleArg::Bicubic => Resample::Bicubic,
        }
    }
}

/// The most pixels along either side of a picture.
const MAX_SIDE: usize = 16384;

/// `--size W[xH]` for maps of `grid` texels: (W, H), H from the maps' aspect ratio when absent.
fn parse_size(text: &str, grid: (usize, usize)) -> CliResult<(usize, usize)> {
    let bad = |why: &str| CliError::input(format!("--size: `{text}` {why}"));
    let side = |s: &str| {
        s.trim()
            .parse::<usize>()
            .ok()
            .filter(|n| (1..=MAX_SIDE).contains(n))
            .ok_or_else(|| bad(&format!("is not W or WxH with whole numbers of pixels from 1 to {MAX_SIDE}")))
    };
    match text.split_once(['x', 'X', '×']) {
        Some((w, h)) => Ok((side(w)?, side(h)?)),
        None => {
            let w = side(text)?;
            let h = ((w * grid.1) as f64 / grid.0.max(1) as f64).round().max(1.0) as usize;
            if h > MAX_SIDE {
                return Err(bad(&format!("makes the picture {h} pixels high, more than {MAX_SIDE}")));
            }
            Ok((w, h))
        }
    }
}

/// `--exposure`: a multiplier, or None for auto.
fn parse_exposure(text: &str) -> CliResult<Option<f64>> {
    if text == "auto" {
        return Ok(None);
    }
    match text.parse::<f64>() {
        Ok(e) if e.is_finite() && e > 0.0 => Ok(Some(e)),
        _ => Err(CliError::input(format!("--exposure: `{text}` is neither `auto` nor a positive multiplier"))),
    }
}

pub fn run(args: RenderArgs, verbose: bool) -> CliResult {
    let light = parse_direction("--light", &args.light)?;
    let view = parse_direction("--view", &args.view)?;
    let exposure = parse_exposure(&args.exposure)?;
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
    let grid = (maps.width, maps.height);
    let (w, h) = match &args.size {
        Some(text) => parse_size(text, grid)?,
        None => grid,
    };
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
        grid: (w, h),
    };
    // Two vectors of four f32 per pixel in one binding.
    let need = 32 * (w * h) as u64;
    if need > ctx.max_binding_bytes() {
        return Err(CliError::input(format!(
            "--size {}: {w}×{h} pixels need {} MiB in one GPU buffer; this adapter allows {} MiB",
            args.size.as_deref().unwrap_or_default(),
            need >> 20,
            ctx.max_binding_bytes() >> 20
        )));
    }
    let texels = resample(&texels, grid, (w, h), args.resample.into());
    let (exposure, pixels) = match exposure {
        Some(e) => (e, render(ctx, &texels, &scene, e, output)?),
        None => {
            let linear = render(ctx, &texels, &scene, 1.0, Output::Linear)?;
            let e = auto_exposure(&linear, AUTO_PERCENTILE);
            let pixels = match output {
                Output::Linear => linear.iter().map(|p| p.map(|c| (f64::from(c) * e) as f32)).collect(),
                Output::Display => render(ctx, &texels, &scene, e, output)?,
            };
            (e, pixels)
        }
    };
    let partial = tson_engine::files::partial_path(&args.out);
    tson_engine::files::register_partial(&partial);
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
    let pixels_from = if (w, h) == grid {
        format!("{w}×{h} texels")
    } else {
        format!("{w}×{h} pixels from {}×{} texels ({})", grid.0, grid.1, Resample::from(args.resample).name())
    };
    let how = if args.exposure == "auto" {
        format!(" (auto: the {AUTO_PERCENTILE}th percentile at white)")
    } else {
        String::new()
    };
    println!(
        "rendered {pixels_from} lit from ({}°, {}°), seen from ({}°, {}°), exposure ×{}{how}, on {}: {}",
        light.0,
        light.1,
        view.0,
        view.1,
        crate::format::significant(exposure, 3),
        opened.describe(),
        args.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_are_whole_pixels_and_a_width_alone_keeps_the_aspect_ratio() {
        assert_eq!(parse_size("256", (64, 32)).unwrap(), (256, 128));
        assert_eq!(parse_size("300x200", (64, 64)).unwrap(), (300, 200));
        assert_eq!(parse_size("300×200", (64, 64)).unwrap(), (300, 200));
        for bad in ["0", "-3", "1.5", "x", "10x", "99999", "100x0", "nan"] {
            let e = parse_size(bad, (64, 64)).unwrap_err();
            assert!(e.to_string().starts_with("--size:") && e.exit_code() == 2, "{bad}: {e}");
        }
    }

    #[test]
    fn the_help_states_the_automatic_exposure_percentile() {
        let c = RenderArgs::augment_args(clap::Command::new("render"));
        let help = c.get_arguments().find(|a| a.get_id() == "exposure").unwrap().get_help().unwrap().to_string();
        assert!(help.contains(&format!("{AUTO_PERCENTILE}th percentile")), "{help}");
        assert!(help.contains("multiplier"), "{help}");
    }
}
