// The adapter's arithmetic and exp throughput, for `tson bench` to state what share of it the fit
// kernel reaches: each invocation runs `iterations` rounds of 8 independent vec4 fused
// multiply-adds (64 flops) or of 4 independent vec4 exps (16 exps). Host side: engine/src/gpu/peak.rs.

struct PeakParams {
    iterations: u32,
    count: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: PeakParams;
@group(0) @binding(1) var<storage, read_write> out: array<f32>;

@compute @workgroup_size(64)
fn peak_fma(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= params.count || i >= arrayLength(&out)) {
        return;
    }
    let m = vec4<f32>(0.999999);
    let c = vec4<f32>(1e-7);
    var a0 = vec4<f32>(f32(i) * 1e-9); var a1 = a0 + 0.1; var a2 = a0 + 0.2; var a3 = a0 + 0.3;
    var a4 = a0 + 0.4; var a5 = a0 + 0.5; var a6 = a0 + 0.6; var a7 = a0 + 0.7;
    for (var k = 0u; k < params.iterations; k++) {
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c); a3 = fma(a3, m, c);
        a4 = fma(a4, m, c); a5 = fma(a5, m, c); a6 = fma(a6, m, c); a7 = fma(a7, m, c);
    }
    let s = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7;
    out[i] = s.x + s.y + s.z + s.w;
}

@compute @workgroup_size(64)
fn peak_exp(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= params.count || i >= arrayLength(&out)) {
        return;
    }
    var a0 = vec4<f32>(f32(i) * 1e-9); var a1 = a0 + 0.1; var a2 = a0 + 0.2; var a3 = a0 + 0.3;
    for (var k = 0u; k < params.iterations; k++) {
        a0 = exp(-a0); a1 = exp(-a1); a2 = exp(-a2); a3 = exp(-a3);
    }
    let s = a0 + a1 + a2 + a3;
    out[i] = s.x + s.y + s.z + s.w;
}
