// Evaluates a model at arbitrary (light, view) pairs, one invocation per row (`tson eval`).
// Host side: engine/src/gpu/eval.rs.

struct EvalParams {
    model: u32,
    flags: u32,
    count: u32,
    // Invocations per row of the 2-D dispatch: large inputs exceed 65535 workgroups in x.
    row_stride: u32,
}

@group(0) @binding(0) var<uniform> params: EvalParams;
// Per row: l.xyz and σ, then v.xyz and k. The host computes the directions in f64 and rounds once,
// which is more accurate than f32 sin/cos of rounded angles.
@group(0) @binding(1) var<storage, read> rows: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> values: array<f32>;

// 64 invocations: a multiple of every subgroup width we run on (8 on lavapipe, 32/64 on GPUs).
@compute @workgroup_size(64)
fn eval_rows(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x + id.y * params.row_stride;
    // The last workgroup runs past the end; its extra invocations must not write.
    if (i >= params.count || i >= arrayLength(&values) || 2u * i + 1u >= arrayLength(&rows)) {
        return;
    }
    let a = rows[2u * i];
    let b = rows[2u * i + 1u];
    values[i] = model_value(params.model, params.flags, a.xyz, b.xyz, a.w, b.w);
}
