//! Host side of `shaders/grid.wgsl`: one tile of a dense 4-D grid per dispatch.

use bytemuck::{Pod, Zeroable};

use super::GpuContext;
use crate::grid::GridSpec;
use crate::Result;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct GridParams {
    table_start: [u32; 4],
    count: [u32; 4],
    model: u32,
    flags: u32,
    sigma: f32,
    k: f32,
    offset: u32,
    tile_len: u32,
    row_stride: u32,
    _pad: u32,
}

pub struct GridKernel {
    pipeline: wgpu::ComputePipeline,
    tables: wgpu::Buffer,
    table_start: [u32; 4],
}

impl GridKernel {
    /// Compiles the kernel and uploads `spec`'s axis tables.
    pub fn new(ctx: &GpuContext, spec: &GridSpec) -> Result<Self> {
        let pipeline = ctx.compute_pipeline("grid", &super::shaders::kernel("grid.wgsl"), "eval_grid")?;
        let mut table = Vec::new();
        let mut table_start = [0u32; 4];
        for (start, axis) in table_start.iter_mut().zip(spec.axis_tables()) {
            *start = table.len() as u32;
            table.extend(axis.iter().map(|&(s, c)| [s as f32, c as f32]));
        }
        let tables = ctx.buffer_with("grid axis tables", bytemuck::cast_slice(&table), wgpu::BufferUsages::STORAGE);
        Ok(GridKernel { pipeline, tables, table_start })
    }

    /// The values of flat indices `offset .. offset + len` of `spec`'s grid.
    pub fn run_tile(&self, ctx: &GpuContext, spec: &GridSpec, offset: u64, len: u32) -> Result<Vec<f32>> {
        let (x, y, row_stride) = ctx.dispatch_2d(len);
        let params = GridParams {
            table_start: self.table_start,
            count: spec.axes.map(|a| a.count),
            model: spec.model.shader_id(),
            flags: spec.options.shader_flags(),
            sigma: spec.sigma as f32,
            k: spec.k as f32,
            // GridSpec::validate keeps every flat index within u32.
            offset: offset as u32,
            tile_len: len,
            row_stride,
            _pad: 0,
        };
        let params_buf = ctx.buffer_with("grid params", bytemuck::bytes_of(&params), wgpu::BufferUsages::UNIFORM);
        let size = len as u64 * 4;
        let values_buf = ctx.storage_buffer("grid values", size);
        let bind_group = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("grid"),
            layout: &self.pipeline.get_bind_group_layout(0),
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: params_buf.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: self.tables.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 2, resource: values_buf.as_entire_binding() },
            ],
        });
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &bind_group, &[]);
            pass.dispatch_workgroups(x, y, 1);
        }
        let bytes = ctx.read_buffer(encoder, &values_buf, size)?;
        Ok(bytemuck::cast_slice::<u8, f32>(&bytes).to_vec())
    }
}
