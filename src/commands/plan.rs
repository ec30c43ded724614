//! `tson plan`: measurement plans — the paper's Table 2 sampling and its 69 captures, or an
//! equal-area sampling of the hemisphere with N faces — as a table or a plan file (`--json`) that
//! `tson simulate --views FILE` reads; `tson plan next`: the captures a capture set needs next,
//! from its fit's own uncertainty (`tson_engine::planning`).

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};
use tson_engine::capture::CaptureSet;
use tson_engine::plan::{EqualArea, Plan, PAPER_INCIDENT};
use tson_engine::planning::{self, candidates, Criterion, NextOptions};

use super::parse_direction;
use crate::backend::{self, BackendArg};
use crate::error::{CliError, CliResult};

/// Print a measurement plan: the hemisphere directions, the incident directions, the views left
/// by reciprocity and isotropy, and the captures (light, view), in degrees.
#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct PlanArgs {
    #[command(subcommand)]
    pub what: Option<PlanWhat>,
    /// The paper's plan: Table 2 (indices 1–40, minus signs restored), θi = 17.5°, 37.4°, 79.2°
    /// at φi = 180°, 22 reduced views, 69 captures.
    #[arg(long, conflicts_with = "faces")]
    pub paper: bool,
    /// An equal-area sampling of the hemisphere with N faces, at the paper's incident directions
    /// unless `--incident` says otherwise.
    #[arg(long)]
    pub faces: Option<usize>,
    /// Incident directions THETA,PHI in degrees (repeatable; with --faces).
    #[arg(long, value_name = "THETA,PHI", requires = "faces")]
    pub incident: Vec<String>,
    /// Print the plan file (JSON) instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also write the plan file here (written to a temporary name and renamed).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
pub enum PlanWhat {
    /// Choose the next captures of a capture set: the candidates the rig can reach that most
    /// increase the information about the parameters of its fitted texels (greedy, over
    /// representative texels weighted by area), each checked against the camera's saturation.
    Next(NextArgs),
}

/// `--criterion`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CriterionArg {
    /// D-optimal: the increase of log det of each texel's Fisher information (σ, k and the albedo).
    D,
    /// The relative decrease of the area-mean variances of σ and of k (the RMS errors of the maps).
    A,
}

impl From<CriterionArg> for Criterion {
    fn from(c: CriterionArg) -> Criterion {
        match c {
            CriterionArg::D => Criterion::D,
            CriterionArg::A => Criterion::A,
        }
    }
}

#[derive(Args, Debug)]
pub struct NextArgs {
    /// Capture-set folder (captures.json and its images); only read.
    pub dir: PathBuf,
    /// Its current fit (a `tson fit` folder); fitted now, in memory, where left out.
    #[arg(long)]
    pub maps: Option<PathBuf>,
    /// Candidates: the captures of this plan file (`tson plan --json`).
    #[arg(long, value_name = "PLAN.json", conflicts_with = "faces")]
    pub candidates: Option<PathBuf>,
    /// Candidates: every pair of a light and a view direction of an equal-area sampling of N
    /// faces (the default, 60 faces, where neither this nor --candidates is given).
    #[arg(long, value_name = "N")]
    pub faces: Option<usize>,
    /// Keep only the candidates this rig's kinematics reach (rig.toml).
    #[arg(long, value_name = "rig.toml")]
    pub rig: Option<PathBuf>,
    /// Captures to choose.
    #[arg(long, default_value_t = 1)]
    pub count: usize,
    /// Clusters of fitted texels to plan for.
    #[arg(long, default_value_t = planning::DEFAULT_REPRESENTATIVES)]
    pub representatives: usize,
    /// The exposure captures are planned at (the set's units; default: its last image's).
    #[arg(long, allow_negative_numbers = true)]
    pub exposure: Option<f64>,
    /// The shortest exposure a pick that would saturate may be given (default 1/64 of the planned
    /// one; the planned one: never shortened, such a pick counts its saturated texels for nothing).
    #[arg(long, allow_negative_numbers = true)]
    pub min_exposure: Option<f64>,
    /// What each pick maximizes: `a`, the decrease of the mean variance of σ and k; `d`, the
    /// increase of the log-determinant of the information (D-optimal).
    #[arg(long, value_enum, default_value = "a")]
    pub criterion: CriterionArg,
    /// Backend of the fit where --maps is left out.
    #[arg(long, value_enum, default_value = "gpu")]
    pub backend: BackendArg,
    /// Print the picks and what they were chosen from as JSON.
    #[arg(long)]
    pub json: bool,
    /// Also write the picks as a plan file here (for `tson acquire --plan`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Equal-area faces of the default candidates.
const DEFAULT_FACES: usize = 60;

fn next(args: NextArgs, verbose: bool) -> CliResult {
    let set = CaptureSet::open(&args.dir)?;
    let options = NextOptions {
        count: args.count,
        representatives: args.representatives,
        exposure: args.exposure,
        min_exposure: args.min_exposure,
        criterion: args.criterion.into(),
    };
    options.check()?;
    let mut candidates = match (&args.candidates, args.faces) {
        (Some(path), _) => candidates::of_plan(&Plan::read(path)?),
        (None, faces) => candidates::face_pairs(faces.unwrap_or(DEFAULT_FACES))?,
    };
    if let Some(rig) = &args.rig {
        candidates = tson_drivers::reach::reachable_by_rig_file(rig, &candidates, set.near_field().is_far())?;
    }
    let maps = match &args.maps {
        Some(dir) => planning::read_fit(&set, dir)?,
        None => {
            let opened = backend::open(args.backend, verbose)?;
            planning::fit_set(&set, opened.backend())?
        }
    };
    let next = planning::next(&set, &maps, &candidates, &options)?;
    if let Some(out) = &args.out {
        next.plan().write(out)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&next).expect("the picks serialize"));
        return Ok(());
    }
    println!(
        "# {} captures in {}, {} texels fitted, {} representatives; {} candidates ({} repeats of a capture taken)",
        next.captures_in_set,
        args.dir.display(),
        next.texels_fitted,
        next.representatives.len(),
        next.candidates,
        next.repeats_left_out
    );
    println!(
        "{:>4} {:>8} {:>8} {:>8} {:>8} {:>10} {:>9} {:>10}",
        "pick", "θi (°)", "φi (°)", "θr (°)", "φr (°)", "exposure", "gain", "saturated"
    );
    for (i, p) in next.picks.iter().enumerate() {
        println!(
            "{:>4} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>10.4} {:>9.4} {:>9.1}%",
            i + 1,
            p.capture.light.theta,
            p.capture.light.phi,
            p.capture.view.theta,
            p.capture.view.phi,
            p.exposure.unwrap_or(f64::NAN),
            p.gain,
            100.0 * p.saturated_share
        );
    }
    if next.picks.len() < args.count {
        println!("# only {} of {} candidates gain anything", next.picks.len(), args.count);
    }
    Ok(())
}

pub fn run(args: PlanArgs, verbose: bool) -> CliResult {
    if let Some(PlanWhat::Next(next_args)) = args.what {
        return next(next_args, verbose);
    }
    let (plan, sampling) = match args.faces {
        Some(n) => {
            let incident = if args.incident.is_empty() {
                PAPER_INCIDENT.to_vec()
            } else {
                args.incident.iter().map(|s| parse_direction("--incident", s)).collect::<CliResult<Vec<_>>>()?
            };
            let ea = EqualArea::new(n)?;
            let (lo, hi) = ea.aspect_range();
            let about = format!(
                "equal-area sampling, {n} faces in {} rings: every face 2π/{n} sr (largest deviation {:.1e}, rounding); \
                 face height/width {lo:.2}–{hi:.2}",
                ea.rings.len(),
                ea.area_deviation()
            );
            (Plan::equal_area(n, &incident)?, about)
        }
        None if args.paper => (Plan::paper(), "the paper's Table 2 (40 equal-area faces)".to_string()),
        None => return Err(CliError::input("give --paper or --faces N")),
    };
    if let Some(out) = &args.out {
        plan.write(out)?;
    }
    if args.json {
        print!("{}", plan.to_json());
        return Ok(());
    }
    println!("# {sampling}");
    println!("# hemisphere: {} directions", plan.hemisphere.len());
    println!("{:>5} {:>8} {:>9}", "index", "θ (°)", "φ (°)");
    for f in &plan.hemisphere {
        println!("{:>5} {:>8.2} {:>9.2}", f.index, f.theta, f.phi);
    }
    let list = |v: &[tson_engine::geometry::Angles]| {
        v.iter().map(|a| format!("({}, {})", a.theta, a.phi)).collect::<Vec<_>>().join(" ")
    };
    println!("# incident: {}", list(&plan.incident));
    println!("# reduced by reciprocity and isotropy: {} views per incidence", plan.reduced.len());
    println!("#   {}", list(&plan.reduced));
    println!("# captures: {} (the reduced views and the normal view at each incidence)", plan.captures.len());
    Ok(())
}
