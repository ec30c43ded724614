//! Host side of `shaders/grid.wgsl`: one tile of grid rows per dispatch, two tiles in flight.

use bytemuck::{Pod, Zeroable};

use std::sync::{mpsc, Arc};

use super::{Binding, GpuContext, Kernel, WORKGROUP_SIZE};
use crate::grid::{GridRows, GridSpec};
use crate::{Error, Result};

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct GridParams {
    row_len: u32,
    rows: u32,
    model: u32,
    flags: u32,
    sigma: f32,
    k: f32,
    _pad: [u32; 2],
}

pub struct GridKernel {
    kernel: Arc<Kernel>,
    phi_r_table: wgpu::Buffer,
    row_len: u32,
}

/// One of the two tiles in flight: the GPU fills one while the host consumes the other.
struct Slot {
    values: wgpu::Buffer,
    staging: wgpu::Buffer,
    in_flight: Option<InFlight>,
}

struct InFlight {
    size: u64,
    submission: wgpu::SubmissionIndex,
    mapped: mpsc::Receiver<std::result::Result<(), wgpu::BufferAsyncError>>,
}

impl GridKernel {
    /// Compiles the kernel (once per context) and uploads `spec`'s φr table.
    pub fn new(ctx: &GpuContext, spec: &GridSpec) -> Result<Self> {
        let row_len = spec.axes[3].count;
        let max_row = ctx.limits.max_compute_workgroups_per_dimension as u64 * WORKGROUP_SIZE as u64;
        if row_len as u64 > max_row {
            return Err(Error::TooLarge(format!("--phi-r has {row_len} values; the GPU takes at most {max_row}")));
        }
        use Binding::*;
        let kernel = ctx.kernel(
            "grid",
            || super::shaders::kernel("grid.wgsl"),
            "eval_grid",
            &[Uniform, Read, Read, Read, ReadWrite],
        )?;
        let table: Vec<[f32; 2]> = spec.phi_r_table().iter().map(|&(s, c)| [s as f32, c as f32]).collect();
        let phi_r_table = ctx.buffer_with("grid φr table", bytemuck::cast_slice(&table), wgpu::BufferUsages::STORAGE);
        Ok(GridKernel { kernel, phi_r_table, row_len })
    }

    /// Evaluates `spec` tile by tile in flat order, at most `tile_len` values a tile (None: tiles
    /// of about 2 M values, 8 MiB: small enough that two in flight overlap the device's work with
    /// the host's, large enough to amortize a dispatch).
    pub fn tiles(
        &self,
        ctx: &GpuContext,
        spec: &GridSpec,
        tile_len: Option<u64>,
        sink: impl FnMut(&[f32]) -> Result<()>,
    ) -> Result<()> {
        let row_len = spec.axes[3].count as u64;
        let tile = tile_len.unwrap_or(1 << 21).min(ctx.max_binding_bytes() / 4);
        self.run(ctx, spec, (tile / row_len).max(1), sink)
    }

    /// The most rows one dispatch may take.
    pub fn max_rows(ctx: &GpuContext) -> u32 {
        ctx.limits.max_compute_workgroups_per_dimension
    }

    /// Evaluates every row of `spec` in tiles of `tile_rows` rows and hands each tile's values, in
    /// flat order, to `sink`. Two tiles are in flight, so the device computes the next tile while
    /// the host consumes this one.
    fn run(
        &self,
        ctx: &GpuContext,
        spec: &GridSpec,
        tile_rows: u64,
        mut sink: impl FnMut(&[f32]) -> Result<()>,
    ) -> Result<()> {
        let total_rows = spec.row_count();
        let tile_rows = tile_rows.clamp(1, Self::max_rows(ctx) as u64).min(total_rows.max(1));
        let size = tile_rows * self.row_len as u64 * 4;
        let mut slots: Vec<Slot> = (0..2)
            .map(|_| Slot {
                values: ctx.storage_buffer("grid values", size),
                staging: ctx.staging_buffer(size),
                in_flight: None,
            })
            .collect();
        let mut start = 0;
        let mut tile = 0usize;
        while start < total_rows {
            let len = tile_rows.min(total_rows - start);
            let slot = &mut slots[tile % 2];
            Self::finish(ctx, slot, &mut sink)?;
            self.submit(ctx, spec, &spec.rows(start, len), slot);
            start += len;
            tile += 1;
        }
        // The older tile first.
        for i in [tile % 2, (tile + 1) % 2] {
            Self::finish(ctx, &mut slots[i], &mut sink)?;
        }
        Ok(())
    }

    fn submit(&self, ctx: &GpuContext, spec: &GridSpec, rows: &GridRows, slot: &mut Slot) {
        let n_rows = rows.cos_theta_r.len() as u32;
        let params = GridParams {
            row_len: self.row_len,
            rows: n_rows,
            model: spec.model.shader_id(),
            flags: spec.options.shader_flags(),
            sigma: spec.sigma as f32,
            k: spec.k as f32,
            _pad: [0; 2],
        };
        let light: Vec<[f32; 4]> = rows.light.iter().map(|l| l.map(|x| x as f32)).collect();
        let cos_theta_r: Vec<f32> = rows.cos_theta_r.iter().map(|&c| c as f32).collect();
        let storage = wgpu::BufferUsages::STORAGE;
        let params_buf = ctx.buffer_with("grid params", bytemuck::bytes_of(&params), wgpu::BufferUsages::UNIFORM);
        let light_buf = ctx.buffer_with("grid row light", bytemuck::cast_slice(&light), storage);
        let cos_buf = ctx.buffer_with("grid row cos θr", bytemuck::cast_slice(&cos_theta_r), storage);
        let size = n_rows as u64 * self.row_len as u64 * 4;
        let mut encoder = self.kernel.dispatch(
            ctx,
            &[&params_buf, &light_buf, &cos_buf, &self.phi_r_table, &slot.values],
            (self.row_len.div_ceil(WORKGROUP_SIZE), n_rows, 1),
        );
        encoder.copy_buffer_to_buffer(&slot.values, 0, &slot.staging, 0, size);
        let submission = ctx.queue.submit([encoder.finish()]);
        let (tx, mapped) = mpsc::channel();
        slot.staging.slice(..size).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        slot.in_flight = Some(InFlight { size, submission, mapped });
    }

    /// Waits for the slot's tile, if any, and hands its values to `sink`.
    fn finish(ctx: &GpuContext, slot: &mut Slot, sink: &mut impl FnMut(&[f32]) -> Result<()>) -> Result<()> {
        let Some(f) = slot.in_flight.take() else { return Ok(()) };
        ctx.device
            .poll(wgpu::PollType::Wait { submission_index: Some(f.submission), timeout: None })
            .map_err(|e| Error::Gpu(format!("waiting for the device: {e}")))?;
        f.mapped
            .recv()
            .map_err(|_| Error::Gpu("readback never completed".into()))?
            .map_err(|e| Error::Gpu(format!("mapping the readback buffer: {e}")))?;
        let slice = slot.staging.slice(..f.size);
        let result = {
            let view = slice.get_mapped_range().map_err(|e| Error::Gpu(format!("{e}")))?;
            sink(bytemuck::cast_slice(&view))
        };
        slot.staging.unmap();
        result
    }
}
