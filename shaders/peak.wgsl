// The adapter's arithmetic and exp throughput, for `tson bench` to state what share of it the fit
// kernel reaches. Each invocation runs `iterations` rounds of straight-line code on three
// independent vec4 chains: 32 fma per chain (768 flops per invocation and round, an fma 2; lavapipe
// compiles each to a multiply and an add, as it does the fit kernel's, so its rate is that of
// multiplies and adds) or 8 exps per chain (96 exps). Few live values and long straight-line rounds are this adapter's
// best case: on lavapipe eight vec4 chains, a shorter round or a nested loop measured a half to a
// seventh of this (register spills, and SIMD lane masks on every assignment inside a loop).
// Host side: engine/src/gpu/peak.rs.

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
    var a0 = vec4<f32>(f32(i) * 1e-9); var a1 = a0 + 0.1; var a2 = a0 + 0.2;
    for (var k = 0u; k < params.iterations; k++) {
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
        a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c);
    }
    let s = a0 + a1 + a2;
    out[i] = s.x + s.y + s.z + s.w;
}

@compute @workgroup_size(64)
fn peak_exp(@builtin(global_invocation_id) id: vec3<u32>) {
    let i = id.x;
    if (i >= params.count || i >= arrayLength(&out)) {
        return;
    }
    var a0 = vec4<f32>(f32(i) * 1e-9); var a1 = a0 + 0.1; var a2 = a0 + 0.2;
    for (var k = 0u; k < params.iterations; k++) {
        a0 = exp(-a0); a1 = exp(-a1); a2 = exp(-a2);
        a0 = exp(-a0); a1 = exp(-a1); a2 = exp(-a2);
        a0 = exp(-a0); a1 = exp(-a1); a2 = exp(-a2);
        a0 = exp(-a0); a1 = exp(-a1); a2 = exp(-a2);
        a0 = exp(-a0); a1 = exp(-a1); a2 = exp(-a2);
        a0 = exp(-a0); a1 = exp(-a1); a2 = exp(-a2);
        a0 = exp(-a0); a1 = exp(-a1); a2 = exp(-a2);
        a0 = exp(-a0); a1 = exp(-a1); a2 = exp(-a2);
    }
    let s = a0 + a1 + a2;
    out[i] = s.x + s.y + s.z + s.w;
}
