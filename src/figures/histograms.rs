//! Figs. 7 and 9 style: gray-level histograms in a grid (the paper's Table 3 layout for its plan:
//! rows of incident directions, columns of views; the horizontal axis runs from 255 to 0 as in the
//! paper), and the PCA of §6: each image set's shares of variance and its first eigen-images.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{err, gray, Figure, FONT};

pub struct HistogramGrid {
    pub title: String,
    /// Rows of cells, each a caption and its counts of levels 0–255, or empty.
    pub rows: Vec<Vec<Option<HistogramCell>>>,
}

/// A histogram's caption and counts of levels 0–255.
pub type HistogramCell = (String, Vec<u64>);

const CELL: (u32, u32) = (190, 130);

impl Figure for HistogramGrid {
    fn size(&self) -> (u32, u32) {
        let cols = self.rows.iter().map(Vec::len).max().unwrap_or(1).max(1) as u32;
        (CELL.0 * cols, 30 + CELL.1 * self.rows.len().max(1) as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (title, body) = root.split_vertically(30);
        title.titled(&self.title, (FONT, 16)).map_err(err)?;
        let cols = self.rows.iter().map(Vec::len).max().unwrap_or(1).max(1);
        let cells = body.split_evenly((self.rows.len().max(1), cols));
        for (r, row) in self.rows.iter().enumerate() {
            for (c, cell) in row.iter().enumerate() {
                let Some((caption, counts)) = cell else { continue };
                let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 1.05;
                let mut chart = ChartBuilder::on(&cells[r * cols + c])
                    .caption(caption, (FONT, 10))
                    .margin(4)
                    .x_label_area_size(16)
                    .y_label_area_size(26)
                    .build_cartesian_2d(0f64..255f64, 0f64..top)
                    .map_err(err)?;
                chart
                    .configure_mesh()
                    .disable_mesh()
                    .x_labels(3)
                    .y_labels(3)
                    .label_style((FONT, 8))
                    .x_label_formatter(&|v| format!("{}", 255 - *v as i64))
                    .draw()
                    .map_err(err)?;
                // Bars from 255 (left) to 0 (right).
                chart
                    .draw_series(counts.iter().enumerate().filter(|(_, n)| **n > 0).map(|(level, &n)| {
                        let x = 255.0 - level as f64;
                        Rectangle::new([(x - 0.5, 0.0), (x + 0.5, n as f64)], BLACK.filled())
                    }))
                    .map_err(err)?;
            }
        }
        Ok(())
    }
}

/// One image set's PCA: its shares and first eigen-images (`size` × `size`).
pub struct PcaPanel {
    pub caption: String,
    pub shares: Vec<f64>,
    pub eigen_images: Vec<Vec<f64>>,
    pub size: usize,
}

pub struct PcaFigure {
    pub title: String,
    pub panels: Vec<PcaPanel>,
}

const ROW: u32 = 150;

impl Figure for PcaFigure {
    fn size(&self) -> (u32, u32) {
        (260 + 4 * 130, 30 + ROW * self.panels.len().max(1) as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (title, body) = root.split_vertically(30);
        title.titled(&self.title, (FONT, 16)).map_err(err)?;
        let rows = body.split_evenly((self.panels.len().max(1), 1));
        for (panel, row) in self.panels.iter().zip(&rows) {
            let (bars, images) = row.split_horizontally(260);
            let shown = panel.shares.len().min(8);
            let mut chart = ChartBuilder::on(&bars)
                .caption(&panel.caption, (FONT, 11))
                .margin(6)
                .x_label_area_size(18)
                .y_label_area_size(30)
                .build_cartesian_2d(0.5f64..shown as f64 + 0.5, 0f64..1f64)
                .map_err(err)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_labels(shown)
                .y_labels(3)
                .label_style((FONT, 9))
                .x_label_formatter(&|v| format!("{}", v.round() as i64))
                .draw()
                .map_err(err)?;
            chart
                .draw_series(panel.shares.iter().take(shown).enumerate().map(|(i, &s)| {
                    let x = (i + 1) as f64;
                    Rectangle::new([(x - 0.35, 0.0), (x + 0.35, s)], RGBColor(60, 90, 160).filled())
                }))
                .map_err(err)?;
            let tiles = images.split_evenly((1, 4));
            for (e, (img, tile)) in panel.eigen_images.iter().zip(&tiles).enumerate() {
                let lim = img.iter().fold(0f64, |m, v| m.max(v.abs())).max(1e-12);
                let n = panel.size;
                let mut chart = ChartBuilder::on(tile)
                    .caption(
                        format!("component {} ({:.0} %)", e + 1, 100.0 * panel.shares.get(e).copied().unwrap_or(0.0)),
                        (FONT, 10),
                    )
                    .margin(6)
                    .build_cartesian_2d(0f64..n as f64, 0f64..n as f64)
                    .map_err(err)?;
                chart
                    .draw_series(img.iter().enumerate().map(|(p, v)| {
                        let (x, y) = ((p % n) as f64, (n - 1 - p / n) as f64);
                        Rectangle::new([(x, y), (x + 1.0, y + 1.0)], gray(0.5 + 0.5 * v / lim).filled())
                    }))
                    .map_err(err)?;
            }
        }
        Ok(())
    }
}
