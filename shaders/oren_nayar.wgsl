// Oren–Nayar rough diffuse term D, paper eq. 3 (SPEC.md §2.2), with ρ = E0 = 1, and the optional
// interreflection term L2 of Oren & Nayar (1994).
//
//   D = (1/π) cos θi [C1 + cos(φr−φi) C2 tan β + (1 − |cos(φr−φi)|) C3 tan((α+β)/2)]
//
// With s = σ², every σ-dependence is a ratio s/(s + a), so D factors into direction-only
// constants (OnTerms, computed once per observation) and three rational functions of s:
//
//   D(σ) = c · (1 − 0.5 s/(s+0.33)) + e · s/(s+0.09) [+ ir · s/(s+0.13)]

struct OnTerms {
    // cos θi / π: the weight of C1.
    c: f32,
    // The C2 and C3 angular parts, both multiplied by 0.45 resp. 0.125 and cos θi / π.
    e: f32,
    // The L2 angular part: 0.17 cos θi (1 − cos(φr−φi)(2β/π)²) / π.
    ir: f32,
}

fn oren_nayar_terms(l: vec3<f32>, v: vec3<f32>) -> OnTerms {
    let cos_i = cos_theta(l);
    let cos_phi = cos_delta_phi(l, v);
    // α = max(θi, θr), β = min(θi, θr), each with its own direction's sine and cosine: every
    // trigonometric factor below is then a ratio of components, with no sin/cos/tan call.
    var a = v;
    var b = l;
    if (cos_theta(v) > cos_theta(l)) {
        a = l;
        b = v;
    }
    let alpha = polar_angle(a);
    let beta = polar_angle(b);
    let sin_alpha = sin_theta(a);
    let sin_beta = sin_theta(b);
    let cos_alpha = cos_theta(a);
    let cos_beta = cos_theta(b);
    let beta_frac = 2.0 * beta / PI;

    // C2's angular factor: sin α, less (2β/π)³ when the directions face away from each other.
    var c2_angle = sin_alpha;
    if (cos_phi < 0.0) {
        c2_angle = c2_angle - beta_frac * beta_frac * beta_frac;
    }
    // cos θi · tan β = sin β · (cos θi / cos β), and cos θi ≤ cos β: bounded by sin β, 0/0-free.
    var ratio_beta = 1.0;
    if (cos_i < cos_beta) {
        ratio_beta = cos_i / cos_beta;
    }
    // cos θi · tan((α+β)/2), with tan((α+β)/2) = (sin α + sin β)/(cos α + cos β): no cancellation,
    // and cos θi is one of the two cosines, so the quotient is ≤ sin α + sin β ≤ 2. Where both
    // directions are grazing (0/0) it takes its limit along θi = θr, which is 1.
    let cos_sum = cos_alpha + cos_beta;
    var ci_tan_mid = 1.0;
    if (cos_sum > 0.0) {
        ci_tan_mid = cos_i * (sin_alpha + sin_beta) / cos_sum;
    }
    let c3_angle = 4.0 * alpha * beta / (PI * PI);

    let c = cos_i / PI;
    let e = (cos_phi * ON_C2_GAIN * c2_angle * sin_beta * ratio_beta
        + (1.0 - abs(cos_phi)) * ON_C3_GAIN * c3_angle * c3_angle * ci_tan_mid) / PI;
    let ir = ON_L2_GAIN * cos_i * (1.0 - cos_phi * beta_frac * beta_frac) / PI;
    return OnTerms(c, e, ir);
}

// D(σ), eq. 3 (plus L2 when `interreflection`). The σ-only factors are grouped on their own, so
// that a pass over many observations at one σ computes them once.
fn oren_nayar(t: OnTerms, sigma: f32, interreflection: bool) -> f32 {
    let s = sigma * sigma;
    var d = t.c * (1.0 - ON_C1_GAIN * (s / (s + ON_C1_SIGMA2))) + t.e * (s / (s + ON_C23_SIGMA2));
    if (interreflection) {
        d = d + t.ir * (s / (s + ON_L2_SIGMA2));
    }
    return d;
}

// ∂D/∂σ = 2σ ∂D/∂s, with ∂/∂s [s/(s+a)] = a/(s+a)².
fn oren_nayar_dsigma(t: OnTerms, sigma: f32, interreflection: bool) -> f32 {
    let s = sigma * sigma;
    let q1 = s + ON_C1_SIGMA2;
    let q2 = s + ON_C23_SIGMA2;
    var d = t.c * (-2.0 * sigma * ON_C1_GAIN * ON_C1_SIGMA2 / (q1 * q1)) + t.e * (2.0 * sigma * ON_C23_SIGMA2 / (q2 * q2));
    if (interreflection) {
        let q3 = s + ON_L2_SIGMA2;
        d = d + t.ir * (2.0 * sigma * ON_L2_SIGMA2 / (q3 * q3));
    }
    return d;
}
