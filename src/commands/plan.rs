//! `tson plan`: measurement plans — the paper's Table 2 sampling and its 69 captures, or an
//! equal-area sampling of the hemisphere with N faces — as a table or a plan file (`--json`) that
//! `tson simulate --views FILE` reads.

use std::path::PathBuf;

use clap::Args;
use tson_engine::plan::{EqualArea, Plan, PAPER_INCIDENT};

use super::parse_direction;
use crate::error::{CliError, CliResult};

/// Print a measurement plan: the hemisphere directions, the incident directions, the views left
/// by reciprocity and isotropy, and the captures (light, view), in degrees.
#[derive(Args, Debug)]
pub struct PlanArgs {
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
pub fn run(args: PlanArgs, _verbose: bool) -> CliResult {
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
