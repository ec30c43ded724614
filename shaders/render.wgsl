// `tson render`: every texel relit (relight.wgsl) under one light and view, written as display
// values (sRGB, for PNG) or linear radiance × exposure (for EXR). Host side: engine/src/gpu/render.rs.

// light.w and view.w: the lamp's and the camera's distances (mm, 0 = distant); size: the
// sample's width and height (mm) and the texel grid.
struct RenderParams {
    light: vec4<f32>,
    view: vec4<f32>,
    size_mm: vec2<f32>,
    grid: vec2<u32>,
    exposure: f32,
    count: u32,
    linear_out: u32,
    row_stride: u32,
}

@group(0) @binding(0) var<uniform> params: RenderParams;
@group(0) @binding(1) var<storage, read> texels: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> pixels: array<vec4<f32>>;

@compute @workgroup_size(64)
fn render_texels(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x + id.y * params.row_stride;
    if (i >= params.count || i >= arrayLength(&pixels) || 2u * i + 1u >= arrayLength(&texels)) {
        return;
    }
    let p = texel_position(i % params.grid.x, i / params.grid.x, params.grid, params.size_mm);
    let l = texel_direction(params.light.xyz, params.light.w, p);
    let v = texel_direction(params.view.xyz, params.view.w, p);
    let g = observation_geometry(l, v);
    let linear = relight(texels[2u * i], texels[2u * i + 1u], g);
    if (params.linear_out != 0u) {
        pixels[i] = vec4<f32>(linear * params.exposure, 1.0);
    } else {
        pixels[i] = vec4<f32>(display(linear, params.exposure), 1.0);
    }
}
