// Directions in the surface frame: macroscopic normal n = +z (docs/model.md#geometry-and-conventions).
//
// As in pbrt, the model is computed from vector components in this frame (cos θ = w.z), not from
// angles recovered with acos, which is more accurate near 0° and 90°.

// Unit vector of the direction (θ, φ), radians, pointing away from the surface. The z component
// is clamped at 0 so that θ = 90° in f32 (where cos(π/2) rounds to −4e-8) stays on the hemisphere.
fn direction(theta: f32, phi: f32) -> vec3<f32> {
    let s = sin(theta);
    return vec3<f32>(s * cos(phi), s * sin(phi), max(cos(theta), 0.0));
}

fn cos_theta(w: vec3<f32>) -> f32 {
    return w.z;
}

fn sin_theta(w: vec3<f32>) -> f32 {
    return length(w.xy);
}

// Polar angle, from atan2(sin θ, cos θ), which keeps full relative accuracy near 0° and 90°.
// Not the builtin atan2: on lavapipe it is off by up to ~2e-6 relative, and S = exp(−θa²/(2σ²))
// multiplies that error by 2·θa²/(2σ²) (25 and more in a sharp lobe's tail). `atan_unit` is
// accurate to ~1e-8, so the f32 rounding of the directions is what is left.
fn polar_angle(w: vec3<f32>) -> f32 {
    let y = sin_theta(w);
    let x = max(cos_theta(w), 0.0);
    if (y <= x) {
        if (x <= 0.0) {
            return 0.0;
        }
        return atan_unit(y / x);
    }
    return 0.5 * PI - atan_unit(x / y);
}

// atan(t) for t in [0, 1]: shifted by π/6 onto |t| ≤ tan(π/12) ≈ 0.268, then the odd Taylor series
// to t¹¹ (truncation below 3e-9).
fn atan_unit(t: f32) -> f32 {
    let sqrt3 = 1.7320508075688772;
    var u = t;
    var base = 0.0;
    if (t > 0.2679491924311227) {
        u = (sqrt3 * t - 1.0) / (sqrt3 + t);
        base = PI / 6.0;
    }
    let u2 = u * u;
    let series = 1.0 + u2 * (-1.0 / 3.0 + u2 * (1.0 / 5.0 + u2 * (-1.0 / 7.0 + u2 * (1.0 / 9.0 - u2 / 11.0))));
    return base + u * series;
}

// cos(φr − φi) from the two directions; 0 where an azimuth is undefined (θ = 0). Every term that
// uses it is also multiplied by a factor that vanishes there, so the choice does not change the value.
fn cos_delta_phi(l: vec3<f32>, v: vec3<f32>) -> f32 {
    let d = sin_theta(l) * sin_theta(v);
    if (d <= 0.0) {
        return 0.0;
    }
    return clamp(dot(l.xy, v.xy) / d, -1.0, 1.0);
}
