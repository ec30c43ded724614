//! `tson captures init`: captures.json for a folder of photographs.

use std::path::PathBuf;

use clap::Args;
use tson_drivers::rig::{poses, RigConfig};
use tson_engine::capture::init::{init, read_directions, InitOptions};
use tson_engine::capture::{Sample, MANIFEST};

use crate::error::{CliError, CliResult};

/// Write DIR/captures.json for the photographs a table names: each file's light and view
/// directions from --directions (or the rig's stage angles from --poses through --rig's
/// kinematics), its size, bit depth, black and white levels and exposure time from the file (EXIF
/// or RAW metadata). Rows with the same light and view become one capture's exposure bracket.
#[derive(Args, Debug)]
pub struct InitArgs {
    /// The folder of photographs; the tables' file names are relative to it.
    pub dir: PathBuf,
    /// CSV: file,theta_i,phi_i,theta_r,phi_r and optionally exposure (degrees: the light's θ, φ,
    /// then the view's; a relative exposure, else the files' exposure times).
    #[arg(long, value_name = "FILE.csv", conflicts_with_all = ["rig", "poses"], required_unless_present = "poses")]
    pub directions: Option<PathBuf>,
    /// The rig whose kinematics turn --poses into directions (as `tson acquire` uses it).
    #[arg(long, value_name = "RIG.toml", requires = "poses")]
    pub rig: Option<PathBuf>,
    /// CSV: file, one column per axis of --rig (its readings, degrees) and optionally exposure.
    #[arg(long, value_name = "POSES.csv", requires = "rig")]
    pub poses: Option<PathBuf>,
    /// The sample's extent along its +x axis (image right), mm.
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub width_mm: f64,
    /// The sample's extent along its +y axis (image up), mm.
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub height_mm: f64,
    /// The sample's name (default: the folder's).
    #[arg(long)]
    pub name: Option<String>,
    /// The photographs are raw oblique views of a distant camera, to be rectified by `tson fit`
    /// ("rectified": false; add each one's corners to the manifest where the view alone does not
    /// place the sample).
    #[arg(long)]
    pub unrectified: bool,
    /// Replace an existing DIR/captures.json.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: InitArgs, _verbose: bool) -> CliResult {
    let manifest_path = args.dir.join(MANIFEST);
    if !args.dir.is_dir() {
        return Err(CliError::input(format!("{}: not a folder", args.dir.display())));
    }
    if manifest_path.exists() && !args.force {
        return Err(CliError::input(format!("{} exists; --force replaces it", manifest_path.display())));
    }
    let rows = match (&args.directions, &args.rig, &args.poses) {
        (Some(table), _, _) => read_directions(table)?,
        (None, Some(rig), Some(table)) => poses::capture_rows(&RigConfig::read(rig)?, table)?,
        _ => return Err(CliError::input("--directions, or --rig with --poses, says where each photograph was taken")),
    };
    let name = match &args.name {
        Some(n) => n.clone(),
        None => std::fs::canonicalize(&args.dir)
            .ok()
            .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "sample".into()),
    };
    let sample = Sample {
        name,
        width_mm: args.width_mm,
        height_mm: args.height_mm,
        camera_distance_mm: None,
        light_distance_mm: None,
    };
    let (manifest, facts) = init(&args.dir, &rows, &InitOptions { sample, unrectified: args.unrectified })?;
    manifest.write(&args.dir)?;
    println!("{:<24} {:>11} {:<24} {:>12} {:>10} {:>10}", "file", "size", "format", "exposure", "black", "white");
    let exposure_of =
        |file: &str| manifest.images.iter().flat_map(|im| im.frames()).find(|(f, _)| *f == file).map(|(_, e)| e);
    for f in &facts {
        let exposure = if manifest.images.iter().any(|im| im.exposure.is_some()) {
            exposure_of(&f.file).map_or("-".into(), |e| format!("{e:.6}"))
        } else {
            "-".into()
        };
        let black = f.black_level.map_or("-".into(), |b| {
            if b[0] == b[1] && b[1] == b[2] {
                format!("{}", b[0])
            } else {
                format!("{}/{}/{}", b[0], b[1], b[2])
            }
        });
        let white = f.white_level.map_or("-".into(), |w| format!("{w}"));
        println!(
            "{:<24} {:>11} {:<24} {:>12} {:>10} {:>10}",
            f.file,
            format!("{}×{}", f.width, f.height),
            f.format,
            exposure,
            black,
            white
        );
    }
    let brackets = manifest.images.iter().filter(|im| !im.bracket.is_empty()).count();
    let exposures = if manifest.images.iter().any(|im| im.exposure.is_some()) {
        if rows.iter().any(|r| r.exposure.is_some()) {
            "exposures from the table"
        } else {
            "exposures from the files' exposure times"
        }
    } else {
        "no exposures given: every capture at the same exposure"
    };
    println!(
        "wrote {}: {} captures ({} exposure brackets) of {} files; {exposures}",
        manifest_path.display(),
        manifest.images.len(),
        brackets,
        facts.len()
    );
    Ok(())
}
