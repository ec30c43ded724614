//! Figs. 4–5 style: equal-area hemisphere density graphs (docs/model.md#the-equal-area-hemisphere-map) of the normalized BRDF,
//! the data and the model side by side for each incident direction, black = 0 and white = that
//! row's largest measured value (stated in its caption; the model's brighter peaks clip), the
//! capture directions marked with their Table 2 index, a gray scale bar in fractions of it.
//!
//! The data disk shows each point of the hemisphere the value of the nearest measured direction
//! (mirrored through the plane of incidence, as isotropy allows): the faces of the sampling.

use plotters::coord::Shift;
use plotters::prelude::*;
use tson_engine::analysis::hemisphere::{project, raster};
use tson_engine::geometry::Angles;

use super::{err, gray, Figure, FONT};

/// One incident direction's disks.
pub struct HemispherePanel {
    pub light: Angles,
    /// Measured (view, value, label) triples.
    pub measured: Vec<(Angles, f64, String)>,
    /// The model's value at a view direction.
    pub model: Box<dyn Fn(glam::DVec3) -> f64>,
}

pub struct HemisphereFigure {
    pub title: String,
    pub panels: Vec<HemispherePanel>,
    /// Raster cells across a disk (PNG and SVG alike: keep the SVG small).
    pub cells: usize,
}

const DISK: u32 = 260;

impl HemispherePanel {
    /// The measured value nearest to `w` (by angle), over the views and their mirror images.
    fn nearest(&self, w: glam::DVec3) -> f64 {
        let mut best = (f64::NEG_INFINITY, 0.0);
        for (view, value, _) in &self.measured {
            for phi in [view.phi, 2.0 * self.light.phi - view.phi] {
                let d = w.dot(Angles { theta: view.theta, phi }.direction());
                if d > best.0 {
                    best = (d, *value);
                }
            }
        }
        best.1
    }
}

fn disk<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    cells: usize,
    values: &[Option<f64>],
    max: f64,
    labels: &[(Angles, String)],
) -> Result<(), String> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 14))
        .margin(6)
        .build_cartesian_2d(-1.02f64..1.02f64, -1.02f64..1.02f64)
        .map_err(err)?;
    let step = 2.0 / cells as f64;
    chart
        .draw_series(values.iter().enumerate().filter_map(|(p, v)| {
            let v = (*v)?;
            let (x, y) = (-1.0 + (p % cells) as f64 * step, 1.0 - (p / cells) as f64 * step);
            Some(Rectangle::new([(x, y), (x + step, y - step)], gray(v / max).filled()))
        }))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            (0..=120).map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 120.0;
                (a.cos(), a.sin())
            }),
            BLACK,
        ))
        .map_err(err)?;
    chart
        .draw_series(labels.iter().map(|(a, text)| {
            let (x, y) = project(a.theta.to_radians(), a.phi.to_radians());
            Text::new(text.clone(), (x, y), (FONT, 10).into_font().color(&RGBColor(230, 60, 40)))
        }))
        .map_err(err)?;
    Ok(())
}

impl Figure for HemisphereFigure {
    fn size(&self) -> (u32, u32) {
        (2 * DISK + 140, 30 + DISK * self.panels.len().max(1) as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (title, body) = root.split_vertically(30);
        title.titled(&self.title, (FONT, 16)).map_err(err)?;
        let (disks, bar) = body.split_horizontally(2 * DISK);
        let rows = disks.split_evenly((self.panels.len().max(1), 2));
        for (i, panel) in self.panels.iter().enumerate() {
            let data = raster(self.cells, &|w| panel.nearest(w));
            let model = raster(self.cells, &|w| (panel.model)(w));
            let labels: Vec<(Angles, String)> = panel.measured.iter().map(|(a, _, l)| (*a, l.clone())).collect();
            let t = panel.light.theta;
            let max = panel.measured.iter().map(|m| m.1).fold(0.0, f64::max).max(1e-12);
            disk(&rows[2 * i], &format!("data, θi = {t}°, white = {max:.3}"), self.cells, &data, max, &labels)?;
            disk(&rows[2 * i + 1], &format!("TSON model, θi = {t}°"), self.cells, &model, max, &[])?;
        }
        // The gray scale bar: 0 at the bottom, each row's white at the top.
        let mut chart = ChartBuilder::on(&bar)
            .margin_top(40)
            .margin_bottom(40)
            .margin_left(4)
            .margin_right(30)
            .y_label_area_size(66)
            .build_cartesian_2d(0f64..1f64, 0f64..1f64)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .disable_x_axis()
            .y_labels(5)
            .y_desc("fraction of the row's white")
            .label_style((FONT, 11))
            .axis_desc_style((FONT, 11))
            .draw()
            .map_err(err)?;
        chart
            .draw_series((0..100).map(|i| {
                let (a, b) = (i as f64 / 100.0, (i + 1) as f64 / 100.0);
                Rectangle::new([(0.0, a), (1.0, b)], gray(i as f64 / 99.0).filled())
            }))
            .map_err(err)?;
        Ok(())
    }
}
