//! How a batch's data lie on the device: each fit's values (and weights) in quads of four rows,
//! observation-major (`codegen::quads`), copied and checked on all cores straight into the mapped
//! upload buffer; the observation constants of the loop passes; and the per-fit constants of
//! near-field batches. Read by the generated loads and passes (`codegen`), bound by `batch`.

use rayon::prelude::*;

use super::codegen::{quads, MASKED};
use super::Batch;
use crate::fit::Design;
use crate::gpu::{write_rows, Filled, GpuContext, MappedRow};

/// Fit-major values of one channel (fit i at `[i·m, (i+1)·m)`) in observation-major order.
pub fn observation_major(values: &[f32], m: usize) -> Vec<f32> {
    observation_major_channels(values, m, 1)
}

/// A fit-major array (`Order::FitMajor`: fit i's `channels × m` values in a row, observation-major
/// within it) in the batches' observation-major layout: channel c's observation j of every fit in
/// row c·m + j.
pub fn observation_major_channels(values: &[f32], m: usize, channels: usize) -> Vec<f32> {
    let rows = m * channels;
    let mut out = vec![0f32; values.len()];
    if rows == 0 || values.is_empty() {
        return out;
    }
    debug_assert_eq!(values.len() % rows, 0, "whole fits of {rows} values");
    let n = values.len() / rows;
    if n == 0 {
        return out;
    }
    let order = Order::FitMajor { rows, channels };
    // A task reorders a block of FITS whole fits: it reads them as one contiguous run that stays
    // in cache and writes one full-cache-line run into each target row, so memory is crossed once.
    const FITS: usize = 256;
    let mut blocks: Vec<Vec<&mut [f32]>> = (0..n.div_ceil(FITS)).map(|_| Vec::with_capacity(rows)).collect();
    for target in out.chunks_mut(n) {
        for (block, piece) in blocks.iter_mut().zip(target.chunks_mut(FITS)) {
            block.push(piece);
        }
    }
    blocks.into_par_iter().enumerate().for_each(|(b, mut pieces)| {
        let source = &values[b * FITS * rows..((b + 1) * FITS).min(n) * rows];
        for (r, piece) in pieces.iter_mut().enumerate() {
            let within = order.at(r, 0, n);
            for (t, fit) in piece.iter_mut().zip(source.chunks_exact(rows)) {
                *t = fit[within];
            }
        }
    });
    out
}

/// How a batch's array lies: `rows` rows (observations, or channel c's observation j as row
/// c·m + j) of `n` fits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Order {
    /// Row r of every fit together: fit i's row r at r·n + i (a Fortran-ordered NumPy array).
    ObservationMajor,
    /// Each fit's rows together, observation-major within them and the channels interleaved:
    /// fit i's observation j of channel c at i·rows + j·channels + c (a C-ordered NumPy array
    /// of shape (n, m) or (n, m, channels)), read where it lies by the uploads.
    FitMajor { rows: usize, channels: usize },
}

impl Order {
    /// Where row r of fit `col` lies in an array of `n` fits in this order.
    pub fn at(self, r: usize, col: usize, n: usize) -> usize {
        let (base, stride) = self.row(r, n);
        base + col * stride
    }

    /// Refuses an order that is not of fits of `m` observations of `channels` channels.
    pub fn check(self, m: usize, channels: usize) -> crate::Result<()> {
        match self {
            Order::FitMajor { rows, channels: c } if (rows, c) != (m * channels, channels) => Err(crate::Error::invalid(
                "order",
                format!("fit-major rows of {rows} values in {c} channel(s); the batch has {m} observations × {channels}"),
            )),
            _ => Ok(()),
        }
    }

    /// Row r of an array of `n` fits: fit `col`'s value at base + col · stride.
    fn row(self, r: usize, n: usize) -> (usize, usize) {
        match self {
            Order::ObservationMajor => (r * n, 1),
            Order::FitMajor { rows, channels } => {
                let m = rows / channels;
                ((r % m) * channels + r / m, rows)
            }
        }
    }
}

/// Where a batch's data come from: an array of rows of `n` values (a row an observation, or a
/// channel's observation) laid out in `order`, the batch's fits a subset of its columns or all of
/// them, and what makes an observation masked.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Source<'a> {
    pub values: &'a [f32],
    pub weights: Option<&'a [f32]>,
    /// Values per row.
    pub n: usize,
    pub order: Order,
    /// The fits as columns of the array, in order; None: every column.
    pub subset: Option<&'a [u32]>,
    /// A value that is not finite is a masked observation (a capture set's saturated, black or
    /// missing pixel), not an invalid fit.
    pub masked_nonfinite: bool,
}

impl<'a> Source<'a> {
    /// A batch as it is: every fit, weights as given.
    pub fn of(batch: &Batch<'a>) -> Source<'a> {
        Source {
            values: batch.values,
            weights: batch.weights,
            n: batch.n_fits,
            order: Order::ObservationMajor,
            subset: None,
            masked_nonfinite: false,
        }
    }

    /// Where row r of column `col` lies in the array.
    pub fn at(&self, r: usize, col: usize) -> usize {
        self.order.at(r, col, self.n)
    }

    /// The fits of the batch.
    pub fn fits(&self) -> usize {
        self.subset.map_or(self.n, <[u32]>::len)
    }

    /// Fit k's column of the array.
    pub fn column(&self, k: usize) -> usize {
        self.subset.map_or(k, |s| s[k] as usize)
    }

    /// The weight of the value at `idx`.
    pub fn weight(&self, idx: usize) -> f32 {
        match self.weights {
            Some(w) => w[idx],
            None if self.masked_nonfinite && !self.values[idx].is_finite() => 0.0,
            None => 1.0,
        }
    }

    /// Row r's values of fits `first + fits` into `out`.
    fn gather(
        &self,
        r: usize,
        first: usize,
        fits: std::ops::Range<usize>,
        out: &mut [f32],
        map: impl Fn(usize, f32) -> f32,
    ) {
        let (base, stride) = self.order.row(r, self.n);
        for (o, k) in out.iter_mut().zip(first + fits.start..first + fits.end) {
            let idx = base + self.column(k) * stride;
            *o = map(idx, self.values[idx]);
        }
    }
}

/// The fits of an array (`rows` rows of `n`, in `order`) with every value finite, and the others.
pub(crate) fn partition_by_masks(values: &[f32], n: usize, rows: usize, order: Order) -> (Vec<u32>, Vec<u32>) {
    let mut whole = vec![true; n];
    whole.par_chunks_mut(1 << 14).enumerate().for_each(|(c, chunk)| {
        let first = c << 14;
        match order {
            Order::ObservationMajor => {
                for r in 0..rows {
                    let row = &values[r * n + first..r * n + first + chunk.len()];
                    for (w, v) in chunk.iter_mut().zip(row) {
                        *w &= v.is_finite();
                    }
                }
            }
            Order::FitMajor { .. } => {
                for (k, w) in chunk.iter_mut().enumerate() {
                    let fit = first + k;
                    // A fold, not `all`: it vectorizes.
                    *w = values[fit * rows..(fit + 1) * rows].iter().fold(true, |a, v| a & v.is_finite());
                }
            }
        }
    });
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for (i, &w) in whole.iter().enumerate() {
        if w {
            a.push(i as u32)
        } else {
            b.push(i as u32)
        }
    }
    (a, b)
}

/// Fits an array (`rows` rows of `n_fits`, in `order`) in which a value that is not finite is a
/// masked observation, in two pieces that `fit` runs (each fit with its own design where
/// `designs` is given): the fits with every value valid, as an array without masks (the kernel
/// without weights, its literal sums), then the others; the results come back in order. An
/// array with no masked fit, or with every fit masked, runs in one piece without the gather.
/// Both pieces' tiles share one pool of upload buffers (`GpuContext::recycling`).
pub(crate) fn fit_in_mask_pieces<R>(
    ctx: &GpuContext,
    values: &[f32],
    n_fits: usize,
    rows: usize,
    order: Order,
    designs: Option<FitDesigns<'_>>,
    fit: impl Fn(&Source<'_>, Option<FitDesigns<'_>>) -> crate::Result<Vec<R>>,
) -> crate::Result<Vec<R>> {
    let (whole, masked) =
        crate::stages::time("fit: partition by masks", || partition_by_masks(values, n_fits, rows, order));
    let all = |masked_nonfinite| Source { values, weights: None, n: n_fits, order, subset: None, masked_nonfinite };
    if whole.is_empty() || masked.is_empty() {
        return fit(&all(!masked.is_empty()), designs);
    }
    let mut pieces = Vec::with_capacity(2);
    let recycling = ctx.recycling();
    for (subset, masked_nonfinite) in [(&whole, false), (&masked, true)] {
        let source = Source { subset: Some(subset), ..all(masked_nonfinite) };
        let own = |k: usize| designs.expect("given")(source.column(k));
        pieces.push(fit(&source, designs.map(|_| &own as FitDesigns<'_>))?.into_iter().zip(subset.iter().copied()));
    }
    // The pool freed before the merge takes its memory.
    drop(recycling);
    // Both pieces are in the fits' order: merged, each result moved once.
    let (mut of_whole, mut of_masked) = (pieces.remove(0).peekable(), pieces.remove(0).peekable());
    let mut results = Vec::with_capacity(n_fits);
    for i in 0..n_fits as u32 {
        let from = if of_whole.peek().is_some_and(|(_, k)| *k == i) { &mut of_whole } else { &mut of_masked };
        let (r, k) = from.next().expect("every fit is in one piece");
        debug_assert_eq!(k, i);
        results.push(r);
    }
    Ok(results)
}

/// Per fit of `first .. first + count`: the number of valid observations, or None if a value or
/// weight is invalid (as `fit::Data::n_valid`).
pub(crate) fn check_fits(source: &Source<'_>, m: usize, first: usize, count: usize) -> Vec<Option<usize>> {
    let mut checks = vec![Some(0usize); count];
    checks.par_chunks_mut(4096).enumerate().for_each(|(c, chunk)| {
        let first = first + c * 4096;
        for j in 0..m {
            for (o, check) in chunk.iter_mut().enumerate() {
                let idx = source.at(j, source.column(first + o));
                let w = source.weight(idx);
                let y = source.values[idx];
                *check = match *check {
                    Some(_) if !w.is_finite() || w < 0.0 || (w > 0.0 && !y.is_finite()) => None,
                    Some(k) if w > 0.0 => Some(k + 1),
                    other => other,
                };
            }
        }
    });
    checks
}

/// Per fit of `first .. first + count`, the power of two its values are divided by
/// (`fit::data_scale`).
pub(crate) fn fit_scales(source: &Source<'_>, m: usize, first: usize, count: usize) -> Vec<f64> {
    let mut largest = vec![0f64; count];
    largest.par_chunks_mut(4096).enumerate().for_each(|(c, chunk)| {
        let first = first + c * 4096;
        for j in 0..m {
            for (o, l) in chunk.iter_mut().enumerate() {
                let idx = source.at(j, source.column(first + o));
                let (y, w) = (source.values[idx], source.weight(idx));
                if w > 0.0 && y.is_finite() {
                    *l = l.max(y.abs() as f64);
                }
            }
        }
    });
    largest.into_iter().map(crate::fit::scale_for).collect()
}

/// The magnitudes of no values: the identity of `combined`.
const NO_VALUES: (u32, u32) = (0, u32::MAX);

/// The magnitudes of `values` as two integers, on the bits of |v| (which order as the values
/// do): the largest, and the smallest nonzero one less one (zero wraps to u32::MAX, out of the
/// minimum's way). Two reductions the compiler vectorizes, where a test per value does not.
fn magnitudes(values: &[f32]) -> (u32, u32) {
    values.iter().fold(NO_VALUES, |(largest, smallest), v| {
        let bits = v.to_bits() & 0x7fff_ffff;
        (largest.max(bits), smallest.min(bits.wrapping_sub(1)))
    })
}

/// The magnitudes of two sets of values together.
fn combined(a: (u32, u32), b: (u32, u32)) -> (u32, u32) {
    (a.0.max(b.0), a.1.min(b.1))
}

/// Whether values of these `magnitudes` can be fitted as they are: every one finite, and zero or
/// within [2⁻²⁰, 2²⁰] (`fit::data_scale` leaves them unscaled).
fn plain_magnitudes((largest, smallest): (u32, u32)) -> bool {
    let (low, high) = ((1.0f32 / 1_048_576.0).to_bits(), 1_048_576f32.to_bits());
    largest <= high && (smallest == u32::MAX || smallest + 1 >= low)
}

/// Observation constants for the loop passes, the design's factor f folded in (as `pass` does):
/// [f·gain, θa², f·c, f·e] and [f·ir, 0, 0, 0].
pub(crate) fn observation_buffer(design: &Design) -> Vec<[f32; 4]> {
    design
        .geometry
        .iter()
        .zip(&design.factor)
        .flat_map(|(g, &f)| {
            [
                [f * g.ts.gain, g.ts.theta_a2, f * g.on.c, f * g.on.e].map(|x| x as f32),
                [(f * g.on.ir) as f32, 0.0, 0.0, 0.0],
            ]
        })
        .collect()
}

/// Each fit's own design, for batches whose fits see different directions (near-field capture
/// sets): fit i's design (same length, form and interreflection as the batch's).
pub type FitDesigns<'a> = &'a (dyn Fn(usize) -> Design + Sync);

/// The per-fit observation constants of fits `first .. first + count`, in the kernel's layout
/// (observation-major: vector `2·(j·count + i) + half`).
pub(crate) fn upload_designs<'c>(
    ctx: &'c GpuContext,
    designs: FitDesigns<'_>,
    m: usize,
    first: usize,
    count: usize,
) -> Filled<'c> {
    let per_fit: Vec<Vec<[f32; 4]>> =
        (first..first + count).into_par_iter().map(|i| observation_buffer(&designs(i))).collect();
    ctx.buffer_filled("fit observations per fit", (count * m * 2 * 16) as u64, wgpu::BufferUsages::STORAGE, |view| {
        let mut row = vec![[0f32; 4]; 2 * count];
        for j in 0..m {
            for (i, obs) in per_fit.iter().enumerate() {
                row[2 * i] = obs[2 * j];
                row[2 * i + 1] = obs[2 * j + 1];
            }
            let at = j * count * 32..(j + 1) * count * 32;
            view.slice(at).copy_from_slice(bytemuck::cast_slice(&row));
        }
    })
}

/// Bound as the weights where a batch has none (the kernel then reads none): one quad.
pub(crate) fn unit_weights(ctx: &GpuContext) -> wgpu::Buffer {
    ctx.buffer_with("fit unit weights", bytemuck::cast_slice(&[1f32; 4]), wgpu::BufferUsages::STORAGE)
}

/// Fits per piece of a quad that one thread interleaves (4 rows of it fit in L1).
const PIECE: usize = 1024;

/// Fills a tile's K mapped buffers (`count` fits, `rows` rows each) in quads on all cores, a piece
/// of fits at a time through every quad (so that a piece's values, read row by row, stay in cache
/// whichever way the source lies): `row(r, fits, outs, acc)` writes row r's K arrays of the
/// tile's fits `fits` (values, and weights where K = 2) and notes what it finds in the piece's
/// `acc`, made by `piece(len)`. Returns each piece's `acc`, in order (a piece is `PIECE` fits).
fn write_quads<T: Send, const K: usize>(
    views: [&mut wgpu::BufferViewMut; K],
    count: usize,
    rows: usize,
    row: impl Fn(usize, std::ops::Range<usize>, [&mut [f32]; K], &mut T) + Sync,
    piece: impl Fn(usize) -> T + Sync + Send,
) -> Vec<T> {
    let (starts, pieces) = pieces_of(views, count, rows);
    starts
        .into_par_iter()
        .zip(pieces)
        .map(|(start, buffers)| {
            let len = PIECE.min(count - start);
            let mut acc = piece(len);
            let mut outs: [std::vec::IntoIter<MappedRow>; K] = buffers.map(Vec::into_iter);
            for q in 0..quads(rows) {
                let mut four = [[[0f32; PIECE]; 4]; K];
                for r in (0..4).filter(|r| 4 * q + r < rows) {
                    let arrays: [&mut [f32]; K] = {
                        let mut it = four.iter_mut().map(|f| &mut f[r][..len]);
                        std::array::from_fn(|_| it.next().expect("K arrays"))
                    };
                    row(4 * q + r, start..start + len, arrays, &mut acc);
                }
                for (b, out) in outs.iter_mut().enumerate() {
                    let MappedRow(mut out) = out.next().expect("a row per quad");
                    let f = &four[b];
                    let mut quad = [[0f32; 4]; PIECE];
                    for (i, v) in quad[..len].iter_mut().enumerate() {
                        *v = [f[0][i], f[1][i], f[2][i], f[3][i]];
                    }
                    out.copy_from_slice(bytemuck::cast_slice(&quad[..len]));
                }
            }
            acc
        })
        .collect()
}

/// The first fit of each piece of a tile of `count` fits, and per piece, per buffer, its slice of
/// every quad row (`rows` rows).
#[allow(clippy::type_complexity)]
fn pieces_of<'v, const K: usize>(
    views: [&'v mut wgpu::BufferViewMut; K],
    count: usize,
    rows: usize,
) -> (Vec<usize>, Vec<[Vec<MappedRow<'v>>; K]>) {
    let starts: Vec<usize> = (0..count).step_by(PIECE).collect();
    let mut pieces: Vec<[Vec<MappedRow>; K]> =
        starts.iter().map(|_| std::array::from_fn(|_| Vec::with_capacity(quads(rows)))).collect();
    for (b, view) in views.into_iter().enumerate() {
        for MappedRow(mut rest) in write_rows(view, count * 16, quads(rows)) {
            for (p, &start) in starts.iter().enumerate() {
                let len = PIECE.min(count - start);
                let (piece, tail) = rest.split_at(len * 16);
                pieces[p][b].push(MappedRow(piece));
                rest = tail;
            }
        }
    }
    (starts, pieces)
}

/// `write_quads` of the values as they are, for fits `first .. first + count` that lie
/// fit-major in one channel (a C-ordered (n, m) array): a fit's quad q is four contiguous values
/// of its row, copied as one, where the general path gathers them value by value. Returns the
/// values' magnitudes.
fn write_fit_major_quads(
    view: &mut wgpu::BufferViewMut,
    values: &[f32],
    rows: usize,
    first: usize,
    count: usize,
) -> (u32, u32) {
    let (starts, pieces) = pieces_of([view], count, rows);
    starts
        .into_par_iter()
        .zip(pieces)
        .map(|(start, [quad_rows])| {
            let len = PIECE.min(count - start);
            // Each fit's row read once, in order, into the piece's quads.
            let n_quads = quads(rows);
            let mut piece = vec![[0f32; 4]; n_quads * len];
            for k in 0..len {
                let row = &values[(first + start + k) * rows..][..rows];
                for (q, four) in row.chunks(4).enumerate() {
                    piece[q * len + k][..four.len()].copy_from_slice(four);
                }
            }
            let written: &[f32] = bytemuck::cast_slice(&piece);
            let range = magnitudes(written);
            for (q, MappedRow(mut out)) in quad_rows.into_iter().enumerate() {
                out.copy_from_slice(bytemuck::cast_slice(&piece[q * len..(q + 1) * len]));
            }
            range
        })
        .reduce(|| NO_VALUES, combined)
}

/// The fits `first .. first + count` of `source` (`rows` rows), uploaded as they are (in quads)
/// on all cores, each piece checked as it is copied: the buffer if every value is plain
/// (`plain_magnitudes`), else None.
pub(crate) fn upload_plain<'c>(
    ctx: &'c GpuContext,
    label: &str,
    source: &Source<'_>,
    rows: usize,
    first: usize,
    count: usize,
) -> Option<Filled<'c>> {
    let mut range = NO_VALUES;
    let n = source.n;
    let buffer = ctx.buffer_filled(label, (count * quads(rows) * 16) as u64, wgpu::BufferUsages::STORAGE, |view| {
        if source.subset.is_none() && source.order == (Order::FitMajor { rows, channels: 1 }) {
            range = write_fit_major_quads(view, source.values, rows, first, count);
            return;
        }
        range = write_quads(
            [view],
            count,
            rows,
            |r, fits, [out], range| {
                match (source.subset, source.order) {
                    (None, Order::ObservationMajor) => {
                        out.copy_from_slice(&source.values[r * n + first + fits.start..r * n + first + fits.end])
                    }
                    _ => source.gather(r, first, fits, out, |_, v| v),
                }
                *range = combined(*range, magnitudes(out));
            },
            |_| NO_VALUES,
        )
        .into_iter()
        .fold(NO_VALUES, combined);
    });
    plain_magnitudes(range).then_some(buffer)
}

/// The fits `first .. first + count` of a source whose masked observations are its values that
/// are not finite (a capture set's), with no weights given, as the kernel that reads the masks
/// from the values takes them (`Weighting::Masked`): in one pass on all cores, masked values
/// written as `codegen::MASKED`, each fit's valid observations counted and the other values'
/// magnitudes checked on the way. The buffer and each fit's count if every valid value is plain
/// (`plain_magnitudes`), else None.
pub(crate) fn upload_masked<'c>(
    ctx: &'c GpuContext,
    source: &Source<'_>,
    rows: usize,
    first: usize,
    count: usize,
) -> Option<(Filled<'c>, Vec<Option<usize>>)> {
    debug_assert!(source.masked_nonfinite && source.weights.is_none());
    let mut pieces = Vec::new();
    let size = (count * quads(rows) * 16) as u64;
    let values = ctx.buffer_filled("fit values", size, wgpu::BufferUsages::STORAGE, |view| {
        pieces = write_quads(
            [view],
            count,
            rows,
            |r, fits, [out], (range, valid): &mut ((u32, u32), Vec<u32>)| {
                source.gather(r, first, fits, out, |_, v| v);
                // The magnitudes of the valid values (a masked one counts as 0, which they skip).
                let (mut largest, mut smallest) = *range;
                for (o, n) in out.iter_mut().zip(valid.iter_mut()) {
                    let finite = o.is_finite();
                    let bits = if finite { o.to_bits() & 0x7fff_ffff } else { 0 };
                    (largest, smallest) = (largest.max(bits), smallest.min(bits.wrapping_sub(1)));
                    *n += u32::from(finite);
                    *o = if finite { *o } else { MASKED };
                }
                *range = (largest, smallest);
            },
            |len| (NO_VALUES, vec![0u32; len]),
        );
    });
    let range = pieces.iter().fold(NO_VALUES, |a, (b, _)| combined(a, *b));
    let checks = pieces.into_iter().flat_map(|(_, valid)| valid).map(|n| Some(n as usize)).collect();
    plain_magnitudes(range).then_some((values, checks))
}

/// Per fit, what `upload_masks_as_weights` counted: the valid values of each channel, and the
/// observations with every channel valid.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct MaskCounts {
    pub per_channel: [u32; 3],
    pub complete: u32,
}

/// What a piece of a tile's masked colour upload counts, per fit: the valid values of each
/// channel, and the observations masked in some channel (fit k's observation j at k·m + j).
struct MaskPiece {
    counts: Vec<MaskCounts>,
    incomplete: Vec<bool>,
    /// The largest magnitude of a valid value, as its bits (0 for none).
    largest: u32,
}

impl MaskPiece {
    fn new(len: usize, m: usize) -> MaskPiece {
        MaskPiece { counts: vec![MaskCounts::default(); len], incomplete: vec![false; len * m], largest: 0 }
    }

    /// Notes value `o` of fit k's channel c, observation j (of `m`); whether it is valid.
    fn note(&mut self, k: usize, c: usize, j: usize, m: usize, o: f32) -> bool {
        let finite = o.is_finite();
        self.counts[k].per_channel[c] += u32::from(finite);
        self.incomplete[k * m + j] |= !finite;
        finite
    }

    /// Each fit's counts, in order.
    fn counts(pieces: Vec<MaskPiece>, m: usize) -> Vec<MaskCounts> {
        pieces
            .into_iter()
            .flat_map(|MaskPiece { mut counts, incomplete, .. }| {
                for (k, n) in counts.iter_mut().enumerate() {
                    n.complete = incomplete[k * m..(k + 1) * m].iter().filter(|&&i| !i).count() as u32;
                }
                counts
            })
            .collect()
    }
}

/// The fits `first .. first + count` of a source of `channels` (≤ 3) × `m` rows whose masked
/// observations are its values that are not finite, with no weights given, as the colour kernel
/// that reads the masks from the values takes them (`Weighting::Masked`): in one pass on all
/// cores, masked values written as `codegen::MASKED`, each fit's valid values counted and the
/// largest magnitude found on the way. The buffer and the counts if no valid value is as large as
/// 2²⁰ allows (the colour kernel fits values unscaled, so only a large one could be taken for
/// `MASKED`; small ones need no scaling either), else None.
pub(crate) fn upload_masked_channels<'c>(
    ctx: &'c GpuContext,
    source: &Source<'_>,
    m: usize,
    channels: usize,
    first: usize,
    count: usize,
) -> Option<(Filled<'c>, Vec<MaskCounts>)> {
    debug_assert!(source.masked_nonfinite && source.weights.is_none() && channels <= 3);
    let rows = channels * m;
    let size = (count * quads(rows) * 16) as u64;
    let mut pieces = Vec::new();
    let values = ctx.buffer_filled("fit values", size, wgpu::BufferUsages::STORAGE, |values| {
        pieces = write_quads(
            [values],
            count,
            rows,
            |r, fits, [out], piece: &mut MaskPiece| {
                let (c, j) = (r / m, r % m);
                source.gather(r, first, fits, out, |_, v| v);
                let mut largest = piece.largest;
                for (k, o) in out.iter_mut().enumerate() {
                    let finite = piece.note(k, c, j, m, *o);
                    largest = largest.max(if finite { o.to_bits() & 0x7fff_ffff } else { 0 });
                    *o = if finite { *o } else { MASKED };
                }
                piece.largest = largest;
            },
            |len| MaskPiece::new(len, m),
        );
    });
    let largest = pieces.iter().map(|p| p.largest).max().unwrap_or(0);
    unscaled_values_carry_masks(largest).then(|| (values, MaskPiece::counts(pieces, m)))
}

/// Whether values uploaded unscaled, the largest magnitude's bits `largest`, leave `MASKED`
/// unmistakable: none is above 2²⁰ (however small, a value is not near −2¹²⁶).
fn unscaled_values_carry_masks(largest: u32) -> bool {
    largest <= 1_048_576f32.to_bits()
}

/// The fits `first .. first + count` of a source of `channels` (≤ 3) × `m` rows whose masked
/// observations are its values that are not finite, with no weights given, as a kernel with a
/// weights' buffer takes them (the colour kernel, which fits values as they are, where the values
/// cannot carry the masks): the values (masked ones as 0) and their 0/1 weights written into both
/// buffers in one pass on all cores, each fit's valid values counted on the way.
pub(crate) fn upload_masks_as_weights<'c>(
    ctx: &'c GpuContext,
    source: &Source<'_>,
    m: usize,
    channels: usize,
    first: usize,
    count: usize,
) -> (Filled<'c>, Filled<'c>, Vec<MaskCounts>) {
    debug_assert!(source.masked_nonfinite && source.weights.is_none() && channels <= 3);
    let rows = channels * m;
    let size = (count * quads(rows) * 16) as u64;
    let mut pieces = Vec::new();
    let mut weights = None;
    let values = ctx.buffer_filled("fit values", size, wgpu::BufferUsages::STORAGE, |values| {
        weights = Some(ctx.buffer_filled("fit weights", size, wgpu::BufferUsages::STORAGE, |weights| {
            pieces = write_quads(
                [values, weights],
                count,
                rows,
                |r, fits, [out, weight], piece: &mut MaskPiece| {
                    let (c, j) = (r / m, r % m);
                    source.gather(r, first, fits, out, |_, v| v);
                    for (k, (o, w)) in out.iter_mut().zip(weight.iter_mut()).enumerate() {
                        let finite = piece.note(k, c, j, m, *o);
                        *w = f32::from(u8::from(finite));
                        *o = if finite { *o } else { 0.0 };
                    }
                },
                |len| MaskPiece::new(len, m),
            );
        }));
    });
    (values, weights.expect("filled"), MaskPiece::counts(pieces, m))
}

/// Uploads the values of fits `first .. first + checks.len()` of `source` (`rows` rows:
/// observations, or channels × observations) as the tile's own block in quads, written straight
/// into the mapped buffer, each fit divided by its `scales` entry where given. Invalid fits
/// (`checks` None) are uploaded as zeros (and reported as invalid), values that are not finite
/// (masked) as 0.
pub(crate) fn upload_tile<'c>(
    ctx: &'c GpuContext,
    label: &str,
    source: &Source<'_>,
    rows: usize,
    first: usize,
    checks: &[Option<usize>],
    scales: Option<&[f64]>,
) -> Filled<'c> {
    let count = checks.len();
    ctx.buffer_filled(label, (count * quads(rows) * 16) as u64, wgpu::BufferUsages::STORAGE, |view| {
        write_quads(
            [view],
            count,
            rows,
            |r, fits, [out], _| {
                let tile = fits.start;
                source.gather(r, first, fits, out, |_, v| v);
                for (k, o) in out.iter_mut().enumerate() {
                    let valid = o.is_finite() && checks[tile + k].is_some();
                    *o = match (valid, scales) {
                        (false, _) => 0.0,
                        (true, Some(s)) => (*o as f64 / s[tile + k]) as f32,
                        (true, None) => *o,
                    };
                }
            },
            |_| (),
        );
    })
}

/// Uploads the weights of fits `first .. first + checks.len()` of `source` in the values' layout:
/// as given, or 0 where a value is masked and 1 elsewhere; 0 throughout an invalid fit.
pub(crate) fn upload_weights<'c>(
    ctx: &'c GpuContext,
    source: &Source<'_>,
    rows: usize,
    first: usize,
    checks: &[Option<usize>],
) -> Filled<'c> {
    let count = checks.len();
    ctx.buffer_filled("fit weights", (count * quads(rows) * 16) as u64, wgpu::BufferUsages::STORAGE, |view| {
        write_quads(
            [view],
            count,
            rows,
            |r, fits, [out], _| {
                let tile = fits.start;
                source.gather(r, first, fits, out, |idx, _| source.weight(idx));
                for (k, o) in out.iter_mut().enumerate() {
                    if checks[tile + k].is_none() || !o.is_finite() {
                        *o = 0.0;
                    }
                }
            },
            |_| (),
        );
    })
}

#[cfg(test)]
mod tests {
    use super::{combined, magnitudes, plain_magnitudes, unscaled_values_carry_masks};

    fn plain(values: &[f32]) -> bool {
        plain_magnitudes(magnitudes(values))
    }

    #[test]
    fn unscaled_values_carry_masks_unless_one_is_large() {
        let largest = |values: &[f32]| values.iter().map(|v| v.to_bits() & 0x7fff_ffff).max().unwrap_or(0);
        for fine in [&[][..], &[0.0, 1e-30, f32::MIN_POSITIVE / 4.0], &[1.0, -1_048_576.0, 0.25]] {
            assert!(unscaled_values_carry_masks(largest(fine)), "{fine:?}");
        }
        for large in [1_048_577.0f32, -2e6, 1e30, super::MASKED] {
            assert!(!unscaled_values_carry_masks(largest(&[0.5, large])), "{large:e}");
        }
    }

    #[test]
    fn values_are_uploaded_as_they_are_only_when_finite_and_near_unit_magnitude() {
        let ordinary = [1.0f32, -3.5, 0.0, -0.0, 1_048_576.0, 1.0 / 1_048_576.0, 0.25];
        assert!(plain(&ordinary));
        for odd in [
            1e-30f32,
            -1e30,
            2_000_000.0,
            f32::MIN_POSITIVE / 4.0,
            1.0 / 2_000_000.0,
            f32::NAN,
            -f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ] {
            let mut v = ordinary.to_vec();
            v.insert(3, odd);
            assert!(!plain(&v), "{odd:e}");
        }
        // Pieces combine as the whole does.
        let (a, b) = (magnitudes(&[0.5, 2.0]), magnitudes(&[1e-25, 0.0]));
        assert!(!plain_magnitudes(combined(a, b)));
        assert!(plain(&[]));
        assert!(plain(&[0.0; 9]));
    }
}
