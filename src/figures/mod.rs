//! The paper's figures, drawn with plotters to PNG (bitmap, for pages and papers) and SVG (vector,
//! for editing): `in_plane` (Fig. 3), `hemisphere` (Figs. 4–5), `histograms` (Figs. 7, 9 and the
//! PCA of §6), `spectrum` (the texture's autocorrelation). Text uses the DejaVu Sans compiled into
//! the binary (assets/), so figures look the same on machines without fonts.

pub mod coverage;
pub mod hemisphere;
pub mod histograms;
pub mod in_plane;
pub mod layer_map;
pub mod plan;
pub mod spectrum;
pub mod sweep;
pub mod texture;

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{CliError, CliResult};

pub const FONT: &str = "sans-serif";

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font (checked by every figure test).
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, include_bytes!("../../assets/DejaVuSans.ttf"));
    });
}

/// A figure that draws itself on any plotters backend.
pub trait Figure {
    /// Pixels (PNG) and user units (SVG).
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// plotters' errors as text.
pub fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// Writes `DIR/STEM.png` and `DIR/STEM.svg`; returns their file names.
pub fn save(figure: &impl Figure, dir: &Path, stem: &str) -> CliResult<[String; 2]> {
    let png = save_png(figure, dir, stem)?;
    let failure =
        |what: &str, e: String| CliError::Failure(format!("{}: drawing the {what}: {e}", dir.join(stem).display()));
    let (w, h) = figure.size();
    let svg = format!("{stem}.svg");
    {
        let svg_path = dir.join(&svg);
        let root = SVGBackend::new(&svg_path, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| failure("SVG", err(e)))?;
        figure.draw(&root).map_err(|e| failure("SVG", e))?;
        root.present().map_err(|e| failure("SVG", err(e)))?;
    }
    Ok([png, svg])
}

/// Writes `DIR/STEM.png` only (a raster figure, whose SVG would hold an element per pixel);
/// returns its file name.
pub fn save_png(figure: &impl Figure, dir: &Path, stem: &str) -> CliResult<String> {
    register_font();
    let (w, h) = figure.size();
    let failure =
        |what: &str, e: String| CliError::Failure(format!("{}: drawing the {what}: {e}", dir.join(stem).display()));
    let mut buffer = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| failure("PNG", err(e)))?;
        figure.draw(&root).map_err(|e| failure("PNG", e))?;
        root.present().map_err(|e| failure("PNG", err(e)))?;
    }
    let png = format!("{stem}.png");
    image::RgbImage::from_raw(w, h, buffer)
        .expect("buffer size")
        .save(dir.join(&png))
        .map_err(|e| CliError::Failure(format!("{}: {e}", dir.join(&png).display())))?;
    Ok(png)
}

/// The PNG file of a figure, in memory (for a caller that writes it whole or not at all).
pub fn png_bytes(figure: &impl Figure) -> Result<Vec<u8>, String> {
    register_font();
    let (w, h) = figure.size();
    let mut buffer = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        figure.draw(&root)?;
        root.present().map_err(err)?;
    }
    let mut png = std::io::Cursor::new(Vec::new());
    image::RgbImage::from_raw(w, h, buffer)
        .expect("buffer size")
        .write_to(&mut png, image::ImageFormat::Png)
        .map_err(err)?;
    Ok(png.into_inner())
}

/// A gray level 0–1 (clamped) as a colour.
pub fn gray(v: f64) -> RGBColor {
    let g = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    RGBColor(g, g, g)
}
