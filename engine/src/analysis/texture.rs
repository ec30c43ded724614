//! Texture analysis of a capture set (the paper's §5–6, docs/analyses.md#texture-analysis): 8-bit gray-level histograms of
//! each image; principal components after Koenderink & van Doorn of image sets of type I (one
//! view, several illuminations) and type II (one illumination, several views); the
//! autocorrelation and power spectrum of an image, with a texture-element size.
//!
//! Images are windowed (the central `window` × `window` texels, the paper's 64) and subsampled by
//! box averaging to `subsample` × `subsample` (the paper's 32) for the histograms and the PCA; the
//! spectra use the full-resolution window. Gray levels are what an 8-bit sRGB camera would record:
//! the pixel's linear luminance (before the exposure is divided out), sRGB-encoded, quantized.

use nalgebra::{DMatrix, SymmetricEigen};
use rustfft::num_complex::Complex;
use rustfft::FftPlanner;
use serde::Serialize;

use crate::capture::decode::linear_to_srgb;
use crate::capture::CaptureSet;
use crate::geometry::Angles;
use crate::observations::{Bands, Channels};
use crate::{Error, Result};

/// A square gray image, row-major.
#[derive(Clone, Debug, Serialize)]
pub struct Gray {
    pub size: usize,
    pub levels: Vec<u8>,
}

/// The central `window` × `window` texels of every capture's luminance as 8-bit gray levels.
pub fn gray_windows(set: &CaptureSet, window: usize) -> Result<Vec<Gray>> {
    let bands = Bands::load_channels(set, Channels::Luminance, 256 << 20, &|_| {})?;
    let (width, height, m) = (bands.width, bands.height, bands.captures);
    let size = window.min(width).min(height).max(1);
    let (x0, y0) = ((width - size) / 2, (height - size) / 2);
    let mut grays: Vec<Gray> = (0..m).map(|_| Gray { size, levels: Vec::with_capacity(size * size) }).collect();
    for b in 0..bands.count() {
        let first = bands.first_row(b);
        let rows = bands.rows_per_band.min(height - first);
        if first + rows <= y0 || first >= y0 + size {
            continue;
        }
        let pixels = bands.band(b)?;
        let lum = pixels.luminance();
        let n = pixels.texels();
        for (j, gray) in grays.iter_mut().enumerate() {
            let exposure = set.manifest.images[j].exposure.unwrap_or(1.0);
            for y in first.max(y0)..(first + rows).min(y0 + size) {
                for x in x0..x0 + size {
                    let i = j * n + (y - first) * width + x;
                    // Masked pixels were saturated (+∞) or black (−∞): the camera recorded its
                    // extreme there; NaN (no measurement) is shown black.
                    let v = if lum[i].is_finite() {
                        lum[i] as f64 * exposure
                    } else if lum[i] == f32::INFINITY {
                        1.0
                    } else {
                        0.0
                    };
                    gray.levels.push((linear_to_srgb(v.clamp(0.0, 1.0)) * 255.0).round() as u8);
                }
            }
        }
    }
    Ok(grays)
}

/// Box-averages a gray image down to `size` × `size` (a divisor of its size, or nearest sampling).
pub fn subsample(g: &Gray, size: usize) -> Vec<f64> {
    let size = size.min(g.size).max(1);
    let f = g.size / size;
    (0..size * size)
        .map(|p| {
            let (x, y) = ((p % size) * f, (p / size) * f);
            let mut sum = 0.0;
            for dy in 0..f {
                for dx in 0..f {
                    sum += g.levels[(y + dy) * g.size + x + dx] as f64;
                }
            }
            sum / (f * f) as f64
        })
        .collect()
}

/// Counts of each gray level 0–255.
pub fn histogram(levels: impl IntoIterator<Item = u8>) -> Vec<u64> {
    let mut h = vec![0u64; 256];
    for v in levels {
        h[v as usize] += 1;
    }
    h
}

/// The PCA of an image set.
#[derive(Clone, Debug, Serialize)]
pub struct Pca {
    /// Eigenvalues of the correlation matrix, largest first.
    pub eigenvalues: Vec<f64>,
    /// Each component's share of the variance (sums to 1).
    pub shares: Vec<f64>,
    /// The first components as images (unit norm), row-major like the inputs.
    pub eigen_images: Vec<Vec<f64>>,
}

/// Koenderink & van Doorn's PCA: each image normalized (its mean subtracted, divided by its standard
/// deviation over all pixels), the ensemble mean removed, the images' correlation matrix
/// (images × images, over pixels) diagonalized; eigen-images are the images combined by each
/// eigenvector. `keep` eigen-images are returned.
pub fn pca(images: &[Vec<f64>], keep: usize) -> Result<Pca> {
    let m = images.len();
    if m < 2 {
        return Err(Error::invalid("pca", format!("{m} image(s); at least two are needed")));
    }
    let p = images[0].len();
    if images.iter().any(|im| im.len() != p) || p < 2 {
        return Err(Error::invalid("pca", "the images differ in size"));
    }
    let normalized: Vec<Vec<f64>> = images
        .iter()
        .map(|im| {
            let mean = im.iter().sum::<f64>() / p as f64;
            let sd = (im.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / p as f64).sqrt();
            // A flat image carries no texture: it stays zero after normalization.
            im.iter().map(|v| if sd > 0.0 { (v - mean) / sd } else { 0.0 }).collect()
        })
        .collect();
    let ensemble: Vec<f64> = (0..p).map(|k| normalized.iter().map(|im| im[k]).sum::<f64>() / m as f64).collect();
    let x = DMatrix::from_fn(m, p, |j, k| normalized[j][k] - ensemble[k]);
    let c = (&x * x.transpose()) / p as f64;
    let eigen = SymmetricEigen::new(c);
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
    let eigenvalues: Vec<f64> = order.iter().map(|&i| eigen.eigenvalues[i].max(0.0)).collect();
    let total: f64 = eigenvalues.iter().sum();
    let shares = eigenvalues.iter().map(|l| if total > 0.0 { l / total } else { 0.0 }).collect();
    let eigen_images = order
        .iter()
        .take(keep)
        .map(|&i| {
            let v = eigen.eigenvectors.column(i);
            let img: Vec<f64> = (0..p).map(|k| (0..m).map(|j| v[j] * x[(j, k)]).sum()).collect();
            let norm = img.iter().map(|a| a * a).sum::<f64>().sqrt();
            img.into_iter().map(|a| if norm > 0.0 { a / norm } else { 0.0 }).collect()
        })
        .collect();
    Ok(Pca { eigenvalues, shares, eigen_images })
}

/// The autocorrelation and power spectrum of a gray window, radially averaged.
#[derive(Clone, Debug, Serialize)]
pub struct Spectrum {
    /// Autocorrelation (1 at lag 0) at integer radial lags 0, 1, … pixels.
    pub autocorrelation: Vec<f64>,
    /// Power at integer radial frequencies 0, 1, … cycles per window (the mean removed: 0 at 0).
    pub power: Vec<f64>,
    /// The lag (pixels, interpolated) where the autocorrelation first falls below 1/e.
    pub correlation_length_px: Option<f64>,
    /// The period (pixels) of the strongest non-zero frequency.
    pub dominant_period_px: Option<f64>,
}

/// `Spectrum` of a square image (the mean removed; periodic boundary, as the FFT assumes).
pub fn spectrum(values: &[f64], size: usize) -> Spectrum {
    let mean = values.iter().sum::<f64>() / values.len().max(1) as f64;
    let mut data: Vec<Complex<f64>> = values.iter().map(|v| Complex::new(v - mean, 0.0)).collect();
    let mut planner = FftPlanner::new();
    let forward = planner.plan_fft_forward(size);
    let inverse = planner.plan_fft_inverse(size);
    let fft2 = |data: &mut Vec<Complex<f64>>, fft: &std::sync::Arc<dyn rustfft::Fft<f64>>| {
        for row in data.chunks_mut(size) {
            fft.process(row);
        }
        let mut column = vec![Complex::new(0.0, 0.0); size];
        for x in 0..size {
            for y in 0..size {
                column[y] = data[y * size + x];
            }
            fft.process(&mut column);
            for y in 0..size {
                data[y * size + x] = column[y];
            }
        }
    };
    fft2(&mut data, &forward);
    let mut power: Vec<Complex<f64>> = data.iter().map(|c| Complex::new(c.norm_sqr(), 0.0)).collect();
    let psd = power.iter().map(|c| c.re).collect::<Vec<_>>();
    fft2(&mut power, &inverse);
    let zero = power[0].re;
    let radial = |field: &dyn Fn(usize) -> f64| -> Vec<f64> {
        let bins = size / 2 + 1;
        let (mut sum, mut count) = (vec![0.0; bins], vec![0usize; bins]);
        for y in 0..size {
            for x in 0..size {
                let (dx, dy) = (x.min(size - x) as f64, y.min(size - y) as f64);
                let r = dx.hypot(dy).round() as usize;
                if r < bins {
                    sum[r] += field(y * size + x);
                    count[r] += 1;
                }
            }
        }
        sum.iter().zip(&count).map(|(s, &c)| if c > 0 { s / c as f64 } else { 0.0 }).collect()
    };
    let autocorrelation = if zero > 0.0 { radial(&|i| power[i].re / zero) } else { vec![0.0; size / 2 + 1] };
    let power_radial = radial(&|i| psd[i]);
    let threshold = (-1.0f64).exp();
    let correlation_length_px = autocorrelation
        .windows(2)
        .enumerate()
        .find(|(_, w)| w[1] < threshold)
        .map(|(r, w)| r as f64 + (w[0] - threshold) / (w[0] - w[1]));
    let dominant_period_px = power_radial
        .iter()
        .enumerate()
        .skip(1)
        .max_by(|a, b| a.1.total_cmp(b.1))
        .filter(|(_, p)| **p > 0.0)
        .map(|(k, _)| size as f64 / k as f64);
    Spectrum { autocorrelation, power: power_radial, correlation_length_px, dominant_period_px }
}

/// One image's histogram.
#[derive(Clone, Debug, Serialize)]
pub struct ImageHistogram {
    pub index: usize,
    pub file: String,
    pub light: Angles,
    pub view: Angles,
    pub histogram: Vec<u64>,
}

/// The PCA of one image set.
#[derive(Clone, Debug, Serialize)]
pub struct SetPca {
    /// "I" (one view, several illuminations) or "II" (one illumination, several views).
    pub kind: &'static str,
    /// The shared view (type I) or light (type II).
    pub shared: Angles,
    pub images: Vec<usize>,
    pub pca: Pca,
}

/// Everything `tson texture` reports.
#[derive(Clone, Debug, Serialize)]
pub struct TextureReport {
    pub window: usize,
    pub subsample: usize,
    pub images: Vec<ImageHistogram>,
    pub sets: Vec<SetPca>,
    /// The spectrum of the normal view under the first light that has one (else image 0).
    pub spectrum_image: usize,
    pub spectrum: Spectrum,
    /// The texture element size from the correlation length, mm (via the sample's width).
    pub element_size_mm: Option<f64>,
    /// Grays of the subsampled windows (for figures), not in the JSON.
    #[serde(skip)]
    pub subsampled: Vec<Vec<f64>>,
}

/// Histograms, type I and II PCAs and the spectrum of a capture set.
pub fn analyze(set: &CaptureSet, window: usize, subsample_to: usize) -> Result<TextureReport> {
    if window == 0 || subsample_to == 0 || subsample_to > window {
        return Err(Error::invalid("--subsample", format!("must be in 1..={window} (the window), got {subsample_to}")));
    }
    let grays = gray_windows(set, window)?;
    let images = &set.manifest.images;
    let subsampled: Vec<Vec<f64>> = grays.iter().map(|g| subsample(g, subsample_to)).collect();
    let histograms = images
        .iter()
        .enumerate()
        .map(|(j, im)| ImageHistogram {
            index: j,
            file: im.file.clone(),
            light: im.light,
            view: im.view,
            histogram: histogram(subsampled[j].iter().map(|v| v.round() as u8)),
        })
        .collect();
    let mut sets = Vec::new();
    for (kind, key) in [
        ("I", &(|im: &crate::capture::ImageEntry| im.view) as &dyn Fn(&crate::capture::ImageEntry) -> Angles),
        ("II", &|im| im.light),
    ] {
        let mut groups: Vec<(Angles, Vec<usize>)> = Vec::new();
        for (j, im) in images.iter().enumerate() {
            match groups.iter_mut().find(|(a, _)| a.same_direction(&key(im))) {
                Some((_, v)) => v.push(j),
                None => groups.push((key(im), vec![j])),
            }
        }
        for (shared, members) in groups.into_iter().filter(|(_, v)| v.len() >= 2) {
            let set_images: Vec<Vec<f64>> = members.iter().map(|&j| subsampled[j].clone()).collect();
            sets.push(SetPca { kind, shared, pca: pca(&set_images, 4)?, images: members });
        }
    }
    let spectrum_image = images.iter().position(|im| im.view.theta == 0.0).unwrap_or(0);
    let g = &grays[spectrum_image];
    let spectrum = spectrum(&g.levels.iter().map(|&v| v as f64).collect::<Vec<_>>(), g.size);
    let (width, _, _) = set.grid()?;
    let mm_per_texel = set.manifest.sample.width_mm / width as f64;
    let element_size_mm = spectrum.correlation_length_px.map(|l| l * mm_per_texel);
    Ok(TextureReport {
        window: g.size,
        subsample: subsample_to.min(g.size),
        images: histograms,
        sets,
        spectrum_image,
        spectrum,
        element_size_mm,
        subsampled,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two orthogonal zero-mean patterns of equal norm on 16 × 16 pixels.
    fn patterns() -> (Vec<f64>, Vec<f64>) {
        let u = (0..256).map(|k| if (k % 16) < 8 { 1.0 } else { -1.0 }).collect();
        let w = (0..256).map(|k| if (k / 16) < 8 { 1.0 } else { -1.0 }).collect();
        (u, w)
    }

    #[test]
    fn pca_finds_the_components_images_were_built_from() {
        let (u, w) = patterns();
        let mix =
            |a: f64, b: f64| -> Vec<f64> { u.iter().zip(&w).map(|(x, y)| 100.0 + 20.0 * (a * x + b * y)).collect() };
        // Directions spread evenly over the (u, w) plane: two components, half the variance each.
        let even: Vec<Vec<f64>> = (0..8)
            .map(|j| {
                let t = j as f64 * std::f64::consts::TAU / 8.0;
                mix(t.cos(), t.sin())
            })
            .collect();
        let p = pca(&even, 2).unwrap();
        assert!((p.shares[0] - 0.5).abs() < 1e-9 && (p.shares[1] - 0.5).abs() < 1e-9, "{:?}", p.shares);
        assert!(p.shares[2..].iter().all(|s| *s < 1e-12));
        // The same u part and a w part of ±: after the ensemble mean, one component (w) remains.
        let one: Vec<Vec<f64>> = (0..6).map(|j| mix(1.0, if j % 2 == 0 { 0.5 } else { -0.5 })).collect();
        let p = pca(&one, 1).unwrap();
        assert!((p.shares[0] - 1.0).abs() < 1e-9, "{:?}", p.shares);
        // Its eigen-image is ±w normalized.
        let dot: f64 = p.eigen_images[0].iter().zip(&w).map(|(a, b)| a * b).sum::<f64>() / 16.0;
        assert!((dot.abs() - 1.0).abs() < 1e-9, "{dot}");
        assert!(pca(&one[..1], 1).is_err());
    }

    #[test]
    fn histograms_count_each_level() {
        let levels: Vec<u8> = (0..1000u32).map(|i| (i % 10) as u8 * 25).collect();
        let h = histogram(levels);
        assert_eq!(h.iter().sum::<u64>(), 1000);
        for v in 0..10 {
            assert_eq!(h[v * 25], 100);
        }
        assert_eq!(h[1], 0);
        let g = Gray { size: 4, levels: vec![0, 0, 100, 100, 0, 0, 100, 100, 200, 200, 50, 50, 200, 200, 50, 50] };
        assert_eq!(subsample(&g, 2), vec![0.0, 100.0, 200.0, 50.0]);
    }

    #[test]
    fn a_periodic_texture_has_its_period_and_correlation_length() {
        let size = 64;
        let stripes: Vec<f64> =
            (0..size * size).map(|k| ((k % size) as f64 * std::f64::consts::TAU / 8.0).cos()).collect();
        let s = spectrum(&stripes, size);
        assert!((s.dominant_period_px.unwrap() - 8.0).abs() < 1e-9, "{:?}", s.dominant_period_px);
        assert!((s.autocorrelation[0] - 1.0).abs() < 1e-12);
        // cos(2πr/8) averaged over directions first falls below 1/e before a quarter period.
        let l = s.correlation_length_px.unwrap();
        assert!(l > 0.5 && l < 2.5, "{l}");
        // A flat image has no texture.
        let flat = spectrum(&vec![3.0; size * size], size);
        assert!(flat.dominant_period_px.is_none());
    }
}
