//! Host side of `shaders/render.wgsl`: every texel of a fitted sample relit under one light and
//! view (`tson render`), the reference the viewer's page is tested against.

use bytemuck::{Pod, Zeroable};
use glam::DVec3;

use super::{Binding, GpuContext};
use crate::Result;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct RenderParams {
    light: [f32; 4],
    view: [f32; 4],
    size_mm: [f32; 2],
    grid: [u32; 2],
    exposure: f32,
    count: u32,
    linear_out: u32,
    row_stride: u32,
}

/// What `render` writes per texel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Output {
    /// sRGB-encoded display values in [0, 1] (for PNG).
    Display,
    /// Linear radiance × exposure (for EXR).
    Linear,
}

/// Where the lamp and the camera are: directions from the sample's centre and distances (mm;
/// None: distant), and the sample's size (mm) over the texel grid.
#[derive(Clone, Copy, Debug)]
pub struct Scene {
    pub light: DVec3,
    pub view: DVec3,
    pub light_distance_mm: Option<f64>,
    pub camera_distance_mm: Option<f64>,
    pub size_mm: (f64, f64),
    pub grid: (usize, usize),
}

/// RGB per texel for `texels` (`relight::texels`) in `scene`.
pub fn render(
    ctx: &GpuContext,
    texels: &[[f32; 4]],
    scene: &Scene,
    exposure: f64,
    output: Output,
) -> Result<Vec<[f32; 3]>> {
    use Binding::*;
    let kernel =
        ctx.kernel("render", || super::shaders::kernel("render.wgsl"), "render_texels", &[Uniform, Read, ReadWrite])?;
    let n = (texels.len() / 2) as u32;
    let (x, y, row_stride) = ctx.dispatch_2d(n);
    let v4 = |w: DVec3, d: Option<f64>| [w.x as f32, w.y as f32, w.z as f32, d.unwrap_or(0.0) as f32];
    let params = RenderParams {
        light: v4(scene.light, scene.light_distance_mm),
        view: v4(scene.view, scene.camera_distance_mm),
        size_mm: [scene.size_mm.0 as f32, scene.size_mm.1 as f32],
        grid: [scene.grid.0 as u32, scene.grid.1 as u32],
        exposure: exposure as f32,
        count: n,
        linear_out: u32::from(output == Output::Linear),
        row_stride,
    };
    let params_buf = ctx.buffer_with("render params", bytemuck::bytes_of(&params), wgpu::BufferUsages::UNIFORM);
    let texels_buf = ctx.buffer_with("render texels", bytemuck::cast_slice(texels), wgpu::BufferUsages::STORAGE);
    let size = (u64::from(n) * 16).max(16);
    let pixels = ctx.output_buffer("render pixels", size);
    let encoder = kernel.dispatch(ctx, &[&params_buf, &texels_buf, &pixels], (x, y, 1));
    let bytes = ctx.read_buffer(encoder, &pixels, size)?;
    Ok(bytemuck::cast_slice::<u8, [f32; 4]>(&bytes)[..n as usize].iter().map(|p| [p[0], p[1], p[2]]).collect())
}
