// Evaluates a model over one tile of a dense 4-D grid [θi, φi, θr, φr] in C order (`tson grid`).
// Host side: engine/src/gpu/grid.rs.

struct GridParams {
    // Per axis (θi, φi, θr, φr): where its table starts in `axis_tables`, and its length.
    table_start: vec4<u32>,
    count: vec4<u32>,
    model: u32,
    flags: u32,
    sigma: f32,
    k: f32,
    // Flat index of this tile's first value, and the number of values in the tile.
    offset: u32,
    tile_len: u32,
    // Invocations per row of the 2-D dispatch.
    row_stride: u32,
    _pad: u32,
}

@group(0) @binding(0) var<uniform> params: GridParams;
// (sin, cos) of every axis value, computed once in f64 by the host: a direction is then three
// products, with no per-value sin/cos, and as accurate as f32 can hold it.
@group(0) @binding(1) var<storage, read> axis_tables: array<vec2<f32>>;
@group(0) @binding(2) var<storage, read_write> values: array<f32>;

fn grid_direction(theta: vec2<f32>, phi: vec2<f32>) -> vec3<f32> {
    return vec3<f32>(theta.x * phi.y, theta.x * phi.x, theta.y);
}

// 64 invocations: a multiple of every subgroup width we run on (8 on lavapipe, 32/64 on GPUs).
@compute @workgroup_size(64)
fn eval_grid(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x + id.y * params.row_stride;
    if (i >= params.tile_len || i >= arrayLength(&values)) {
        return;
    }
    // Split the flat C-order index into the four axis indices, last axis fastest.
    var flat = params.offset + i;
    let i_phi_r = flat % params.count.w;
    flat = flat / params.count.w;
    let i_theta_r = flat % params.count.z;
    flat = flat / params.count.z;
    let i_phi_i = flat % params.count.y;
    let i_theta_i = flat / params.count.y;
    let t = params.table_start;
    let l = grid_direction(axis_tables[t.x + i_theta_i], axis_tables[t.y + i_phi_i]);
    let v = grid_direction(axis_tables[t.z + i_theta_r], axis_tables[t.w + i_phi_r]);
    values[i] = model_value(params.model, params.flags, l, v, params.sigma, params.k);
}
