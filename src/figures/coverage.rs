//! Table 2 style coverage plot of a capture set: for each light direction, the views taken under it
//! on the equal-area hemisphere (docs/model.md#the-equal-area-hemisphere-map), each marked with its
//! capture index — black where most of its texels are valid, red where most are masked — with the
//! light's mirror direction (×, blue, the centre of the specular lobe) and the light itself (▲).
//! Rings at θ = 30° and 60°; φ = 0° to the right.

use plotters::coord::Shift;
use plotters::prelude::*;
use tson_engine::analysis::hemisphere::project;
use tson_engine::geometry::Angles;

use super::{err, Figure, FONT};

/// One light's views: (capture index, view, masked fraction).
pub struct CoveragePanel {
    pub light: Angles,
    pub views: Vec<(usize, Angles, f64)>,
}

pub struct CoverageFigure {
    pub title: String,
    pub panels: Vec<CoveragePanel>,
}

const DISK: u32 = 300;
const PER_ROW: usize = 3;

fn at(a: Angles) -> (f64, f64) {
    project(a.theta.to_radians(), a.phi.to_radians())
}

fn circle(theta_deg: f64) -> Vec<(f64, f64)> {
    (0..=120).map(|i| at(Angles { theta: theta_deg, phi: i as f64 * 3.0 })).collect()
}

fn panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &CoveragePanel) -> Result<(), String> {
    let caption = format!("light θ = {:.1}°, φ = {:.1}°: {} views", p.light.theta, p.light.phi, p.views.len());
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 14))
        .margin(8)
        .build_cartesian_2d(-1.05f64..1.05f64, -1.05f64..1.05f64)
        .map_err(err)?;
    let faint = RGBColor(200, 200, 200);
    for theta in [30.0, 60.0] {
        chart.draw_series(LineSeries::new(circle(theta), faint)).map_err(err)?;
    }
    chart.draw_series(LineSeries::new(circle(90.0), BLACK)).map_err(err)?;
    chart.draw_series(LineSeries::new([(-1.0, 0.0), (1.0, 0.0)], faint)).map_err(err)?;
    chart.draw_series(LineSeries::new([(0.0, -1.0), (0.0, 1.0)], faint)).map_err(err)?;
    let blue = RGBColor(40, 90, 220);
    let mirror = Angles { theta: p.light.theta, phi: p.light.phi + 180.0 };
    chart.draw_series([Cross::new(at(mirror), 7, blue.stroke_width(2))]).map_err(err)?;
    chart.draw_series([TriangleMarker::new(at(p.light), 7, blue.filled())]).map_err(err)?;
    let red = RGBColor(220, 50, 40);
    for (index, view, masked) in &p.views {
        let colour = if *masked > 0.5 { red } else { BLACK };
        let (x, y) = at(*view);
        chart.draw_series([Circle::new((x, y), 3, colour.filled())]).map_err(err)?;
        chart
            .draw_series([Text::new(format!("{index}"), (x + 0.03, y + 0.03), (FONT, 10).into_font().color(&colour))])
            .map_err(err)?;
    }
    Ok(())
}

impl Figure for CoverageFigure {
    fn size(&self) -> (u32, u32) {
        let n = self.panels.len().max(1);
        let (cols, rows) = (n.min(PER_ROW) as u32, n.div_ceil(PER_ROW) as u32);
        (DISK * cols, 30 + DISK * rows)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (title, body) = root.split_vertically(30);
        title.titled(&self.title, (FONT, 16)).map_err(err)?;
        let n = self.panels.len().max(1);
        let areas = body.split_evenly((n.div_ceil(PER_ROW), n.min(PER_ROW)));
        for (p, area) in self.panels.iter().zip(&areas) {
            panel(area, p)?;
        }
        Ok(())
    }
}
