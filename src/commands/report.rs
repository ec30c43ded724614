//! `tson report`: a static HTML page (no network: every figure is a file beside it) with the
//! paper's figures for each input — a fit (`tson fit`'s MAPS folder, with its capture set), a
//! capture set (fitted here), or a points file — and report.json with the data behind them.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::Args;
use serde_json::json;
use tson_engine::analysis::in_plane::{self, CaptureValue, InPlaneCurve};
use tson_engine::analysis::texture;
use tson_engine::capture::CaptureSet;
use tson_engine::fit::{self, Data, Design, FitConfig, FitModel, Form, ModelChoice, Refine};
use tson_engine::geometry::Angles;
use tson_engine::maps::fit::fit_capture_set;
use tson_engine::model::{self, EvalOptions, Model};
use tson_engine::plan::TABLE2;

use tson_engine::files::StagedDir;
use crate::backend::{self, BackendArg};
use crate::error::{CliError, CliResult};
use crate::figures::hemisphere::{HemisphereFigure, HemispherePanel};
use crate::figures::in_plane::InPlaneFigure;
use crate::figures::{self};
use tson_engine::points::Points;

/// Write REPORT/index.html with the paper's figures (Fig. 3 in-plane plots, Figs. 4–5 hemisphere
/// density graphs, Figs. 7/9 histograms, the PCA and spectra) for each input: a MAPS folder of
/// `tson fit`, a capture-set folder, or a points CSV (theta_i,phi_i,theta_r,phi_r,value).
#[derive(Args, Debug)]
pub struct ReportArgs {
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    #[arg(long)]
    pub out: PathBuf,
    /// Where capture sets given directly are fitted.
    #[arg(long, value_enum, default_value = "gpu")]
    pub backend: BackendArg,
    #[arg(long, default_value_t = 64)]
    pub window: usize,
    #[arg(long, default_value_t = 32)]
    pub subsample: usize,
}

/// One input's part of the report.
struct Section {
    name: String,
    kind: &'static str,
    sigma: f64,
    k: f64,
    facts: Vec<(String, String)>,
    values: Vec<CaptureValue>,
    curves: Vec<InPlaneCurve>,
    /// (caption, png, svg or "").
    figures: Vec<(String, String, String)>,
    texture: Option<serde_json::Value>,
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The Table 2 index of a view (1-based), "n" for the normal view, else `#` and the capture's own
/// number.
fn label(v: &CaptureValue) -> String {
    TABLE2.iter().position(|&(t, p)| (t - v.view.theta).abs() < 0.05 && (p - v.view.phi).abs() < 0.05).map_or_else(
        || if v.view.theta == 0.0 { "n".to_string() } else { format!("#{}", v.index) },
        |i| (i + 1).to_string(),
    )
}

/// The normalized values of a points file: each row divided by the θr = 0 row of its light.
fn points_values(path: &Path) -> CliResult<Vec<CaptureValue>> {
    let points = Points::read(path, Form::Scaled)?;
    let angles = |t: f64, p: f64| Angles { theta: t, phi: p };
    let mut out = Vec::new();
    for (i, d) in points.degrees.iter().enumerate() {
        let normal =
            points.degrees.iter().position(|e| e[2] == 0.0 && e[0] == d[0] && (e[1] - d[1]).rem_euclid(360.0) == 0.0);
        let Some(r) = normal else {
            return Err(CliError::input(format!(
                "{}: line {}: no row with theta_r = 0 under the light ({}°, {}°) to normalize by",
                path.display(),
                i + 2,
                d[0],
                d[1]
            )));
        };
        if points.weight(i) > 0.0 && points.values[r] > 0.0 {
            out.push(CaptureValue {
                index: i,
                light: angles(d[0], d[1]),
                view: angles(d[2], d[3]),
                value: points.values[i] / points.values[r],
                texels: 1,
            });
        }
    }
    Ok(out)
}

/// The normalized form fitted to normalized values (the paper's own fit; CPU, f64).
fn fit_normalized(values: &[CaptureValue]) -> CliResult<(f64, f64)> {
    let pairs: Vec<_> = values.iter().map(|v| (v.light.direction(), v.view.direction())).collect();
    let design = Design::new(&pairs, Form::Normalized, false);
    let y: Vec<f64> = values.iter().map(|v| v.value).collect();
    let config = FitConfig {
        form: Form::Normalized,
        model: ModelChoice::Fixed(FitModel::Tson),
        refine: Refine::AllStarts,
        ..Default::default()
    };
    let r = fit::fit(&design, Data { values: &y, weights: None }, &config);
    if r.status == fit::Status::InvalidInput {
        return Err(CliError::input(format!("{} normalized values are too few to fit σ and k", values.len())));
    }
    Ok((r.sigma, r.k))
}

fn section(input: &Path, index: usize, args: &ReportArgs, dir: &Path, verbose: bool) -> CliResult<Section> {
    let name = input.file_name().map_or_else(|| input.display().to_string(), |n| n.to_string_lossy().to_string());
    let stem = format!("{index}-");
    let mut figures = Vec::new();
    let mut facts = Vec::new();
    let (kind, sigma, k, set): (&str, f64, f64, Option<CaptureSet>) = if input.join("summary.json").is_file() {
        let path = input.join("summary.json");
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(&path).map_err(|e| CliError::input(format!("{}: {e}", path.display())))?,
        )
        .map_err(|e| CliError::input(format!("{}: {e}", path.display())))?;
        let stats = &summary["stats"];
        let (sigma, k) = (stats["median_sigma"].as_f64().unwrap_or(0.0), stats["median_k"].as_f64().unwrap_or(0.0));
        facts.push(("texels".into(), format!("{} × {}", summary["width"], summary["height"])));
        facts.push(("fitted on".into(), summary["backend"].as_str().unwrap_or("?").to_string()));
        facts.push(("status".into(), stats["status"].to_string()));
        for p in summary["previews"].as_array().into_iter().flatten() {
            let (Some(layer), Some(file)) = (p["layer"].as_str(), p["file"].as_str()) else { continue };
            let target = format!("{stem}{file}");
            std::fs::copy(input.join(file), dir.join(&target))
                .map_err(|e| CliError::Failure(format!("{}: {e}", input.join(file).display())))?;
            figures.push((format!("map `{layer}` ({} to {}, viridis)", p["min"], p["max"]), target, String::new()));
        }
        let captures = summary["captures"].as_str().map(PathBuf::from);
        let set = captures.filter(|c| c.join("captures.json").is_file()).map(|c| CaptureSet::open(&c)).transpose()?;
        if set.is_none() {
            facts.push((
                "capture set".into(),
                format!("{} (not found: no measured data in this section)", summary["captures"]),
            ));
        }
        ("maps", sigma, k, set)
    } else if input.join("captures.json").is_file() {
        let set = CaptureSet::open(input)?;
        let opened = backend::open(args.backend, verbose)?;
        let bands = tson_engine::observations::Bands::load(&set, 512 << 20, &|_| {})?;
        let config =
            FitConfig { solver: opened.backend().default_solver(), refine: Refine::BestStart, ..Default::default() };
        let stats = tson_engine::maps::summary::MapStats::of(&fit_capture_set(
            &set,
            &bands,
            opened.backend(),
            &config,
            false,
            &|_| {},
        )?);
        facts.push(("texels".into(), format!("{} × {}", bands.width, bands.height)));
        facts.push(("fitted on".into(), opened.describe()));
        ("captures", stats.median_sigma, stats.median_k, Some(set))
    } else if input.is_file() {
        let values = points_values(input)?;
        let (sigma, k) = fit_normalized(&values)?;
        facts.push(("points".into(), values.len().to_string()));
        return finish(
            Section {
                name,
                kind: "points",
                sigma,
                k,
                facts,
                curves: in_plane::in_plane(&values),
                values,
                figures,
                texture: None,
            },
            dir,
            &stem,
        );
    } else {
        return Err(CliError::input(format!(
            "{}: neither a MAPS folder (summary.json), a capture set (captures.json) nor a points file",
            input.display()
        )));
    };
    let mut texture_json = None;
    let values = match &set {
        Some(set) => {
            facts.push((
                "capture set".into(),
                format!("{} ({} captures)", set.dir.display(), set.manifest.images.len()),
            ));
            let report = texture::analyze(set, args.window, args.subsample)?;
            figures.extend(super::texture::draw_figures(&report, dir, &name, &stem)?);
            texture_json = Some(json!({
                "window": report.window, "subsample": report.subsample,
                "sets": report.sets.iter().map(|s| json!({"kind": s.kind, "shared": s.shared, "images": s.images, "shares": s.pca.shares})).collect::<Vec<_>>(),
                "correlation_length_px": report.spectrum.correlation_length_px,
                "dominant_period_px": report.spectrum.dominant_period_px,
                "element_size_mm": report.element_size_mm,
            }));
            in_plane::normalized_medians(set, 1 << 16)?
        }
        None => Vec::new(),
    };
    let mut s = Section {
        name,
        kind,
        sigma,
        k,
        facts,
        curves: in_plane::in_plane(&values),
        values,
        figures: Vec::new(),
        texture: texture_json,
    };
    s = finish(s, dir, &stem)?;
    s.figures.extend(figures);
    Ok(s)
}

/// Draws the in-plane and hemisphere figures of a section.
fn finish(mut s: Section, dir: &Path, stem: &str) -> CliResult<Section> {
    if !s.curves.is_empty() {
        let fig = InPlaneFigure {
            title: format!("{}: normalized BRDF in the plane of incidence", s.name),
            curves: s.curves.clone(),
            sigma: s.sigma,
            k: s.k,
        };
        let [png, svg] = figures::save(&fig, dir, &format!("{stem}in-plane"))?;
        s.figures.insert(
            0,
            (
                "Normalized BRDF in the plane of incidence (Fig. 3 style): measured medians, fitted TSON, Lambertian"
                    .into(),
                png,
                svg,
            ),
        );
    }
    let mut lights: Vec<Angles> = Vec::new();
    for v in &s.values {
        if !lights.iter().any(|l| l.same_direction(&v.light)) {
            lights.push(v.light);
        }
    }
    lights.sort_by(|a, b| a.theta.total_cmp(&b.theta));
    let panels: Vec<HemispherePanel> = lights
        .iter()
        .map(|&light| {
            let measured = s
                .values
                .iter()
                .filter(|v| v.light.same_direction(&light))
                .map(|v| (v.view, v.value, label(v)))
                .collect::<Vec<_>>();
            let (sigma, k) = (s.sigma, s.k);
            let l = light.direction();
            let model = Box::new(move |w: glam::DVec3| {
                model::value(Model::Tson, EvalOptions { normalized: true, ..Default::default() }, l, w, sigma, k)
            });
            HemispherePanel { light, measured, model }
        })
        .filter(|p| p.measured.len() >= 3)
        .collect();
    if !panels.is_empty() {
        let fig = HemisphereFigure {
            title: format!("{}: normalized BRDF on the equal-area hemisphere", s.name),
            panels,
            cells: 72,
        };
        let [png, svg] = figures::save(&fig, dir, &format!("{stem}hemisphere"))?;
        s.figures.insert(s.figures.len().min(1), ("Equal-area hemisphere density graphs (Figs. 4–5 style): data (faces of the nearest measured view, Table 2 indices) and the fitted model".into(), png, svg));
    }
    Ok(s)
}

fn html(sections: &[Section]) -> String {
    let mut h = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>tson report</title>\n<style>\n\
         body { font-family: sans-serif; margin: 2em; max-width: 1400px; }\nfigure { margin: 1.5em 0; }\n\
         img { max-width: 100%; border: 1px solid #ccc; }\ntable { border-collapse: collapse; }\n\
         td, th { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: left; }\n</style>\n</head>\n<body>\n<h1>tson report</h1>\n",
    );
    for s in sections {
        let _ = write!(h, "<section>\n<h2>{} <small>({})</small></h2>\n<table>\n", escape(&s.name), s.kind);
        let _ = writeln!(
            h,
            "<tr><th>σ (median)</th><td>{:.4} rad</td></tr>\n<tr><th>k (median)</th><td>{:.4}</td></tr>",
            s.sigma, s.k
        );
        for (key, value) in &s.facts {
            let _ = writeln!(h, "<tr><th>{}</th><td>{}</td></tr>", escape(key), escape(value));
        }
        h.push_str("</table>\n");
        for (caption, png, svg) in &s.figures {
            let link = if svg.is_empty() { String::new() } else { format!(" (<a href=\"{}\">SVG</a>)", escape(svg)) };
            let _ = write!(
                h,
                "<figure>\n<img src=\"{}\" alt=\"{}\">\n<figcaption>{}{link}</figcaption>\n</figure>\n",
                escape(png),
                escape(caption),
                escape(caption)
            );
        }
        h.push_str("</section>\n");
    }
    h.push_str("</body>\n</html>\n");
    h
}

pub fn run(args: ReportArgs, verbose: bool) -> CliResult {
    let staged = StagedDir::new(&args.out)?;
    let mut sections = Vec::new();
    for (i, input) in args.inputs.iter().enumerate() {
        sections.push(section(input, i, &args, staged.path(), verbose)?);
    }
    let data = json!({
        "format": "tson-report/1",
        "inputs": sections.iter().map(|s| json!({
            "name": s.name, "kind": s.kind, "sigma": s.sigma, "k": s.k,
            "capture_values": s.values, "in_plane": s.curves, "texture": s.texture,
            "figures": s.figures.iter().map(|(c, p, v)| json!({"caption": c, "png": p, "svg": v})).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    });
    for (file, text) in
        [("index.html", html(&sections)), ("report.json", serde_json::to_string_pretty(&data).expect("json") + "\n")]
    {
        let path = staged.path().join(file);
        std::fs::write(&path, text).map_err(|e| CliError::Failure(format!("{}: {e}", path.display())))?;
    }
    staged.commit()?;
    let n: usize = sections.iter().map(|s| s.figures.len()).sum();
    println!(
        "wrote {}/index.html: {} input(s), {n} figures; the data behind them in report.json",
        args.out.display(),
        sections.len()
    );
    Ok(())
}
