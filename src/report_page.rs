//! The report page: for each input the engine's report section (`analysis::report`), its figures
//! drawn here (the in-plane plot, hemisphere graphs, the maps' previews, the texture figures), and
//! `index.html` (no network: every figure is a file beside it) with `report.json`, written as one
//! folder whole or not at all. `tson report` and `tson demo` write it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use tson_engine::analysis::in_plane::CaptureValue;
use tson_engine::analysis::report::{self, FigureRef, ReportFile, ReportOptions, Section};
use tson_engine::files::{OutputFolder, StagedDir};
use tson_engine::geometry::Angles;
use tson_engine::maps::layers;
use tson_engine::model::{self, EvalOptions, Model};
use tson_engine::plan::TABLE2;

use crate::error::{CliError, CliResult};
use crate::figures::hemisphere::{HemisphereFigure, HemispherePanel};
use crate::figures::in_plane::InPlaneFigure;
use crate::figures::layer_map::LayerMapFigure;
use crate::figures::{self};
use crate::format::significant;

/// What a written report holds.
pub struct Written {
    pub sections: usize,
    pub figures: usize,
}

/// Writes the report of `inputs` as the folder `out.target` (never over an input, nor over a
/// folder tson did not write without `out.force`); warnings (a maps folder whose capture set is
/// gone) go to standard error.
pub fn write(inputs: &[PathBuf], out: OutputFolder<'_>, options: &ReportOptions<'_>) -> CliResult<Written> {
    let paths: Vec<&Path> = inputs.iter().map(PathBuf::as_path).chain(out.inputs.iter().copied()).collect();
    let staged = StagedDir::new(OutputFolder { kind: "report", inputs: &paths, ..out })?;
    let mut sections = Vec::new();
    for (i, input) in inputs.iter().enumerate() {
        let section = report::section(input, options, out.target)?;
        for warning in &section.warnings {
            eprintln!("tson: warning: {warning}");
        }
        let figures = draw(&section, staged.path(), &format!("{i}-"))?;
        sections.push((section, figures));
    }
    for (file, text) in [("index.html", html(&sections)), ("report.json", ReportFile::of(&sections).to_json())] {
        let path = staged.path().join(file);
        std::fs::write(&path, text).map_err(|e| CliError::Failure(format!("{}: {e}", path.display())))?;
    }
    staged.commit()?;
    Ok(Written { sections: sections.len(), figures: sections.iter().map(|(_, f)| f.len()).sum() })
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

/// Draws a section's figures into `dir`, their files named after `stem`: the in-plane plot and the
/// hemisphere graphs, then the maps' previews (copied), then the texture figures.
fn draw(s: &Section, dir: &Path, stem: &str) -> CliResult<Vec<FigureRef>> {
    let mut out = Vec::new();
    let mut push =
        |kind: &'static str, caption: String, [png, svg]: [String; 2]| out.push(FigureRef { kind, caption, png, svg });
    if !s.curves.is_empty() {
        let fig = InPlaneFigure {
            title: format!("{}: normalized BRDF in the plane of incidence", s.name),
            curves: s.curves.clone(),
            sigma: s.sigma,
            k: s.k,
        };
        push(
            "plot",
            "Normalized BRDF in the plane of incidence (Fig. 3 style): measured medians, fitted TSON, Lambertian"
                .into(),
            figures::save(&fig, dir, &format!("{stem}in-plane"))?,
        );
    }
    if let Some(fig) = hemisphere_figure(s) {
        push(
            "plot",
            "Equal-area hemisphere density graphs (Figs. 4–5 style): data (faces of the nearest measured view, Table 2 \
             indices) and the fitted model"
                .into(),
            figures::save(&fig, dir, &format!("{stem}hemisphere"))?,
        );
    }
    for (p, file) in &s.previews {
        let info = layers::describe(&p.layer);
        let caption = match info.codes() {
            Some(_) => format!("map `{}`: {}, a colour per code", p.layer, info.title()),
            None => format!(
                "map `{}`: {}, viridis from {} to {} (the 1st to 99th percentile)",
                p.layer,
                info.title(),
                significant(p.min as f64, 3),
                significant(p.max as f64, 3)
            ),
        };
        // Drawn again from maps.exr, larger and with a labelled scale; the preview itself where
        // the maps do not have the layer.
        let values = s.maps.as_ref().and_then(|m| m.get(&p.layer).map(|v| (m.width, m.height, v)));
        let target = match values {
            Some((width, height, values)) => {
                let fig = LayerMapFigure { info, width, height, values, min: p.min as f64, max: p.max as f64 };
                figures::save_png(&fig, dir, &format!("{stem}map-{}", p.layer))?
            }
            None => {
                let target = format!("{stem}{}", p.file);
                std::fs::copy(file, dir.join(&target))
                    .map_err(|e| CliError::Failure(format!("{}: {e}", file.display())))?;
                target
            }
        };
        push("map", caption, [target, String::new()]);
    }
    if let Some(texture) = &s.texture {
        for (caption, png, svg) in crate::figures::texture::draw_figures(texture, dir, &s.name, stem)? {
            push("plot", caption, [png, svg]);
        }
    }
    Ok(out)
}

/// The hemisphere graphs of a section: one panel per light with at least three measured views.
fn hemisphere_figure(s: &Section) -> Option<HemisphereFigure> {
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
    (!panels.is_empty()).then(|| HemisphereFigure {
        title: format!("{}: normalized BRDF on the equal-area hemisphere", s.name),
        panels,
        cells: 72,
    })
}

fn html(sections: &[(Section, Vec<FigureRef>)]) -> String {
    let mut h = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>tson report</title>\n<style>\n\
         body { font-family: sans-serif; margin: 2em; max-width: 1400px; }\nfigure { margin: 1.5em 0; }\n\
         img { max-width: 100%; border: 1px solid #ccc; }\n.maps { display: flex; flex-wrap: wrap; gap: 0 1.5em; }\n\
         .maps figure { width: 362px; margin: 0.8em 0; }\n\ntable { border-collapse: collapse; }\n\
         td, th { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: left; }\n</style>\n</head>\n<body>\n<h1>tson report</h1>\n",
    );
    for (s, figures) in sections {
        let _ = write!(h, "<section>\n<h2>{} <small>({})</small></h2>\n<table>\n", escape(&s.name), s.kind.name());
        let _ = writeln!(
            h,
            "<tr><th>σ (median)</th><td>{:.4} rad</td></tr>\n<tr><th>k (median)</th><td>{:.4}</td></tr>",
            s.sigma, s.k
        );
        for (key, value) in &s.facts {
            let _ = writeln!(h, "<tr><th>{}</th><td>{}</td></tr>", escape(key), escape(value));
        }
        h.push_str("</table>\n");
        // The maps side by side, as many to a row as the page is wide.
        let mut in_maps = false;
        for FigureRef { kind, caption, png, svg } in figures {
            if (*kind == "map") != in_maps {
                h.push_str(if in_maps { "</div>\n" } else { "<div class=\"maps\">\n" });
                in_maps = !in_maps;
            }
            let link = if svg.is_empty() { String::new() } else { format!(" (<a href=\"{}\">SVG</a>)", escape(svg)) };
            let _ = write!(
                h,
                "<figure>\n<img src=\"{}\" alt=\"{}\">\n<figcaption>{}{link}</figcaption>\n</figure>\n",
                escape(png),
                escape(caption),
                escape(caption)
            );
        }
        if in_maps {
            h.push_str("</div>\n");
        }
        h.push_str("</section>\n");
    }
    h.push_str("</body>\n</html>\n");
    h
}
