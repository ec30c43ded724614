//! `tson captures check`: validate a capture set and print what a fit will see.

use std::path::PathBuf;

use clap::Args;
use tson_engine::capture::check::{check, MIRROR_HALF_ANGLE_DEG};
use tson_engine::capture::{CaptureSet, MANIFEST};

use crate::error::{CliError, CliResult};
use crate::figures::coverage::{CoverageFigure, CoveragePanel};

/// Read a capture set as `tson fit` would, without fitting, and print its captures, the distinct
/// light and view directions, each capture's saturated and masked fractions of texels, and which
/// models its design can determine; --plot writes the views per light on the equal-area
/// hemisphere.
#[derive(Args, Debug)]
pub struct CheckArgs {
    /// Capture-set folder (captures.json and its images); only read.
    pub dir: PathBuf,
    /// Write the coverage plot (PNG): one equal-area disk per light direction with its views.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
}

pub fn run(args: CheckArgs, _verbose: bool) -> CliResult {
    if let Some(plot) = &args.plot {
        if plot.extension().is_none_or(|e| !e.eq_ignore_ascii_case("png")) {
            return Err(CliError::input(format!("--plot {}: the coverage plot is a PNG (FILE.png)", plot.display())));
        }
        if plot.starts_with(&args.dir)
            || std::fs::canonicalize(plot.parent().unwrap_or(plot)).ok() == std::fs::canonicalize(&args.dir).ok()
        {
            return Err(CliError::input(format!(
                "--plot {}: inside the capture set, which check only reads",
                plot.display()
            )));
        }
    }
    let set = CaptureSet::open(&args.dir)?;
    let report = check(&set)?;
    let (w, h, c) = report.grid;
    let files: usize = report.captures.iter().map(|s| s.files).sum();
    let brackets = report.captures.iter().filter(|s| s.files > 1).count();
    println!(
        "{}: sample `{}` ({} × {} mm), {} captures from {files} files ({brackets} exposure brackets), \
         texel grid {w}×{h}, {}",
        args.dir.join(MANIFEST).display(),
        set.manifest.sample.name,
        set.manifest.sample.width_mm,
        set.manifest.sample.height_mm,
        report.captures.len(),
        if c == 3 { "RGB" } else { "gray" }
    );
    println!("{} distinct light directions, {} distinct view directions", report.lights.len(), report.views.len());
    println!(
        "{:>4} {:<24} {:>15} {:>15} {:>5} {:>7} {:>10} {:>8}",
        "#", "file", "light θ/φ °", "view θ/φ °", "files", "θh °", "saturated", "masked"
    );
    for (j, s) in report.captures.iter().enumerate() {
        println!(
            "{j:>4} {:<24} {:>15} {:>15} {:>5} {:>7.1} {:>9.1}% {:>7.1}%",
            s.file,
            format!("{:.1}/{:.1}", s.light.theta, s.light.phi),
            format!("{:.1}/{:.1}", s.view.theta, s.view.phi),
            s.files,
            s.half_angle_deg,
            100.0 * s.saturated,
            100.0 * s.masked
        );
    }
    let mean = |f: &dyn Fn(&tson_engine::capture::check::CaptureStats) -> f64| {
        report.captures.iter().map(f).sum::<f64>() / report.captures.len() as f64
    };
    println!(
        "over all captures: {:.1}% of texels saturated, {:.1}% masked; θh: the half vector's angle from the \
         normal (the specular lobe: θh ≤ {MIRROR_HALF_ANGLE_DEG}°)",
        100.0 * mean(&|s| s.saturated),
        100.0 * mean(&|s| s.masked)
    );
    for m in &report.models {
        println!(
            "model {:<7} {}: {}",
            m.model.name(),
            if m.determined { "can be fitted" } else { "cannot be determined" },
            m.reason
        );
    }
    if let Some(plot) = &args.plot {
        let panels = report
            .lights
            .iter()
            .map(|light| CoveragePanel {
                light: *light,
                views: report
                    .captures
                    .iter()
                    .enumerate()
                    .filter(|(_, s)| s.light.same_direction(light))
                    .map(|(j, s)| (j, s.view, s.masked))
                    .collect(),
            })
            .collect();
        let figure = CoverageFigure { title: format!("{}: views per light", set.manifest.sample.name), panels };
        let png = crate::figures::png_bytes(&figure)
            .map_err(|e| CliError::Failure(format!("{}: drawing the coverage plot: {e}", plot.display())))?;
        tson_engine::files::write_atomic(plot, png)?;
        println!("wrote {}", plot.display());
    }
    Ok(())
}
