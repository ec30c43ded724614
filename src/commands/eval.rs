//! `tson eval`: the model at the (light, view) pairs of a CSV file.

use std::path::PathBuf;

use clap::Args;
use tson_engine::backend::OpenBackend;
use tson_engine::eval::EvalRow;
use tson_engine::grid::{check_parameters, BRDF_AT_GRAZING, NORMALIZED_AT_GRAZING};
use tson_engine::Error;

use super::{format_value, ModelArgs};
use crate::backend::{self, BackendArg};
use crate::error::{CliError, CliResult};
use tson_engine::table::{line, CsvTable, DIRECTION_COLUMNS};

/// Evaluate a model at the directions of a CSV file.
///
/// INPUT has a header with theta_i,phi_i,theta_r,phi_r (degrees) and may have sigma and k columns,
/// which override --sigma and --k row by row. Writes the rows to standard output with a `value`
/// column appended.
#[derive(Args, Debug)]
pub struct EvalArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Where the model is evaluated.
    #[arg(long, value_enum, default_value = "gpu")]
    pub backend: BackendArg,
    /// CSV file, or `-` for standard input.
    pub input: PathBuf,
}

struct Table {
    csv: CsvTable,
    rows: Vec<EvalRow>,
}

fn read_table(args: &EvalArgs) -> CliResult<Table> {
    let csv = CsvTable::read(&args.input, &DIRECTION_COLUMNS.join(","))?;
    let direction_index = csv.direction_columns()?;
    let (sigma_col, k_col) = (csv.column("sigma"), csv.column("k"));
    let model = args.model.model();

    // Flags first: a bad flag is reported as the flag, not as row 1.
    let flag = |v: Option<f64>, flag: &str, needed: bool, col: Option<usize>| -> CliResult<f64> {
        match v {
            Some(v) => Ok(v),
            None if needed && col.is_none() => Err(CliError::input(format!(
                "{flag} is required for --model {} (or give a `{}` column)",
                model.name(),
                &flag[2..]
            ))),
            None => Ok(f64::NAN),
        }
    };
    let sigma_flag = flag(args.model.sigma, "--sigma", model.uses_sigma(), sigma_col)?;
    let k_flag = flag(args.model.k, "--k", model.uses_k(), k_col)?;
    if args.model.sigma.is_some() {
        check_parameters(model, sigma_flag, 0.0).map_err(|_| {
            CliError::input(format!("--sigma: must be a finite number > 0 (radians), got {sigma_flag}"))
        })?;
    }
    if let (Some(k), true) = (args.model.k, model.uses_k()) {
        if !(0.0..=1.0).contains(&k) {
            return Err(CliError::input(format!("--k: must lie in [0, 1], got {k}")));
        }
    }

    let opts = args.model.options();
    let mut rows = Vec::with_capacity(csv.records.len());
    for record in &csv.records {
        let deg = csv.directions(record, &direction_index)?;
        if deg[0] >= 90.0 && (opts.brdf || opts.normalized) {
            let why = if opts.normalized { NORMALIZED_AT_GRAZING } else { BRDF_AT_GRAZING };
            return Err(CliError::input(format!("{}: {why}", csv.at(record, "theta_i"))));
        }
        let sigma = match sigma_col {
            Some(i) if model.uses_sigma() => csv.number(record, i, "sigma")?,
            _ => sigma_flag,
        };
        let k = match k_col {
            Some(i) if model.uses_k() => csv.number(record, i, "k")?,
            _ => k_flag,
        };
        check_parameters(model, sigma, k).map_err(|e| match e {
            Error::Invalid { what, message } => CliError::input(format!("{}: {message}", csv.at(record, &what))),
            other => other.into(),
        })?;
        let [theta_i, phi_i, theta_r, phi_r] = deg.map(f64::to_radians);
        rows.push(EvalRow { theta_i, phi_i, theta_r, phi_r, sigma, k });
    }
    Ok(Table { csv, rows })
}

pub fn run(args: EvalArgs, verbose: bool) -> CliResult {
    let table = read_table(&args)?;
    let opened = backend::open(args.backend, verbose)?;
    let started = std::time::Instant::now();
    let values = opened.backend().evaluate(args.model.model(), args.model.options(), &table.rows)?;
    if verbose {
        eprintln!(
            "tson: {} evaluations in {:.3} s on {}",
            values.len(),
            started.elapsed().as_secs_f64(),
            opened.describe()
        );
    }
    // A value that is not finite can only come from normalizing by an underflowed L(θr = 0).
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        let line = line(&table.csv.records[i]);
        return Err(CliError::input(format!(
            "{}: line {line}: the normalizing value L(θr = 0) is 0 (a specular lobe too narrow to reach \
             the normal view), so --normalized is undefined there",
            args.input.display()
        )));
    }

    // Everything is computed and checked before the first byte goes to standard output.
    let mut out = csv::Writer::from_writer(std::io::stdout().lock());
    let write_err = |e: csv::Error| CliError::Failure(format!("standard output: {e}"));
    let mut header = table.csv.headers.clone();
    header.push_field("value");
    out.write_record(&header).map_err(write_err)?;
    let f32_values = matches!(opened, OpenBackend::Gpu(_));
    for (record, value) in table.csv.records.iter().zip(&values) {
        let mut r = record.clone();
        r.push_field(&format_value(*value, f32_values));
        out.write_record(&r).map_err(write_err)?;
    }
    out.flush().map_err(|e| CliError::Failure(format!("standard output: {e}")))?;
    Ok(())
}
