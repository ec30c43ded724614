// Relighting a fitted sample from its maps (`tson render`, the viewer's page): every texel's
// radiance for unit head-on irradiance under one light and view direction, L_c = a_s·S + a_c·D
// (the scaled form a·(k S + (1 − k) D) with a_s = a·k and a_c = a·(1 − k) per channel), and its
// display encoding. Host side: engine/src/relight.rs (texels) and engine/src/gpu/render.rs.

// The direction from sample point `p` (mm, the sample's plane z = 0) to a lamp or camera at
// `distance` mm along `nominal` from the sample's centre; `nominal` itself when the distance is 0
// (distant). As engine/src/capture/near_field.rs.
fn texel_direction(nominal: vec3<f32>, distance: f32, p: vec3<f32>) -> vec3<f32> {
    if (distance <= 0.0) {
        return nominal;
    }
    let w = normalize(distance * nominal - p);
    return normalize(vec3<f32>(w.x, w.y, max(w.z, 0.0)));
}

// Texel (x, y) of a `grid` on a sample of `size_mm`: image right is +x, image up is +y.
fn texel_position(x: u32, y: u32, grid: vec2<u32>, size_mm: vec2<f32>) -> vec3<f32> {
    let u = (f32(x) + 0.5) / f32(grid.x) - 0.5;
    let v = 0.5 - (f32(y) + 0.5) / f32(grid.y);
    return vec3<f32>(u * size_mm.x, v * size_mm.y, 0.0);
}

// A texel as two vectors: [albedo R, G, B, specular weight a_s] and [σ, valid (0/1), 0, 0].
fn relight(albedo_specular: vec4<f32>, sigma_valid: vec4<f32>, g: ObservationGeometry) -> vec3<f32> {
    if (sigma_valid.y == 0.0) {
        return vec3<f32>(0.0);
    }
    let sigma = sigma_valid.x;
    let s = torrance_sparrow(g.ts, sigma);
    let d = oren_nayar(g.on, sigma, false);
    return albedo_specular.w * s + albedo_specular.xyz * d;
}

// IEC 61966-2-1's encoding of linear values in [0, 1].
fn srgb_encode(c: vec3<f32>) -> vec3<f32> {
    let low = 12.92 * c;
    let high = 1.055 * pow(max(c, vec3<f32>(0.0031308)), vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(high, low, c <= vec3<f32>(0.0031308));
}

// What a display shows of linear radiance at an exposure: scaled, clipped, sRGB-encoded.
fn display(linear: vec3<f32>, exposure: f32) -> vec3<f32> {
    return srgb_encode(clamp(linear * exposure, vec3<f32>(0.0), vec3<f32>(1.0)));
}
