// Oren–Nayar rough diffuse term D, paper eq. 3 (docs/model.md#oren-nayar), with ρ = E0 = 1, and the optional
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

// D and ∂D/∂σ are linear in an observation's terms, D = c·u.c + e·u.e [+ ir·u.ir], with factors u
// that depend on σ alone: a pass over many observations at one σ computes u once, and may scale it.
struct OnFactors {
    c: f32,
    e: f32,
    ir: f32,
}

// D(σ), eq. 3 (plus L2 when `interreflection`), from its σ-only factors.
fn oren_nayar_of(t: OnTerms, u: OnFactors, interreflection: bool) -> f32 {
    var d = t.c * u.c + t.e * u.e;
    if (interreflection) {
        d = d + t.ir * u.ir;
    }
    return d;
}

fn oren_nayar_scaled(u: OnFactors, scale: f32) -> OnFactors {
    return OnFactors(u.c * scale, u.e * scale, u.ir * scale);
}

// D's factors: with s = σ², 1 − 0.5 s/(s+0.33), s/(s+0.09), s/(s+0.13) (0 without L2).
fn oren_nayar_factors(sigma: f32, interreflection: bool) -> OnFactors {
    let s = sigma * sigma;
    var ir = 0.0;
    if (interreflection) {
        ir = s / (s + ON_L2_SIGMA2);
    }
    return OnFactors(1.0 - ON_C1_GAIN * (s / (s + ON_C1_SIGMA2)), s / (s + ON_C23_SIGMA2), ir);
}

// ∂D/∂σ's factors: 2σ ∂/∂s of D's, with ∂/∂s [s/(s+a)] = a/(s+a)².
fn oren_nayar_dsigma_factors(sigma: f32, interreflection: bool) -> OnFactors {
    let s = sigma * sigma;
    let q1 = s + ON_C1_SIGMA2;
    let q2 = s + ON_C23_SIGMA2;
    var ir = 0.0;
    if (interreflection) {
        let q3 = s + ON_L2_SIGMA2;
        ir = 2.0 * sigma * ON_L2_SIGMA2 / (q3 * q3);
    }
    return OnFactors(-2.0 * sigma * ON_C1_GAIN * ON_C1_SIGMA2 / (q1 * q1), 2.0 * sigma * ON_C23_SIGMA2 / (q2 * q2), ir);
}

// D(σ), eq. 3 (plus L2 when `interreflection`).
fn oren_nayar(t: OnTerms, sigma: f32, interreflection: bool) -> f32 {
    return oren_nayar_of(t, oren_nayar_factors(sigma, interreflection), interreflection);
}

// ∂D/∂σ.
fn oren_nayar_dsigma(t: OnTerms, sigma: f32, interreflection: bool) -> f32 {
    return oren_nayar_of(t, oren_nayar_dsigma_factors(sigma, interreflection), interreflection);
}
