//! A capture set's pixels as observations: the linear radiance of every texel in every capture
//! (`Pixels`), in bands of texel rows (`Bands`), so that a set of any size is fitted in bounded
//! memory. Every image is decoded (and rectified) once; when one band holds every texel the
//! values stay in memory, else each image's slice of each band is written to an unlinked scratch
//! file at the band's own offset, and `band` reads one band back.

use std::fs::File;
use std::os::unix::fs::FileExt;
use std::sync::Mutex;

use rayon::prelude::*;

use crate::capture::masks::CaptureMasks;
use crate::capture::radiance::Radiance;
use crate::capture::CaptureSet;
use crate::{Error, Result};

/// The linear radiance of every texel in every capture, observation-major per channel: value of
/// channel c, capture j, texel i (= y·width + x) at `(c·captures + j)·texels + i` — the layout of
/// the GPU batches. A value that is not finite is masked: +∞ where the camera saturated, −∞ where
/// it recorded black, NaN where there is no measurement (outside a rectified view).
///
/// A set with exposure brackets (`capture::bracket`) also carries each value's weight, in the
/// same layout (0 where masked); other sets carry none, and every finite value weighs 1, so that
/// their fits read no weights at all.
#[derive(Clone, Debug)]
pub struct Pixels {
    pub width: usize,
    pub height: usize,
    /// 1 (every image gray) or 3.
    pub channels: usize,
    pub captures: usize,
    pub values: Vec<f32>,
    pub weights: Option<Vec<f32>>,
}

impl Pixels {
    /// Every image of `set` decoded into linear radiance with its masks, all texels at once.
    pub fn load(set: &CaptureSet) -> Result<Pixels> {
        Bands::load(set, usize::MAX, &|_| {})?.band(0)
    }

    pub fn texels(&self) -> usize {
        self.width * self.height
    }

    /// One channel: the luminance Y (Rec. 709) of colour pixels, masked (not finite) where any
    /// channel is (`Channels::Luminance` computes it at load, without this copy).
    pub fn luminance(&self) -> std::borrow::Cow<'_, [f32]> {
        if self.channels == 1 {
            return std::borrow::Cow::Borrowed(&self.values);
        }
        let block = self.captures * self.texels();
        let (r, g, b) = (&self.values[..block], &self.values[block..2 * block], &self.values[2 * block..]);
        // +∞ and −∞ in different channels sum to NaN: masked either way.
        std::borrow::Cow::Owned((0..block).into_par_iter().map(|i| luminance([r[i], g[i], b[i]])).collect())
    }

    /// The weights of `luminance`, where the pixels have weights (`luminance_weight`).
    pub fn luminance_weights(&self) -> Option<std::borrow::Cow<'_, [f32]>> {
        let w = self.weights.as_ref()?;
        if self.channels == 1 {
            return Some(std::borrow::Cow::Borrowed(w));
        }
        let block = self.captures * self.texels();
        let v = &self.values;
        Some(std::borrow::Cow::Owned(
            (0..block)
                .into_par_iter()
                .map(|i| {
                    let at = [i, block + i, 2 * block + i];
                    luminance_weight(at.map(|k| v[k]), at.map(|k| w[k]))
                })
                .collect(),
        ))
    }
}

/// Rec. 709's luminance coefficients: Y = 0.2126 R + 0.7152 G + 0.0722 B.
pub const LUMINANCE: [f32; 3] = [0.2126, 0.7152, 0.0722];

/// The luminance Y of one pixel's (R, G, B) (`LUMINANCE`), summed in that order.
pub fn luminance(rgb: [f32; 3]) -> f32 {
    LUMINANCE[0] * rgb[0] + LUMINANCE[1] * rgb[1] + LUMINANCE[2] * rgb[2]
}

/// The weight of the luminance of three weighted channels: its inverse variance relative to
/// full weight. Under photon noise channel c's variance is ∝ v_c / w_c, so
/// Var(Y) ∝ Σ y_c² v_c / w_c and w_Y = Σ y_c² v_c / Σ (y_c² v_c / w_c) (y_c the coefficients);
/// without signal, the least weight. 0 where a channel is masked.
pub fn luminance_weight(values: [f32; 3], weights: [f32; 3]) -> f32 {
    if values.iter().any(|v| !v.is_finite()) || weights.iter().any(|w| !(*w > 0.0)) {
        return 0.0;
    }
    let a: [f64; 3] = [0, 1, 2].map(|c| f64::from(LUMINANCE[c]).powi(2) * f64::from(values[c]).max(0.0));
    let sum: f64 = a.iter().sum();
    if sum > 0.0 {
        (sum / (0..3).map(|c| a[c] / f64::from(weights[c])).sum::<f64>()) as f32
    } else {
        weights.iter().copied().fold(f32::INFINITY, f32::min)
    }
}

/// Writes a decoded image's kept channels into their places: each channel's values, and their
/// weights where the set has them.
type Fill<'a> = &'a mut dyn FnMut(&mut [&mut [f32]], Option<&mut [&mut [f32]]>);

/// `all` (None: nothing) cut into a place of `n` values for each channel c and image j (at
/// (c·images + j)·n), gathered by image, for each image's task to fill its own.
fn places(all: Option<&mut [f32]>, n: usize, channels: usize, images: usize) -> Vec<Mutex<Vec<&mut [f32]>>> {
    let mut by_image: Vec<Vec<&mut [f32]>> = (0..images).map(|_| Vec::with_capacity(channels)).collect();
    match all {
        Some(all) if n > 0 => {
            for (k, place) in all.chunks_exact_mut(n).enumerate() {
                by_image[k % images].push(place);
            }
        }
        // No texels: each channel's place is empty.
        Some(_) => by_image.iter_mut().for_each(|p| p.extend((0..channels).map(|_| <&mut [f32]>::default()))),
        None => {}
    }
    by_image.into_iter().map(Mutex::new).collect()
}

/// Where a decoded image's channels go: (image, fill), `fill` called once with the image's places.
type PlaneSink<'a> = &'a (dyn Fn(usize, Fill<'_>) -> Result<()> + Sync);

/// An image's channels kept by `keep` written into `out` (one place per kept channel) from its
/// raw values, channel c of raw value r being `value(c, r)`: the same numbers as from its plane
/// (`Radiance::into_plane`), its texels counted by mask on the way.
fn place_raw<T: Copy>(
    raw: &[T],
    channels: usize,
    keep: Channels,
    out: &mut [&mut [f32]],
    value: impl Fn(usize, T) -> f32,
) -> CaptureMasks {
    let mut masks = CaptureMasks { texels: (raw.len() / channels) as u64, ..CaptureMasks::default() };
    match (channels, out) {
        (3, [y]) if keep == Channels::Luminance => {
            for (y, p) in y.iter_mut().zip(raw.chunks_exact(3)) {
                let v = [value(0, p[0]), value(1, p[1]), value(2, p[2])];
                // +∞ and −∞ in different channels sum to NaN: masked either way.
                *y = luminance(v);
                if !y.is_finite() {
                    masks.count(&v);
                }
            }
        }
        (3, [r, g, b]) => {
            for (((r, g), b), p) in r.iter_mut().zip(g.iter_mut()).zip(b.iter_mut()).zip(raw.chunks_exact(3)) {
                let v = [value(0, p[0]), value(1, p[1]), value(2, p[2])];
                (*r, *g, *b) = (v[0], v[1], v[2]);
                // A sum is finite only where every channel is (or it overflows: counted as valid).
                if !(v[0] + v[1] + v[2]).is_finite() {
                    masks.count(&v);
                }
            }
        }
        (1, [first, rest @ ..]) => {
            // A gray image: its value in every kept channel.
            for (o, &r) in first.iter_mut().zip(raw) {
                *o = value(0, r);
                if !o.is_finite() {
                    masks.count(&[*o]);
                }
            }
            for o in rest {
                o.copy_from_slice(first);
            }
        }
        (c, out) => unreachable!("an image of {c} channels kept in {} places", out.len()),
    }
    masks
}

/// The working memory of one band's pixels that `tson fit --band-mib` defaults to, MiB: the
/// 1024² paper sets' luminance in one band.
pub const DEFAULT_BAND_MIB: u64 = 512;

/// Bytes of memory one texel takes in a band, per channel and capture: its value (f32), and its
/// weight (f32) in a set with weights.
const BYTES_PER_SAMPLE: usize = 4;

pub struct Bands {
    pub width: usize,
    /// The texel rows loaded: the set's, or those `load_rows` was asked for.
    pub height: usize,
    /// The set's texel row that is the first loaded (0 unless `load_rows`).
    pub row_offset: usize,
    /// The set's texel rows.
    pub set_height: usize,
    pub channels: usize,
    pub captures: usize,
    /// Texel rows per band (the last band may have fewer).
    pub rows_per_band: usize,
    /// The bytes of raw pixel data decoded.
    pub decoded_bytes: u64,
    /// Each capture's texels by mask, counted over the rows loaded.
    pub masks: Vec<CaptureMasks>,
    store: Store,
}

enum Store {
    Memory(Mutex<Option<Pixels>>),
    /// The values, and the weights where the set has them.
    Scratch(File, Option<File>),
}

/// Which channels a load keeps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Channels {
    /// As the images have them: 1 where every image is gray, else 3.
    AsStored,
    /// The luminance Y (Rec. 709) alone, computed as each image is decoded: what a grey fit and
    /// the analyses read, in a third of the memory.
    Luminance,
}

impl Bands {
    /// Decodes every image of `set` once (calling `progress(j)` as image j is done, from several
    /// threads) into bands of texel rows, each band's values within `max_band_bytes`.
    pub fn load(set: &CaptureSet, max_band_bytes: usize, progress: &(dyn Fn(usize) + Sync)) -> Result<Bands> {
        Bands::load_channels(set, Channels::AsStored, max_band_bytes, progress)
    }

    /// `load`, keeping `keep`.
    pub fn load_channels(
        set: &CaptureSet,
        keep: Channels,
        max_band_bytes: usize,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Bands> {
        let (_, height, _) = set.grid()?;
        Bands::load_rows(set, keep, 0..height, max_band_bytes, progress)
    }

    /// `load_channels` of the texel rows `rows` of the set alone (a band fitted on its own, by one
    /// task of a distributed fit): `height` is then the rows', and `row_offset` their first.
    pub fn load_rows(
        set: &CaptureSet,
        keep: Channels,
        rows: std::ops::Range<usize>,
        max_band_bytes: usize,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Bands> {
        let (width, set_height, stored) = set.grid()?;
        if rows.start >= rows.end || rows.end > set_height {
            return Err(Error::invalid(
                "rows",
                format!("{}..{} is not a range of the set's {set_height} texel rows", rows.start, rows.end),
            ));
        }
        let height = rows.len();
        let channels = if keep == Channels::Luminance { 1 } else { stored };
        let m = set.manifest.images.len();
        let weighted = set.has_weights();
        let sample_bytes = BYTES_PER_SAMPLE * if weighted { 2 } else { 1 };
        let row_bytes = width
            .checked_mul(channels * m * sample_bytes)
            .filter(|_| width.checked_mul(height).is_some_and(|n| n.checked_mul(channels * m * sample_bytes).is_some()))
            .ok_or_else(|| Error::TooLarge(format!("{width}×{height} texels × {m} captures are too many to count")))?;
        let rows_per_band = (max_band_bytes / row_bytes.max(1)).clamp(1, height);
        let n = width * height;
        let decoded = std::sync::atomic::AtomicU64::new(0);
        let masks = Mutex::new(vec![CaptureMasks::default(); m]);
        let place = |j: usize, write: PlaneSink<'_>| -> Result<()> {
            // Image j written by `fill` into its places, which counts its masks.
            let place_straight = |j: usize, raw_bytes: u64, fill: &mut dyn FnMut(&mut [&mut [f32]]) -> CaptureMasks| {
                decoded.fetch_add(raw_bytes, std::sync::atomic::Ordering::Relaxed);
                let mut counted = CaptureMasks::default();
                write(j, &mut |out, _| counted = fill(out))?;
                masks.lock().expect("masks")[j] = counted;
                progress(j);
                Ok::<(), Error>(())
            };
            let plane = match set.rectified_rows(j, (width, set_height), rows.clone())? {
                // Without weights, straight from the raw values (through their tables).
                Radiance::Tabled(t) if !weighted => {
                    let value = |c: usize, r: u16| t.tables[c][r as usize];
                    place_straight(j, t.raw_bytes, &mut |out| place_raw(&t.raw, t.channels, keep, out, value))?;
                    return Ok(());
                }
                Radiance::Floats(f) if !weighted => {
                    let value = |c: usize, r: f32| f.value(c, r);
                    place_straight(j, f.raw_bytes, &mut |out| place_raw(&f.raw, f.channels, keep, out, value))?;
                    return Ok(());
                }
                other => other.into_plane(),
            };
            decoded.fetch_add(plane.raw_bytes, std::sync::atomic::Ordering::Relaxed);
            masks.lock().expect("masks")[j] = CaptureMasks::of(&plane.values, plane.channels);
            let pc = plane.channels;
            let rows_values = &plane.values[..];
            // In a set with weights every image has them: 1 where an image's own value is valid.
            let weights: Option<Vec<f32>> = weighted.then(|| match &plane.weights {
                Some(w) => rows_values.iter().zip(w).map(|(v, w)| if v.is_finite() { *w } else { 0.0 }).collect(),
                None => rows_values.iter().map(|v| if v.is_finite() { 1.0 } else { 0.0 }).collect(),
            });
            // Each channel written straight into its place: the luminance computed there, or the
            // channel taken out of the interleaved pixels.
            write(j, &mut |out, w_out| {
                if keep == Channels::Luminance && pc == 3 {
                    // +∞ and −∞ in different channels sum to NaN: masked either way.
                    for (y, p) in out[0].iter_mut().zip(rows_values.chunks_exact(3)) {
                        *y = luminance([p[0], p[1], p[2]]);
                    }
                    if let (Some(wy), Some(w)) = (w_out, &weights) {
                        for ((wy, p), w) in wy[0].iter_mut().zip(rows_values.chunks_exact(3)).zip(w.chunks_exact(3)) {
                            *wy = luminance_weight([p[0], p[1], p[2]], [w[0], w[1], w[2]]);
                        }
                    }
                    return;
                }
                let channel = |c: usize, from: &[f32], to: &mut [f32]| {
                    for (t, p) in to.iter_mut().zip(from.chunks_exact(pc)) {
                        *t = p[c % pc];
                    }
                };
                for (c, to) in out.iter_mut().enumerate() {
                    channel(c, rows_values, to);
                }
                if let (Some(w_out), Some(w)) = (w_out, &weights) {
                    for (c, to) in w_out.iter_mut().enumerate() {
                        channel(c, w, to);
                    }
                }
            })?;
            progress(j);
            Ok(())
        };
        let store = if rows_per_band >= height {
            let mut values = vec![0.0; channels * m * n];
            let mut weights = weighted.then(|| vec![0.0; channels * m * n]);
            {
                // Channel c of image j is the place c·m + j, filled by that image's task alone.
                let value_places = places(Some(&mut values), n, channels, m);
                let weight_places = places(weights.as_deref_mut(), n, channels, m);
                (0..m).into_par_iter().try_for_each(|j| {
                    place(j, &|j, fill| {
                        let mut v = value_places[j].lock().expect("a place");
                        let mut w = weight_places[j].lock().expect("a place");
                        fill(&mut v, weighted.then_some(&mut w[..]));
                        Ok(())
                    })
                })?;
            }
            Store::Memory(Mutex::new(Some(Pixels { width, height, channels, captures: m, values, weights })))
        } else {
            let scratch = || tempfile::tempfile().map_err(|e| Error::io(std::env::temp_dir(), e));
            let file = scratch()?;
            let weight_file = if weighted { Some(scratch()?) } else { None };
            let band_texels = rows_per_band * width;
            (0..m).into_par_iter().try_for_each(|j| {
                place(j, &|j, fill| {
                    // The image's channels filled in buffers of their own, then written at each
                    // band's offsets.
                    let mut values = vec![0f32; channels * n];
                    let mut weights = weighted.then(|| vec![0f32; channels * n]);
                    {
                        let mut v: Vec<&mut [f32]> = values.chunks_exact_mut(n).collect();
                        let mut w: Option<Vec<&mut [f32]>> = weights.as_mut().map(|w| w.chunks_exact_mut(n).collect());
                        fill(&mut v, w.as_deref_mut());
                    }
                    for c in 0..channels {
                        let values = &values[c * n..(c + 1) * n];
                        let weights = weights.as_ref().map(|w| &w[c * n..(c + 1) * n]);
                        for (b, first) in (0..n).step_by(band_texels).enumerate() {
                            let count = band_texels.min(n - first);
                            let offset = 4 * (b * channels * m * band_texels + (c * m + j) * count);
                            let pairs = [(Some(&file), Some(values)), (weight_file.as_ref(), weights)];
                            for (f, v) in pairs.into_iter().filter_map(|(f, v)| f.zip(v)) {
                                f.write_all_at(bytemuck::cast_slice(&v[first..first + count]), offset as u64)
                                    .map_err(|e| Error::io(std::env::temp_dir(), e))?;
                            }
                        }
                    }
                    Ok(())
                })
            })?;
            Store::Scratch(file, weight_file)
        };
        let decoded_bytes = decoded.into_inner();
        let masks = masks.into_inner().expect("masks");
        Ok(Bands {
            width,
            height,
            row_offset: rows.start,
            set_height,
            channels,
            captures: m,
            rows_per_band,
            decoded_bytes,
            masks,
            store,
        })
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
            Store::Scratch(file, weight_file) => {
                let offset = 4 * b * c * m * self.rows_per_band * self.width;
                let read = |f: &File| -> Result<Vec<f32>> {
                    let mut raw = vec![0f32; c * m * count];
                    f.read_exact_at(bytemuck::cast_slice_mut(&mut raw), offset as u64)
                        .map_err(|e| Error::io(std::env::temp_dir(), e))?;
                    Ok(raw)
                };
                let weights = weight_file.as_ref().map(read).transpose()?;
                Ok(Pixels { width: self.width, height: rows, channels: c, captures: m, values: read(file)?, weights })
            }
        }
    }
}
