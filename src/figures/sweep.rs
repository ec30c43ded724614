//! The speed-against-error plot of `tson bench`: seconds per fit against the median error for each
//! configuration of the sweep, on log axes, the Pareto front in red.

use plotters::prelude::*;
use tson_engine::bench::suite::SweepPoint;

use super::{err, Figure, FONT};

pub struct SweepPlot<'a> {
    pub points: &'a [SweepPoint],
}

impl Figure for SweepPlot<'_> {
    fn size(&self) -> (u32, u32) {
        (960, 620)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, plotters::coord::Shift>) -> Result<(), String> {
        let xs: Vec<f64> = self.points.iter().map(|p| p.seconds_per_fit).collect();
        let ys: Vec<f64> = self.points.iter().map(|p| p.error.max(1e-9)).collect();
        let (x0, x1) =
            (xs.iter().copied().fold(f64::INFINITY, f64::min) / 2.0, xs.iter().copied().fold(0.0, f64::max) * 2.0);
        let (y0, y1) =
            (ys.iter().copied().fold(f64::INFINITY, f64::min) / 2.0, ys.iter().copied().fold(0.0, f64::max) * 2.0);
        let mut chart = ChartBuilder::on(root)
            .caption("speed against error: seconds per fit vs median |Δσ| + |Δk| (Pareto front in red)", (FONT, 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("seconds per fit (log)")
            .y_desc("median |Δσ| + |Δk| against the truth (log)")
            .x_label_formatter(&|v| format!("{v:.0e}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .label_style((FONT, 11))
            .axis_desc_style((FONT, 12))
            .draw()
            .map_err(err)?;
        let mut front: Vec<(f64, f64)> =
            self.points.iter().filter(|p| p.pareto).map(|p| (p.seconds_per_fit, p.error.max(1e-9))).collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart.draw_series(LineSeries::new(front, RED.stroke_width(2))).map_err(err)?;
        for p in self.points {
            let color = if p.pareto { RED } else { BLUE };
            let at = (p.seconds_per_fit, p.error.max(1e-9));
            chart.draw_series(std::iter::once(Circle::new(at, 4, color.filled()))).map_err(err)?;
            chart.draw_series(std::iter::once(Text::new(p.label.clone(), at, (FONT, 10)))).map_err(err)?;
        }
        Ok(())
    }
}
