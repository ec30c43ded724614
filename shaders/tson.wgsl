// The TSON model, paper eq. 4 (docs/model.md#the-combination): L = k·S + (1 − k)·D, 0 ≤ k ≤ 1.
//
// ObservationGeometry holds everything that depends only on the light and view directions; the
// engine computes the same struct in f64 on the CPU (engine/src/model/tson.rs), so a fit can upload
// it once for all texels that share the directions.

struct ObservationGeometry {
    ts: TsTerms,
    on: OnTerms,
    cos_theta_i: f32,
}

fn observation_geometry(l: vec3<f32>, v: vec3<f32>) -> ObservationGeometry {
    return ObservationGeometry(torrance_sparrow_terms(l, v), oren_nayar_terms(l, v), cos_theta(l));
}

fn tson(g: ObservationGeometry, sigma: f32, k: f32, interreflection: bool) -> f32 {
    return k * torrance_sparrow(g.ts, sigma) + (1.0 - k) * oren_nayar(g.on, sigma, interreflection);
}

// ∂L/∂σ.
fn tson_dsigma(g: ObservationGeometry, sigma: f32, k: f32, interreflection: bool) -> f32 {
    return k * torrance_sparrow_dsigma(g.ts, sigma)
        + (1.0 - k) * oren_nayar_dsigma(g.on, sigma, interreflection);
}

// ∂L/∂k = S − D.
fn tson_dk(g: ObservationGeometry, sigma: f32, interreflection: bool) -> f32 {
    return torrance_sparrow(g.ts, sigma) - oren_nayar(g.on, sigma, interreflection);
}

// The radiance of one of the models (MODEL_* constants) for unit head-on irradiance.
fn model_radiance(model: u32, g: ObservationGeometry, sigma: f32, k: f32, interreflection: bool) -> f32 {
    switch model {
        case MODEL_TORRANCE_SPARROW: { return torrance_sparrow(g.ts, sigma); }
        case MODEL_OREN_NAYAR: { return oren_nayar(g.on, sigma, interreflection); }
        case MODEL_LAMBERT: { return lambert(g.cos_theta_i); }
        default: { return tson(g, sigma, k, interreflection); }
    }
}

// The value a caller asked for (docs/model.md#the-combination and #normalized-radiance): radiance, or BRDF (radiance / cos θi) with
// FLAG_BRDF; with FLAG_NORMALIZED, divided by the same quantity at the normal view (θr = 0).
fn model_value(model: u32, flags: u32, l: vec3<f32>, v: vec3<f32>, sigma: f32, k: f32) -> f32 {
    let interreflection = (flags & FLAG_INTERREFLECTION) != 0u;
    var value = model_radiance(model, observation_geometry(l, v), sigma, k, interreflection);
    if ((flags & FLAG_NORMALIZED) != 0u) {
        // Same light, so the BRDF's 1/cos θi cancels.
        let n = vec3<f32>(0.0, 0.0, 1.0);
        return value / model_radiance(model, observation_geometry(l, n), sigma, k, interreflection);
    }
    if ((flags & FLAG_BRDF) != 0u) {
        value = value / cos_theta(l);
    }
    return value;
}
