//! The texture figures of a capture set (the paper's §5–6): the gray-level histograms in Table 3's
//! layout (Figs. 7 and 9), the PCA of image sets of type I and II, and the spectrum.

use std::path::Path;

use tson_engine::analysis::texture::{self, TextureReport};

use super::histograms::{HistogramCell, HistogramGrid, PcaFigure, PcaPanel};
use super::spectrum::SpectrumFigure;
use crate::error::CliResult;

/// The paper's Table 3: two groups of five views, each at the three incident directions.
pub const TABLE3_VIEWS: [[(f64, f64); 5]; 2] = [
    [(69.9, 89.7), (79.2, 108.0), (79.2, 36.0), (80.9, 0.0), (80.9, 72.0)],
    [(17.5, 180.0), (49.9, 13.3), (49.9, 85.3), (69.9, 17.7), (69.9, 161.7)],
];
pub const TABLE3_INCIDENCE: [f64; 3] = [79.2, 37.4, 17.5];

fn caption(r: &texture::ImageHistogram) -> String {
    format!("θi {} / θr {} φr {}", r.light.theta, r.view.theta, r.view.phi)
}

/// The histogram grid: Table 3's layout when the set has its captures, else rows of six.
pub fn histogram_grid(report: &TextureReport, title: &str) -> HistogramGrid {
    let find = |ti: f64, v: (f64, f64)| {
        report.images.iter().find(|r| {
            (r.light.theta - ti).abs() < 1e-6 && (r.view.theta - v.0).abs() < 1e-6 && (r.view.phi - v.1).abs() < 1e-6
        })
    };
    let table3: Vec<Vec<Option<HistogramCell>>> = TABLE3_VIEWS
        .iter()
        .flat_map(|group| {
            TABLE3_INCIDENCE
                .iter()
                .map(move |&ti| group.iter().map(|&v| find(ti, v).map(|r| (caption(r), r.histogram.clone()))).collect())
        })
        .collect();
    let complete = table3.iter().flatten().all(Option::is_some);
    let rows = if complete {
        table3
    } else {
        report
            .images
            .iter()
            .take(24)
            .collect::<Vec<_>>()
            .chunks(6)
            .map(|c| c.iter().map(|r| Some((caption(r), r.histogram.clone()))).collect())
            .collect()
    };
    HistogramGrid {
        title: format!("{title}: gray-level histograms{}", if complete { " (Table 3 layout)" } else { "" }),
        rows,
    }
}

pub fn pca_figure(report: &TextureReport, title: &str) -> PcaFigure {
    let size = report.subsample;
    PcaFigure {
        title: format!("{title}: principal components (share of variance, eigen-images)"),
        // Type II sets (one illumination, many views) first: the paper's main comparison.
        panels: report
            .sets
            .iter()
            .filter(|s| s.kind == "II")
            .chain(report.sets.iter().filter(|s| s.kind == "I"))
            .take(6)
            .map(|s| PcaPanel {
                caption: format!(
                    "type {}: {} = ({}°, {}°), {} images",
                    s.kind,
                    if s.kind == "I" { "view" } else { "light" },
                    s.shared.theta,
                    s.shared.phi,
                    s.images.len()
                ),
                shares: s.pca.shares.clone(),
                eigen_images: s.pca.eigen_images.clone(),
                size,
            })
            .collect(),
    }
}

/// Draws the texture figures into `dir`; returns (caption, png, svg) per figure.
pub fn draw_figures(
    report: &TextureReport,
    dir: &Path,
    title: &str,
    stem: &str,
) -> CliResult<Vec<(String, String, String)>> {
    let mut out = Vec::new();
    let [png, svg] = super::save(&histogram_grid(report, title), dir, &format!("{stem}histograms"))?;
    out.push(("Gray-level histograms of the windowed, subsampled images (horizontal axis 255 → 0, as the paper's Figs. 7 and 9)".to_string(), png, svg));
    if !report.sets.is_empty() {
        let [png, svg] = super::save(&pca_figure(report, title), dir, &format!("{stem}pca"))?;
        out.push((
            "PCA of image sets of type I (one view) and II (one illumination), after Koenderink & van Doorn"
                .to_string(),
            png,
            svg,
        ));
    }
    let spectrum = SpectrumFigure {
        title: format!("{title}: image {} ({} × {} window)", report.spectrum_image, report.window, report.window),
        spectrum: report.spectrum.clone(),
    };
    let [png, svg] = super::save(&spectrum, dir, &format!("{stem}spectrum"))?;
    out.push((
        "Radially averaged autocorrelation (dashed: 1/e, the texture-element size) and power spectrum".to_string(),
        png,
        svg,
    ));
    Ok(out)
}
