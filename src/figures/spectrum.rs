//! The texture's radially averaged autocorrelation against the lag, with the 1/e level whose
//! crossing gives the texture-element size, and the power spectrum.

use plotters::coord::Shift;
use plotters::prelude::*;
use tson_engine::analysis::texture::Spectrum;

use super::{err, Figure, FONT};

pub struct SpectrumFigure {
    pub title: String,
    pub spectrum: Spectrum,
}

impl Figure for SpectrumFigure {
    fn size(&self) -> (u32, u32) {
        (800, 330)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (title, body) = root.split_vertically(30);
        title.titled(&self.title, (FONT, 16)).map_err(err)?;
        let (left, right) = body.split_horizontally(400);
        let ac = &self.spectrum.autocorrelation;
        let mut chart = ChartBuilder::on(&left)
            .caption("autocorrelation", (FONT, 13))
            .margin(8)
            .x_label_area_size(32)
            .y_label_area_size(40)
            .build_cartesian_2d(0f64..(ac.len().max(2) - 1) as f64, -0.5f64..1.05f64)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("lag (pixels)")
            .label_style((FONT, 11))
            .axis_desc_style((FONT, 12))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(ac.iter().enumerate().map(|(r, v)| (r as f64, *v)), BLUE.stroke_width(2)))
            .map_err(err)?;
        let e = (-1.0f64).exp();
        chart
            .draw_series(DashedLineSeries::new([(0.0, e), ((ac.len().max(2) - 1) as f64, e)], 5, 4, BLACK.into()))
            .map_err(err)?;
        let power = &self.spectrum.power;
        let top = power.iter().copied().fold(0.0, f64::max).max(1e-12) * 1.05;
        let mut chart = ChartBuilder::on(&right)
            .caption("power spectrum", (FONT, 13))
            .margin(8)
            .x_label_area_size(32)
            .y_label_area_size(50)
            .build_cartesian_2d(0f64..(power.len().max(2) - 1) as f64, 0f64..top)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("cycles per window")
            .y_label_formatter(&|v| format!("{v:.1e}"))
            .label_style((FONT, 11))
            .axis_desc_style((FONT, 12))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(power.iter().enumerate().map(|(r, v)| (r as f64, *v)), RED.stroke_width(2)))
            .map_err(err)?;
        Ok(())
    }
}
