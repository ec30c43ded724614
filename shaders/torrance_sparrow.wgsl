// Torrance–Sparrow specular term S, paper eqs. 1–2 (docs/model.md#torrance-sparrow), with F = c = 1.
//
//   S = G · exp(−θa² / (2σ²)) / (cos θr · cos θa),   h = normalize(l + v), cos θa = n·h.
//
// The direction-only part is hoisted into TsTerms (computed once per observation, shared by
// every σ); the σ-dependent part is one exp.

struct TsTerms {
    // G / (cos θr · cos θa): bounded everywhere on the hemisphere (see torrance_sparrow_terms).
    gain: f32,
    // θa², the squared angle between the half vector and the normal.
    theta_a2: f32,
}

fn torrance_sparrow_terms(l: vec3<f32>, v: vec3<f32>) -> TsTerms {
    // Degenerate case: l = −v has no half vector (only both at grazing, opposite); no facet reflects.
    let sum = l + v;
    let len = length(sum);
    if (len <= 0.0) {
        return TsTerms(0.0, 0.0);
    }
    let h = sum / len;
    // v·h = l·h = |l + v| / 2 exactly, since |l + v|² = 2 + 2 l·v.
    let vh = 0.5 * len;
    let nh = cos_theta(h);
    let nl = cos_theta(l);
    let nv = cos_theta(v);
    let theta_a = polar_angle(h);
    // Eq. 1: G = min(1, 2(n·h)(n·l)/(v·h), 2(n·h)(n·v)/(v·h)). Divided by cos θr · cos θa it is
    // 0/0 at grazing, so each branch is evaluated in its reduced form.
    let m = min(nl, nv);
    var gain: f32;
    if (2.0 * nh * m < vh) {
        if (nv <= nl) {
            gain = 2.0 / vh; // masking: G/(cos θr cos θa) = 2/(v·h)
        } else {
            gain = 2.0 * nl / (vh * nv); // shadowing
        }
    } else {
        gain = 1.0 / (nv * nh); // G = 1; here n·v ≥ m > 0 and n·h > 0
    }
    return TsTerms(gain, theta_a * theta_a);
}

// S(σ), eq. 2. Every σ-only factor is grouped on its own, so that a pass over many observations
// at one σ computes it once (compilers may not re-associate a division away).
fn torrance_sparrow(t: TsTerms, sigma: f32) -> f32 {
    return torrance_sparrow_of(t, torrance_sparrow_exponent_scale(sigma));
}

// The σ-only factor of the exponent, −1/(2σ²): a pass over many observations at one σ computes it
// once (engine/src/gpu/fit/codegen.rs).
fn torrance_sparrow_exponent_scale(sigma: f32) -> f32 {
    return -0.5 / (sigma * sigma);
}

fn torrance_sparrow_of(t: TsTerms, exponent_scale: f32) -> f32 {
    return t.gain * exp(t.theta_a2 * exponent_scale);
}

// ∂S/∂σ = S · θa² / σ³.
fn torrance_sparrow_dsigma(t: TsTerms, sigma: f32) -> f32 {
    return torrance_sparrow_dsigma_of(torrance_sparrow(t, sigma), t, 1.0 / (sigma * sigma * sigma));
}

// ∂S/∂σ times a scale, from S at σ (`s`) and scale/σ³ (σ-only: a pass over many observations
// computes it once).
fn torrance_sparrow_dsigma_of(s: f32, t: TsTerms, scale_per_sigma3: f32) -> f32 {
    return s * (t.theta_a2 * scale_per_sigma3);
}
