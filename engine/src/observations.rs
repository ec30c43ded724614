//! A capture set's pixels as observations: the linear radiance of every texel in every capture
//! (`Pixels`), in bands of texel rows (`Bands`), so that a set of any size is fitted in bounded
//! memory. Every image is decoded (and rectified) once; when one band holds every texel the
//! values stay in memory, else each image's slice of each band is written to an unlinked scratch
//! file (masked values as NaN) at the band's own offset, and `band` reads one band back.

use std::fs::File;
use std::os::unix::fs::FileExt;
use std::sync::Mutex;

use rayon::prelude::*;

use crate::capture::CaptureSet;
use crate::{Error, Result};

/// The linear radiance of every texel in every capture, observation-major per channel: value of
/// channel c, capture j, texel i (= y·width + x) at `(c·captures + j)·texels + i`; weights (1, or
/// 0 where masked) in the same layout. The layout of the GPU batches (`gpu::fit::Batch` for one
/// channel, `gpu::fit_rgb::RgbBatch` for three).
#[derive(Clone, Debug)]
pub struct Pixels {
    pub width: usize,
    pub height: usize,
    /// 1 (every image gray) or 3.
    pub channels: usize,
    pub captures: usize,
    pub values: Vec<f32>,
    pub weights: Vec<f32>,
}

impl Pixels {
    /// Every image of `set` decoded into linear radiance with its masks, all texels at once.
    pub fn load(set: &CaptureSet) -> Result<Pixels> {
        Bands::load(set, usize::MAX, &|_| {})?.band(0)
    }

    pub fn texels(&self) -> usize {
        self.width * self.height
    }

    /// One channel: the luminance Y (Rec. 709) of colour pixels, masked where any channel is.
    pub fn luminance(&self) -> (Vec<f32>, Vec<f32>) {
        if self.channels == 1 {
            return (self.values.clone(), self.weights.clone());
        }
        let block = self.captures * self.texels();
        let (r, g, b) = (&self.values[..block], &self.values[block..2 * block], &self.values[2 * block..]);
        let y = (0..block).map(|i| 0.2126 * r[i] + 0.7152 * g[i] + 0.0722 * b[i]).collect();
        let w =
            (0..block).map(|i| self.weights[i].min(self.weights[block + i]).min(self.weights[2 * block + i])).collect();
        (y, w)
    }
}

/// Where a decoded image's channel goes: (image, channel, values, weights).
type PlaneSink<'a> = &'a (dyn Fn(usize, usize, &[f32], &[f32]) -> Result<()> + Sync);

/// Bytes of memory one texel takes during a fit, per channel and capture: its value and weight.
const BYTES_PER_SAMPLE: usize = 8;

pub struct Bands {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    pub captures: usize,
    /// Texel rows per band (the last band may have fewer).
    pub rows_per_band: usize,
    store: Store,
}

enum Store {
    Memory(Mutex<Option<Pixels>>),
    Scratch(File),
}

impl Bands {
    /// Decodes every image of `set` once (calling `progress(j)` as image j is done, from several
    /// threads) into bands of texel rows, each band's values and weights within `max_band_bytes`.
    pub fn load(set: &CaptureSet, max_band_bytes: usize, progress: &(dyn Fn(usize) + Sync)) -> Result<Bands> {
        let (width, height, channels) = set.grid()?;
        let grid = (width, height);
        let m = set.manifest.images.len();
        let row_bytes = width
            .checked_mul(channels * m * BYTES_PER_SAMPLE)
            .filter(|_| {
                width.checked_mul(height).is_some_and(|n| n.checked_mul(channels * m * BYTES_PER_SAMPLE).is_some())
            })
            .ok_or_else(|| Error::TooLarge(format!("{width}×{height} texels × {m} captures are too many to count")))?;
        let rows_per_band = (max_band_bytes / row_bytes.max(1)).clamp(1, height);
        let n = width * height;
        let place = |j: usize, write: PlaneSink<'_>| -> Result<()> {
            let plane = set.rectified_plane(j, grid)?;
            for c in 0..channels {
                let src = c.min(plane.channels - 1);
                let values: Vec<f32> = (0..n).map(|i| plane.values[i * plane.channels + src]).collect();
                let weights: Vec<f32> = (0..n).map(|i| plane.weights[i * plane.channels + src]).collect();
                write(j, c, &values, &weights)?;
            }
            progress(j);
            Ok(())
        };
        let store = if rows_per_band >= height {
            let pixels = Mutex::new(Pixels {
                width,
                height,
                channels,
                captures: m,
                values: vec![0.0; channels * m * n],
                weights: vec![0.0; channels * m * n],
            });
            (0..m).into_par_iter().try_for_each(|j| {
                place(j, &|j, c, values, weights| {
                    let mut p = pixels.lock().expect("pixels");
                    let at = (c * m + j) * n;
                    p.values[at..at + n].copy_from_slice(values);
                    p.weights[at..at + n].copy_from_slice(weights);
                    Ok(())
                })
            })?;
            Store::Memory(Mutex::new(Some(pixels.into_inner().expect("pixels"))))
        } else {
            let file = tempfile::tempfile().map_err(|e| Error::io(std::env::temp_dir(), e))?;
            let band_texels = rows_per_band * width;
            (0..m).into_par_iter().try_for_each(|j| {
                place(j, &|j, c, values, weights| {
                    for (b, first) in (0..n).step_by(band_texels).enumerate() {
                        let count = band_texels.min(n - first);
                        let slice: Vec<f32> = (first..first + count)
                            .map(|i| if weights[i] > 0.0 { values[i] } else { f32::NAN })
                            .collect();
                        let offset = 4 * (b * channels * m * band_texels + (c * m + j) * count);
                        file.write_all_at(bytemuck::cast_slice(&slice), offset as u64)
                            .map_err(|e| Error::io(std::env::temp_dir(), e))?;
                    }
                    Ok(())
                })
            })?;
            Store::Scratch(file)
        };
        Ok(Bands { width, height, channels, captures: m, rows_per_band, store })
    }

    pub fn count(&self) -> usize {
        self.height.div_ceil(self.rows_per_band)
    }

    /// The first texel row of band `b`.
    pub fn first_row(&self, b: usize) -> usize {
        b * self.rows_per_band
    }

    /// Band `b`'s pixels (rows `first_row(b)` on, texel i of the band is texel
    /// `first_row(b)·width + i` of the set). An in-memory set is handed over once.
    pub fn band(&self, b: usize) -> Result<Pixels> {
        let rows = self.rows_per_band.min(self.height - self.first_row(b));
        let count = rows * self.width;
        let (c, m) = (self.channels, self.captures);
        match &self.store {
            Store::Memory(p) => p
                .lock()
                .expect("pixels")
                .take()
                .ok_or_else(|| Error::invalid("bands", "the in-memory band was taken already")),
            Store::Scratch(file) => {
                let mut raw = vec![0f32; c * m * count];
                let offset = 4 * b * c * m * self.rows_per_band * self.width;
                file.read_exact_at(bytemuck::cast_slice_mut(&mut raw), offset as u64)
                    .map_err(|e| Error::io(std::env::temp_dir(), e))?;
                let weights = raw.iter().map(|v| if v.is_nan() { 0.0 } else { 1.0 }).collect();
                raw.iter_mut().filter(|v| v.is_nan()).for_each(|v| *v = 0.0);
                Ok(Pixels { width: self.width, height: rows, channels: c, captures: m, values: raw, weights })
            }
        }
    }
}
