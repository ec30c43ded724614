//! Dense evaluation of a model over a 4-D grid of directions [θi, φi, θr, φr] (C order, last axis
//! fastest), streamed tile by tile so that memory stays bounded whatever the grid's size
//! (`Backend::grid_tiles`; the CPU's tiles here, the GPU's in `gpu::grid`), and written as float32
//! `.npy` with a JSON sidecar (`GridFile`).

use std::f64::consts::FRAC_PI_2;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::DVec3;
use npyz::WriterBuilder;
use rayon::prelude::*;
use serde::Serialize;

use crate::geometry::direction;
use crate::model::{self, EvalOptions, Model};
use crate::{Error, Result};

/// Why θi = 90° is refused for the derived quantities.
pub const BRDF_AT_GRAZING: &str = "the BRDF is undefined at θi = 90° (cos θi = 0)";
pub const NORMALIZED_AT_GRAZING: &str =
    "the normalized radiance is undefined at θi = 90° (no irradiance: L and L(θr = 0) are both 0)";

pub const AXIS_NAMES: [&str; 4] = ["theta_i", "phi_i", "theta_r", "phi_r"];

/// An inclusive axis: `count` values from `start` to `stop`, radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Axis {
    pub start: f64,
    pub stop: f64,
    pub count: u32,
}

impl Axis {
    pub fn step(&self) -> f64 {
        if self.count > 1 {
            (self.stop - self.start) / (self.count - 1) as f64
        } else {
            0.0
        }
    }

    /// The i-th value, computed as `start + i·step` on both backends.
    pub fn value(&self, i: u32) -> f64 {
        self.start + self.step() * i as f64
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct GridSpec {
    pub model: Model,
    pub options: EvalOptions,
    pub sigma: f64,
    pub k: f64,
    /// θi, φi, θr, φr.
    pub axes: [Axis; 4],
}

impl GridSpec {
    pub fn shape(&self) -> [u64; 4] {
        self.axes.map(|a| a.count as u64)
    }

    /// The number of values, or None past u64 (`validate` refuses far fewer).
    pub fn checked_len(&self) -> Option<u64> {
        self.shape().iter().try_fold(1u64, |n, &c| n.checked_mul(c))
    }

    /// The number of values (`validate` first: a grid past u64 reads as u64::MAX here).
    pub fn len(&self) -> u64 {
        self.checked_len().unwrap_or(u64::MAX)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn validate(&self) -> Result<()> {
        for (axis, name) in self.axes.iter().zip(AXIS_NAMES) {
            if axis.count == 0 {
                return Err(Error::invalid(format!("--{}", name.replace('_', "-")), "needs at least one value"));
            }
            if !axis.start.is_finite() || !axis.stop.is_finite() {
                return Err(Error::invalid(format!("--{}", name.replace('_', "-")), "bounds must be finite"));
            }
            if name.starts_with("theta") {
                let (lo, hi) = (axis.start.min(axis.stop), axis.start.max(axis.stop));
                if lo < 0.0 || hi > FRAC_PI_2 + 1e-12 {
                    return Err(Error::invalid(format!("--{}", name.replace('_', "-")), "θ must lie in [0°, 90°]"));
                }
            }
        }
        let a = self.axes[0];
        if a.start.max(a.stop) >= FRAC_PI_2 {
            if self.options.normalized {
                return Err(Error::invalid("--theta-i", NORMALIZED_AT_GRAZING));
            }
            if self.options.brdf {
                return Err(Error::invalid("--theta-i", BRDF_AT_GRAZING));
            }
        }
        check_parameters(self.model, self.sigma, self.k)?;
        // The whole grid must be addressable on disk and the .npy header; keep it to 2⁴⁰ values.
        match self.checked_len() {
            Some(n) if n <= 1 << 40 => {}
            Some(n) => return Err(Error::TooLarge(format!("the grid has {n} values; at most 2^40 are supported"))),
            None => {
                let shape = self.shape().map(|n| n.to_string()).join(" × ");
                return Err(Error::TooLarge(format!(
                    "the grid has {shape} values, more than 2^64; at most 2^40 are supported"
                )));
            }
        }
        Ok(())
    }

    /// (sin φr, cos φr) along a row.
    pub fn phi_r_table(&self) -> Vec<(f64, f64)> {
        let a = self.axes[3];
        (0..a.count).map(|i| a.value(i).sin_cos()).collect()
    }

    /// Number of rows, one per (θi, φi, θr); each row runs over φr.
    pub fn row_count(&self) -> u64 {
        let [n0, n1, n2, _] = self.shape();
        n0.saturating_mul(n1).saturating_mul(n2)
    }

    /// The light direction and θr of rows `start .. start + len`, computed in f64.
    pub fn rows(&self, start: u64, len: u64) -> GridRows {
        let [_, n1, n2, _] = self.shape();
        let [a0, a1, a2, _] = self.axes;
        let mut rows =
            GridRows { light: Vec::with_capacity(len as usize), cos_theta_r: Vec::with_capacity(len as usize) };
        for row in start..start + len {
            let l = direction(a0.value((row / (n2 * n1)) as u32), a1.value(((row / n2) % n1) as u32));
            let (sin_r, cos_r) = a2.value((row % n2) as u32).sin_cos();
            rows.light.push([l.x, l.y, l.z, sin_r]);
            // Clamped like geometry::direction, so θr = 90° stays on the hemisphere.
            rows.cos_theta_r.push(cos_r.max(0.0));
        }
        rows
    }

    /// The value at flat index `flat`, on the CPU in f64.
    pub fn value_at(&self, flat: u64) -> f64 {
        let [_, n1, n2, n3] = self.shape();
        let i3 = flat % n3;
        let i2 = (flat / n3) % n2;
        let i1 = (flat / (n3 * n2)) % n1;
        let i0 = flat / (n3 * n2 * n1);
        let [a0, a1, a2, a3] = self.axes;
        let l = direction(a0.value(i0 as u32), a1.value(i1 as u32));
        let v = direction(a2.value(i2 as u32), a3.value(i3 as u32));
        model::value(self.model, self.options, l, v, self.sigma, self.k)
    }

    /// Evaluates the grid on the CPU in f64, tile by tile in flat order, at most `tile_len` values
    /// a tile, handing each tile to `sink` (`Backend::grid_tiles` chooses the backend). The same
    /// algorithm as `shaders/grid.wgsl`: per row, the light and θr; per value, the φr table.
    pub fn cpu_tiles(&self, tile_len: Option<u64>, mut sink: impl FnMut(&[f32]) -> Result<()>) -> Result<()> {
        let phi = self.phi_r_table();
        let row_len = phi.len();
        let tile_rows = (tile_len.unwrap_or(1 << 22) / row_len as u64).max(1);
        let mut buf = Vec::new();
        let mut start = 0;
        while start < self.row_count() {
            let len = tile_rows.min(self.row_count() - start);
            let rows = self.rows(start, len);
            buf.resize(len as usize * row_len, 0f32);
            buf.par_chunks_mut(row_len).enumerate().for_each(|(r, out)| {
                let [lx, ly, lz, sin_r] = rows.light[r];
                let l = DVec3::new(lx, ly, lz);
                for (o, &(sp, cp)) in out.iter_mut().zip(&phi) {
                    let v = DVec3::new(sin_r * cp, sin_r * sp, rows.cos_theta_r[r]);
                    *o = model::value(self.model, self.options, l, v, self.sigma, self.k) as f32;
                }
            });
            sink(&buf)?;
            start += len;
        }
        Ok(())
    }
}

/// Per-row geometry of a tile of grid rows: [l.x, l.y, l.z, sin θr] and cos θr.
pub struct GridRows {
    pub light: Vec<[f64; 4]>,
    pub cos_theta_r: Vec<f64>,
}

/// The parameter domain shared by every evaluation: σ > 0 (radians), 0 ≤ k ≤ 1.
pub fn check_parameters(model: Model, sigma: f64, k: f64) -> Result<()> {
    if model.uses_sigma() && !(sigma.is_finite() && sigma > 0.0) {
        return Err(Error::invalid("sigma", format!("must be a finite number > 0 (radians), got {sigma}")));
    }
    if model.uses_k() && !(0.0..=1.0).contains(&k) {
        return Err(Error::invalid("k", format!("must lie in [0, 1], got {k}")));
    }
    Ok(())
}

/// What a `GridFile` took.
#[derive(Clone, Debug, Serialize)]
pub struct GridRun {
    pub values: u64,
    pub non_finite: u64,
    pub seconds: f64,
    pub evaluations_per_second: f64,
}

/// Sidecar describing an `.npy` grid.
#[derive(Serialize)]
struct Sidecar<'a> {
    format: &'static str,
    file: String,
    dtype: &'static str,
    order: &'static str,
    shape: [u64; 4],
    axes: Vec<serde_json::Value>,
    model: &'static str,
    sigma: f64,
    k: f64,
    interreflection: bool,
    brdf: bool,
    normalized: bool,
    quantity: &'static str,
    backend: &'a str,
    run: &'a GridRun,
}

/// Path of the sidecar of `npy`: the same name with `.json`.
pub fn sidecar_path(npy: &Path) -> PathBuf {
    npy.with_extension("json")
}

/// A grid being written to a float32 `.npy` file and its JSON sidecar (`tson-grid/1`), each under
/// a temporary name renamed at `finish`, so an interrupted run leaves no half-written file under
/// the final name (and an unfinished one is removed when dropped).
pub struct GridFile<'s> {
    spec: &'s GridSpec,
    path: PathBuf,
    tmp: PathBuf,
    writer: Option<npyz::NpyWriter<f32, BufWriter<File>>>,
    non_finite: u64,
    started: Instant,
}

impl<'s> GridFile<'s> {
    /// Starts writing `spec` to `path`; refuses up front a grid that would not fit on the disk.
    pub fn create(spec: &'s GridSpec, path: &Path) -> Result<GridFile<'s>> {
        spec.validate()?;
        crate::files::check_file_target(path)?;
        crate::files::check_file_target(&sidecar_path(path))?;
        crate::files::remove_stale_partials(path);
        crate::files::remove_stale_partials(&sidecar_path(path));
        let bytes = spec.len() * 4 + 4096;
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let free = fs4::available_space(&dir).map_err(|e| Error::io(&dir, e))?;
        if bytes > free {
            return Err(Error::TooLarge(format!(
                "the grid needs {:.2} GiB but {} has {:.2} GiB free",
                bytes as f64 / (1u64 << 30) as f64,
                dir.display(),
                free as f64 / (1u64 << 30) as f64
            )));
        }
        let tmp = crate::files::partial_path(path);
        crate::files::register_partial(&tmp);
        let file = File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        let mut grid =
            GridFile { spec, path: path.to_path_buf(), tmp, writer: None, non_finite: 0, started: Instant::now() };
        let writer = npyz::WriteOptions::new()
            .default_dtype()
            .shape(&spec.shape())
            .writer(BufWriter::with_capacity(1 << 20, file))
            .begin_nd()
            .map_err(|e| Error::io(&grid.tmp, e))?;
        grid.writer = Some(writer);
        Ok(grid)
    }

    /// Appends the next tile of values, in flat order.
    pub fn write(&mut self, tile: &[f32]) -> Result<()> {
        self.non_finite += tile.iter().filter(|v| !v.is_finite()).count() as u64;
        let writer = self.writer.as_mut().expect("an open grid file");
        writer.extend(tile.iter().copied()).map_err(|e| Error::io(&self.tmp, e))
    }

    /// Completes the `.npy` file, writes the sidecar naming `backend` and renames both into place.
    pub fn finish(mut self, backend: &str) -> Result<GridRun> {
        let spec = self.spec;
        self.writer.take().expect("an open grid file").finish().map_err(|e| Error::io(&self.tmp, e))?;
        let seconds = self.started.elapsed().as_secs_f64();
        let run = GridRun {
            values: spec.len(),
            non_finite: self.non_finite,
            seconds,
            evaluations_per_second: spec.len() as f64 / seconds.max(1e-9),
        };
        let path = self.path.clone();
        let sidecar = Sidecar {
            format: "tson-grid/1",
            file: path.file_name().unwrap_or_default().to_string_lossy().into_owned(),
            dtype: "float32",
            order: "C",
            shape: spec.shape(),
            axes: spec
                .axes
                .iter()
                .zip(AXIS_NAMES)
                .map(|(a, name)| {
                    serde_json::json!({"name": name, "unit": "deg", "start": a.start.to_degrees(),
                                   "stop": a.stop.to_degrees(), "count": a.count})
                })
                .collect(),
            model: spec.model.name(),
            sigma: spec.sigma,
            k: spec.k,
            interreflection: spec.options.interreflection,
            brdf: spec.options.brdf,
            normalized: spec.options.normalized,
            quantity: match (spec.options.normalized, spec.options.brdf) {
                (true, _) => "normalized radiance L/L(θr=0)",
                (false, true) => "BRDF (sr^-1), L/cos θi",
                (false, false) => "radiance per unit head-on irradiance",
            },
            backend,
            run: &run,
        };
        let json_path = sidecar_path(&path);
        let json_tmp = crate::files::partial_path(&json_path);
        let write_json = || -> std::io::Result<()> {
            let mut f = File::create(&json_tmp)?;
            serde_json::to_writer_pretty(&mut f, &sidecar)?;
            f.write_all(b"\n")?;
            f.sync_all()
        };
        if let Err(e) = write_json() {
            let _ = std::fs::remove_file(&json_tmp);
            return Err(Error::io(&json_path, e));
        }
        std::fs::rename(&self.tmp, &path).map_err(|e| Error::io(&path, e))?;
        std::fs::rename(&json_tmp, &json_path).map_err(|e| Error::io(&json_path, e))?;
        Ok(run)
    }
}

impl Drop for GridFile<'_> {
    fn drop(&mut self) {
        // Not finished (an error, or renamed already): nothing to keep under the temporary name.
        let _ = std::fs::remove_file(&self.tmp);
        crate::files::unregister_partial(&self.tmp);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(counts: [u32; 4]) -> GridSpec {
        let axis = |count| Axis { start: 0.0, stop: 1.0, count };
        GridSpec { model: Model::Tson, options: EvalOptions::default(), sigma: 0.3, k: 0.1, axes: counts.map(axis) }
    }

    #[test]
    fn grid_sizes_are_counted_without_wrapping() {
        // 65536⁴ = 2⁶⁴ wraps to 0 in u64 arithmetic: refused, not taken for an empty grid.
        let huge = spec([65536; 4]);
        assert_eq!(huge.checked_len(), None);
        let e = huge.validate().unwrap_err().to_string();
        assert!(e.contains("2^64") && e.contains("65536 × 65536"), "{e}");
        // 2⁴⁰ values exactly is the most; one row more is refused.
        assert!(spec([1024, 1024, 1024, 1024]).validate().is_ok());
        let e = spec([1024, 1024, 1024, 1025]).validate().unwrap_err().to_string();
        assert!(e.contains("2^40"), "{e}");
    }
}
