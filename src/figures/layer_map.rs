//! One layer of a fit's maps as the report shows it: the map at several pixels per texel (never
//! fewer than one), a quantity through the colour map with a colour bar labelled with its ticks,
//! meaning and unit, a coded layer (`status`, `model`) in a colour per code with each code's name
//! and texel count, and the undefined texels (−1 standard errors, not-a-number) in grey, counted.
//! PNG only: a raster of this size would make an SVG of one element per texel.

use plotters::coord::Shift;
use plotters::prelude::*;
use tson_engine::maps::layers::{self, LayerInfo};

use super::{err, Figure, FONT};
use crate::format::significant;

pub struct LayerMapFigure<'a> {
    pub info: LayerInfo,
    pub width: usize,
    pub height: usize,
    pub values: &'a [f32],
    /// The colour scale of a quantity (the preview's: 1st to 99th percentile).
    pub min: f64,
    pub max: f64,
}

/// The map's longer side, pixels.
const MAP: u32 = 300;
const MARGIN: u32 = 30;
/// The key under the map: the colour bar with its ticks and title, or one line per code.
const KEY_LINE: u32 = 18;
const UNDEFINED: RGBColor = RGBColor(128, 128, 128);

impl LayerMapFigure<'_> {
    fn map_size(&self) -> (u32, u32) {
        let longer = self.width.max(self.height).max(1) as f64;
        let scale = (MAP as f64 / longer).max(1.0);
        ((self.width as f64 * scale).round() as u32, (self.height as f64 * scale).round() as u32)
    }

    fn key_height(&self) -> u32 {
        let undefined = u32::from(self.info.range(self.values).undefined > 0);
        match self.info.codes() {
            Some(codes) => KEY_LINE * (codes.len() as u32 + undefined + 1) + 10,
            None => 70 + KEY_LINE * undefined,
        }
    }

    fn colour(&self, v: f32) -> RGBColor {
        if !self.info.defined(v) {
            return UNDEFINED;
        }
        let [r, g, b] = if self.info.codes().is_some() {
            layers::code_colour(v.round().max(0.0) as u32)
        } else {
            layers::map_colour((v as f64 - self.min) / (self.max - self.min).max(1e-30))
        };
        RGBColor(r, g, b)
    }
}

impl Figure for LayerMapFigure<'_> {
    fn size(&self) -> (u32, u32) {
        let (w, h) = self.map_size();
        (w.max(MAP) + 2 * MARGIN, 34 + h + self.key_height())
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (fw, _) = self.size();
        let (w, h) = self.map_size();
        let (title, rest) = root.split_vertically(34);
        title
            .draw(&Text::new(format!("{}: {}", self.info.name, self.info.title()), (MARGIN as i32, 10), (FONT, 14)))
            .map_err(err)?;
        let (map, key) = rest.split_vertically(h);
        let left = ((fw - w) / 2) as i32;
        for py in 0..h {
            let ty = (py as usize * self.height / h as usize).min(self.height - 1);
            for px in 0..w {
                let tx = (px as usize * self.width / w as usize).min(self.width - 1);
                map.draw_pixel((left + px as i32, py as i32), &self.colour(self.values[ty * self.width + tx]))
                    .map_err(err)?;
            }
        }
        let range = self.info.range(self.values);
        let mut lines: Vec<(RGBColor, String)> = Vec::new();
        if let Some(codes) = self.info.codes() {
            for c in codes {
                let n = range.counts.iter().find(|(code, _)| *code == c.code).map_or(0, |(_, n)| *n);
                let [r, g, b] = layers::code_colour(c.code);
                lines.push((RGBColor(r, g, b), format!("{} {}: {n} texels", c.code, c.name)));
            }
        } else if range.min.is_some() {
            let bar = key.margin(8, 0, MARGIN, MARGIN).split_vertically(62).0;
            let mut chart = ChartBuilder::on(&bar)
                .x_label_area_size(40)
                .build_cartesian_2d(self.min..self.max.max(self.min + 1e-12), 0f64..1f64)
                .map_err(err)?;
            let step = (self.max - self.min) / 100.0;
            chart
                .draw_series((0..100).map(|i| {
                    let a = self.min + i as f64 * step;
                    let c = layers::map_colour(i as f64 / 99.0);
                    Rectangle::new([(a, 0.0), (a + step, 1.0)], RGBColor(c[0], c[1], c[2]).filled())
                }))
                .map_err(err)?;
            let unit = match self.info.unit {
                "" => String::new(),
                "data" => " (unit of value / exposure)".into(),
                u => format!(" ({u})"),
            };
            chart
                .configure_mesh()
                .disable_mesh()
                .disable_y_axis()
                .x_labels(5)
                .x_label_formatter(&|v| significant(*v, 3))
                .x_desc(format!("{}{unit}, 1st to 99th percentile", self.info.name))
                .label_style((FONT, 11))
                .axis_desc_style((FONT, 12))
                .draw()
                .map_err(err)?;
        }
        if range.undefined > 0 {
            let why = if self.info.codes().is_some() { "not a code" } else { "undefined (−1 or not a number)" };
            lines.push((UNDEFINED, format!("{why}: {} of {} texels", range.undefined, self.values.len())));
        }
        let top = if self.info.codes().is_some() { 8 } else { 70 };
        for (i, (colour, text)) in lines.iter().enumerate() {
            let y = top + (KEY_LINE as i32) * i as i32;
            key.draw(&Rectangle::new([(MARGIN as i32, y), (MARGIN as i32 + 12, y + 12)], colour.filled()))
                .map_err(err)?;
            key.draw(&Text::new(text.clone(), (MARGIN as i32 + 18, y), (FONT, 12))).map_err(err)?;
        }
        Ok(())
    }
}
