//! Fig. 3 style: the normalized BRDF in the plane of incidence against the signed θr (positive
//! toward the source), one panel per incident direction: the measured values as dots, the fitted
//! TSON curve, the Lambertian line (1 after normalization), σ and k in the legend under the plot.

use plotters::coord::Shift;
use plotters::prelude::*;
use tson_engine::analysis::in_plane::{model_curve, InPlaneCurve};

use super::{err, Figure, FONT};

pub struct InPlaneFigure {
    pub title: String,
    pub curves: Vec<InPlaneCurve>,
    pub sigma: f64,
    pub k: f64,
}

const PANEL: (u32, u32) = (420, 340);
/// The legend's strip under each panel: a legend inside the plot would cover measured points.
const LEGEND: u32 = 26;

impl Figure for InPlaneFigure {
    fn size(&self) -> (u32, u32) {
        (PANEL.0 * self.curves.len().max(1) as u32, PANEL.1 + LEGEND + 30)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (title, body) = root.split_vertically(30);
        title.titled(&self.title, (FONT, 18)).map_err(err)?;
        let panels = body.split_evenly((1, self.curves.len().max(1)));
        let thetas: Vec<f64> = (-89..=89).map(f64::from).collect();
        for (curve, panel) in self.curves.iter().zip(&panels) {
            let (area, legend) = panel.split_vertically(PANEL.1);
            let model = model_curve(curve.light, self.sigma, self.k, &thetas);
            let top = curve.points.iter().map(|p| p.1).chain(model.iter().copied()).fold(1.0f64, f64::max) * 1.1;
            let mut chart = ChartBuilder::on(&area)
                .caption(format!("θi = {}°", curve.light.theta), (FONT, 16))
                .margin(8)
                .x_label_area_size(36)
                .y_label_area_size(48)
                .build_cartesian_2d(-90f64..90f64, 0f64..top)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("signed θr (°), + toward the source")
                .y_desc("L / L(θr = 0)")
                .label_style((FONT, 12))
                .axis_desc_style((FONT, 13))
                .draw()
                .map_err(err)?;
            chart
                .draw_series(LineSeries::new(thetas.iter().zip(&model).map(|(t, v)| (*t, *v)), BLUE.stroke_width(2)))
                .map_err(err)?;
            chart
                .draw_series(DashedLineSeries::new([(-90.0, 1.0), (90.0, 1.0)], 6, 4, BLACK.stroke_width(1)))
                .map_err(err)?;
            chart.draw_series(curve.points.iter().map(|&(t, v)| Circle::new((t, v), 3, RED.filled()))).map_err(err)?;
            // The legend, in its strip under the plot.
            let font = (FONT, 11);
            let y = 8;
            legend.draw(&PathElement::new(vec![(56, y + 6), (74, y + 6)], BLUE.stroke_width(2))).map_err(err)?;
            let tson = format!("TSON σ = {:.3}, k = {:.3}", self.sigma, self.k);
            legend.draw(&Text::new(tson, (78, y), font)).map_err(err)?;
            legend.draw(&PathElement::new(vec![(236, y + 6), (254, y + 6)], BLACK)).map_err(err)?;
            legend.draw(&Text::new("Lambertian", (258, y), font)).map_err(err)?;
            legend.draw(&Circle::new((330, y + 6), 3, RED.filled())).map_err(err)?;
            legend.draw(&Text::new("measured", (336, y), font)).map_err(err)?;
        }
        Ok(())
    }
}
