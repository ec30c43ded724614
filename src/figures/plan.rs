//! The plot of `tson bench plan`: σ and k error against the truth (RMS, log) against the number
//! of captures, per sample — the adaptive run as a line, the equal-area plans as dots joined thin,
//! the paper's 69 captures as a cross, and the paper's accuracy as a dotted level.

use plotters::prelude::*;
use tson_engine::bench::plan::{Accuracy, PlanBench};

use super::{err, Figure, FONT};

/// One error of an accuracy.
type Value = fn(&Accuracy) -> f64;

pub struct ErrorPlot<'a> {
    pub bench: &'a PlanBench,
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(90, 90, 90),
];

impl Figure for ErrorPlot<'_> {
    fn size(&self) -> (u32, u32) {
        (1200, 560)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, plotters::coord::Shift>) -> Result<(), String> {
        let panels = root.split_evenly((1, 2));
        let parts: [(&str, Value); 2] = [("σ RMS error (rad)", |a| a.sigma_rms), ("k RMS error", |a| a.k_rms)];
        let x_max = self
            .bench
            .samples
            .iter()
            .flat_map(|s| s.equal_area.iter().chain(&s.adaptive))
            .map(|a| a.captures)
            .max()
            .unwrap_or(69)
            .max(69);
        for (panel, (label, value)) in panels.iter().zip(parts) {
            let all: Vec<f64> = self
                .bench
                .samples
                .iter()
                .flat_map(|s| s.adaptive.iter().chain(&s.equal_area).chain(std::iter::once(&s.paper)))
                .map(value)
                .filter(|v| v.is_finite() && *v > 0.0)
                .collect();
            let (lo, hi) = (
                all.iter().copied().fold(f64::INFINITY, f64::min).max(1e-6) / 1.5,
                all.iter().copied().fold(0.0, f64::max).max(1e-5) * 1.5,
            );
            let mut chart = ChartBuilder::on(panel)
                .caption(format!("{label} against captures"), (FONT, 16))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(64)
                .build_cartesian_2d(0f64..(x_max as f64 + 2.0), (lo..hi).log_scale())
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("captures")
                .y_desc(format!("{label} (log)"))
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .label_style((FONT, 11))
                .axis_desc_style((FONT, 12))
                .draw()
                .map_err(err)?;
            for (i, s) in self.bench.samples.iter().enumerate() {
                let colour = COLOURS[i % COLOURS.len()];
                let point = |a: &Accuracy| (a.captures as f64, value(a).max(lo));
                chart
                    .draw_series(LineSeries::new(s.adaptive.iter().map(point), colour.stroke_width(2)))
                    .map_err(err)?
                    .label(format!("{} adaptive", s.sample))
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(2)));
                chart
                    .draw_series(LineSeries::new(s.equal_area.iter().map(point), colour.stroke_width(1)))
                    .map_err(err)?;
                chart
                    .draw_series(s.equal_area.iter().map(|a| Circle::new(point(a), 3, colour.filled())))
                    .map_err(err)?;
                chart
                    .draw_series(std::iter::once(Cross::new(point(&s.paper), 7, colour.stroke_width(2))))
                    .map_err(err)?;
                let level = value(&s.paper).max(lo);
                chart
                    .draw_series(DashedLineSeries::new(
                        [(0.0, level), (x_max as f64, level)],
                        3,
                        4,
                        colour.stroke_width(1),
                    ))
                    .map_err(err)?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font((FONT, 11))
                .draw()
                .map_err(err)?;
        }
        Ok(())
    }
}
