//! The speed-against-error plot of `tson bench`: seconds per fit against the median error for each
//! configuration of the sweep, on log axes, the Pareto front in red. Points are numbered on the
//! plot and named in a key beside it: configurations close in speed and error would otherwise
//! pile their names on one another.

use plotters::prelude::*;
use tson_engine::bench::suite::SweepPoint;

use super::{err, Figure, FONT};

pub struct SweepPlot<'a> {
    pub points: &'a [SweepPoint],
}

/// The key's width beside the plot, pixels.
const KEY_WIDTH: u32 = 330;
/// One key line's height, pixels.
const KEY_LINE: i32 = 15;

impl Figure for SweepPlot<'_> {
    fn size(&self) -> (u32, u32) {
        // Tall enough for the key's every line.
        (960 + KEY_WIDTH, 620.max(80 + KEY_LINE as u32 * self.points.len() as u32))
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, plotters::coord::Shift>) -> Result<(), String> {
        let (plot, key) = root.split_horizontally(960);
        let xs: Vec<f64> = self.points.iter().map(|p| p.seconds_per_fit).collect();
        let ys: Vec<f64> = self.points.iter().map(|p| p.error.max(1e-9)).collect();
        let (x0, x1) =
            (xs.iter().copied().fold(f64::INFINITY, f64::min) / 2.0, xs.iter().copied().fold(0.0, f64::max) * 2.0);
        let (y0, y1) =
            (ys.iter().copied().fold(f64::INFINITY, f64::min) / 2.0, ys.iter().copied().fold(0.0, f64::max) * 2.0);
        let mut chart = ChartBuilder::on(&plot)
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
        for (i, p) in self.points.iter().enumerate() {
            let color = if p.pareto { RED } else { BLUE };
            let at = (p.seconds_per_fit, p.error.max(1e-9));
            chart.draw_series(std::iter::once(Circle::new(at, 4, color.filled()))).map_err(err)?;
            let number = EmptyElement::at(at) + Text::new(format!("{}", i + 1), (5, -12), (FONT, 10).into_font());
            chart.draw_series(std::iter::once(number)).map_err(err)?;
        }
        key.draw(&Text::new("configurations", (8, 40), (FONT, 13).into_font())).map_err(err)?;
        for (i, p) in self.points.iter().enumerate() {
            let color = if p.pareto { RED } else { BLUE };
            let y = 62 + KEY_LINE * i as i32;
            key.draw(&Circle::new((12, y + 6), 3, color.filled())).map_err(err)?;
            key.draw(&Text::new(format!("{}  {}", i + 1, p.label), (22, y), (FONT, 11).into_font())).map_err(err)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_stand_in_the_key_not_over_the_points() {
        // Configurations a hair apart in speed and error, as the GPU paths are.
        let points: Vec<SweepPoint> = (0..12)
            .map(|i| SweepPoint {
                label: format!("configuration {i} (of 12)"),
                seconds_per_fit: 1e-6 * (1.0 + 0.01 * i as f64),
                error: 1e-3 * (1.0 + 0.01 * i as f64),
                pareto: i == 0,
            })
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let [_, svg] = crate::figures::save(&SweepPlot { points: &points }, dir.path(), "sweep").unwrap();
        let text = std::fs::read_to_string(dir.path().join(svg)).unwrap();
        for p in &points {
            // Each name once, at an x in the key beside the plot.
            let at = text.match_indices(&p.label).map(|(i, _)| i).collect::<Vec<_>>();
            assert_eq!(at.len(), 1, "{}", p.label);
            let tag = &text[text[..at[0]].rfind("<text").unwrap()..at[0]];
            let x: f64 = tag.split("x=\"").nth(1).unwrap().split('"').next().unwrap().parse().unwrap();
            assert!(x >= 960.0, "{} at x = {x}: over the plot", p.label);
        }
    }
}
