// Evaluates a model over one tile of a dense 4-D grid [θi, φi, θr, φr] in C order (`tson grid`).
// Host side: engine/src/gpu/grid.rs.
//
// The grid is a set of rows, one per (θi, φi, θr), each running over φr. The host computes each
// row's light direction and (sin θr, cos θr) once, in f64: an invocation then needs no integer
// division (which lavapipe's SIMD code runs one lane at a time) and no sin/cos.

struct GridParams {
    // Values per row (the φr axis) and rows in this tile.
    row_len: u32,
    rows: u32,
    model: u32,
    flags: u32,
    sigma: f32,
    k: f32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: GridParams;
// Per row: l.xyz and sin θr.
@group(0) @binding(1) var<storage, read> row_light: array<vec4<f32>>;
// Per row: cos θr.
@group(0) @binding(2) var<storage, read> row_cos_theta_r: array<f32>;
// (sin φr, cos φr) along the row.
@group(0) @binding(3) var<storage, read> phi_r_table: array<vec2<f32>>;
@group(0) @binding(4) var<storage, read_write> values: array<f32>;

// 64 invocations along a row: a multiple of every subgroup width we run on (8 on lavapipe, 32/64
// on GPUs). One workgroup row (y) per grid row, so everything indexed by the row is uniform.
@compute @workgroup_size(64)
fn eval_grid(@builtin(global_invocation_id) id: vec3<u32>) {
    let column = id.x;
    let row = id.y;
    // The last workgroup of a row runs past its end; those invocations must not write.
    if (column >= params.row_len || row >= params.rows || row >= arrayLength(&row_cos_theta_r)) {
        return;
    }
    let out = row * params.row_len + column;
    if (out >= arrayLength(&values) || column >= arrayLength(&phi_r_table)) {
        return;
    }
    let light = row_light[row];
    let phi = phi_r_table[column];
    let v = vec3<f32>(light.w * phi.y, light.w * phi.x, row_cos_theta_r[row]);
    values[out] = model_value(params.model, params.flags, light.xyz, v, params.sigma, params.k);
}
