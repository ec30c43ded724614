// The viewer page's passes. Each texel's colour is the model relit (relight.wgsl, the engine's
// functions), the nearest measured capture, the residual between them (at the capture's own light
// and view only), or a map layer through a colour map (or a coded layer's own colours). Where every texel covers at most one pixel, `fs_shade` shades each pixel's texel
// directly; where texels cover several pixels, a compute pass (`shade_texels`) shades every texel
// once and `fs_main` shows each texel's colour over its pixels: either way the cost follows the
// smaller of the texel and pixel counts. The page prepends the model files and relight.wgsl,
// fetched from /shaders/. `tson render` runs the same functions.

// 0 model, 1 capture, 2 residual, 3 layer: a pipeline per mode, because software WebGPU
// (SwiftShader) runs every case of a switch on a uniform value, masked, and the model is shaded
// twice over (default and residual) where only one case is wanted.
override MODE: u32 = 0u;

struct ViewParams {
    // xyz: direction from the sample's centre; w: distance in mm (0 = distant).
    light: vec4<f32>,
    view: vec4<f32>,
    size_mm: vec2<f32>,
    grid: vec2<u32>,
    // The render target's size in pixels.
    target_px: vec2<f32>,
    exposure: f32,
    // FLAG_* bits.
    flags: u32,
    layer_min: f32,
    layer_max: f32,
    // The residual's full colour, in radiance.
    residual_scale: f32,
    _pad0: u32,
}

// The light and view are the capture's own: the residual is defined.
const FLAG_AT_CAPTURE: u32 = 1u;
// The layer marks undefined values as negative (−1, the standard errors).
const FLAG_NEGATIVE_UNDEFINED: u32 = 2u;
// The layer is coded: each value indexes the colour table itself.
const FLAG_CODES: u32 = 4u;
// Where a value is undefined or a capture's pixel masked (legend.js's UNDEFINED_GREY).
const UNDEFINED: vec3<f32> = vec3<f32>(128.0 / 255.0);
// Where the residual is not defined: the light or the view is not the capture's.
const OFF_CAPTURE: vec3<f32> = vec3<f32>(0.12);

@group(0) @binding(0) var<uniform> p: ViewParams;
@group(0) @binding(1) var<storage, read> texels: array<vec4<f32>>;
// The capture as [R, G, B, valid] per texel (linear radiance).
@group(0) @binding(2) var<storage, read> capture: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> layer: array<f32>;
// 256 display colours (viridis), as the previews use.
@group(0) @binding(4) var<storage, read> colormap: array<vec4<f32>>;
// Each texel's display colour: written by `shade_texels`, read by `fs_main` (the same buffer).
@group(0) @binding(5) var<storage, read_write> shaded_out: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> shaded: array<vec4<f32>>;

@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let xy = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    return vec4<f32>(xy * 2.0 - 1.0, 0.0, 1.0);
}

fn luminance(c: vec3<f32>) -> f32 {
    return dot(c, vec3<f32>(0.2126, 0.7152, 0.0722));
}

fn shade(x: u32, y: u32) -> vec3<f32> {
    let i = y * p.grid.x + x;
    let at = texel_position(x, y, p.grid, p.size_mm);
    let g = observation_geometry(texel_direction(p.light.xyz, p.light.w, at), texel_direction(p.view.xyz, p.view.w, at));
    switch MODE {
        case 1u: {
            return display(capture[i].xyz, p.exposure);
        }
        case 2u: {
            if ((p.flags & FLAG_AT_CAPTURE) == 0u) {
                return OFF_CAPTURE;
            }
            if (capture[i].w == 0.0) {
                return UNDEFINED;
            }
            // Model − data: red where the model is brighter, blue where darker; full colour at
            // ±residual_scale.
            let model = relight(texels[2u * i], texels[2u * i + 1u], g);
            let t = clamp((luminance(model) - luminance(capture[i].xyz)) / p.residual_scale, -1.0, 1.0);
            return select(vec3<f32>(1.0 + t, 1.0 + t, 1.0), vec3<f32>(1.0, 1.0 - t, 1.0 - t), t >= 0.0);
        }
        case 3u: {
            let v = layer[i];
            // NaN compares unequal to itself; infinities lie beyond the largest finite f32.
            let finite = v == v && abs(v) <= 0x1.fffffep+127f;
            if (!finite || ((p.flags & FLAG_NEGATIVE_UNDEFINED) != 0u && v < 0.0)) {
                return UNDEFINED;
            }
            if ((p.flags & FLAG_CODES) != 0u) {
                return colormap[u32(clamp(round(v), 0.0, 255.0))].xyz;
            }
            let span = max(p.layer_max - p.layer_min, 1e-30);
            let t = clamp((v - p.layer_min) / span, 0.0, 1.0);
            return colormap[u32(round(t * 255.0))].xyz;
        }
        default: {
            return display(relight(texels[2u * i], texels[2u * i + 1u], g), p.exposure);
        }
    }
}

@compute @workgroup_size(64)
fn shade_texels(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= p.grid.x * p.grid.y || i >= arrayLength(&shaded_out)) {
        return;
    }
    shaded_out[i] = vec4<f32>(shade(i % p.grid.x, i / p.grid.x), 1.0);
}

// The texel under a pixel of the render target.
fn texel_at(pos: vec4<f32>) -> vec2<u32> {
    let x = min(u32(pos.x * f32(p.grid.x) / p.target_px.x), p.grid.x - 1u);
    let y = min(u32(pos.y * f32(p.grid.y) / p.target_px.y), p.grid.y - 1u);
    return vec2<u32>(x, y);
}

@fragment
fn fs_main(@builtin(position) pos: vec4<f32>) -> @location(0) vec4<f32> {
    let t = texel_at(pos);
    return shaded[t.y * p.grid.x + t.x];
}

@fragment
fn fs_shade(@builtin(position) pos: vec4<f32>) -> @location(0) vec4<f32> {
    let t = texel_at(pos);
    return vec4<f32>(shade(t.x, t.y), 1.0);
}
