// ---- generated for this batch by engine/src/gpu/fit/
const N_OBS: u32 = 4u;
const HAS_WEIGHTS: bool = true;
const GEOMETRY_PER_FIT: bool = false;
const INTERREFLECTION: bool = false;
const SIGMA_MIN: f32 = 1e-3;
const SIGMA_MAX: f32 = 1.5e0;
const N_STARTS: u32 = 6u;
const STARTS = array<f32, 6>(5e-2, 1e-1, 2e-1, 3.5e-1, 6e-1, 1e0);
const REFINE_ALL: bool = false;
const MAX_ITERATIONS: u32 = 30u;
const XTOL: f32 = 1e-6;
const FTOL: f32 = 1e-7;
const FIT_MODEL: u32 = 2u;
const LOBE_PROBE: bool = true;

const WEIGHTS_BOUND: bool = false;

fn solve() -> RgbChosen {
    return rgb_fit_model(FIT_MODEL);
}

const N_QUADS: u32 = 3u;

fn load_texel(i: u32) {
    let n = params.n_fits;
    let v0 = values[0u * n + i];
    let v1 = values[1u * n + i];
    let v2 = values[2u * n + i];
    YS[0u] = vec3<f32>(v0.x, v1.x, v2.x);
    YS[1u] = vec3<f32>(v0.y, v1.y, v2.y);
    YS[2u] = vec3<f32>(v0.z, v1.z, v2.z);
    YS[3u] = vec3<f32>(v0.w, v1.w, v2.w);
    {
        let masked = YS[0u] == vec3<f32>(-8.507059e37);
        WS[0u] = select(vec3<f32>(1.0), vec3<f32>(0.0), masked);
        YS[0u] = select(YS[0u], vec3<f32>(0.0), masked);
    }
    {
        let masked = YS[1u] == vec3<f32>(-8.507059e37);
        WS[1u] = select(vec3<f32>(1.0), vec3<f32>(0.0), masked);
        YS[1u] = select(YS[1u], vec3<f32>(0.0), masked);
    }
    {
        let masked = YS[2u] == vec3<f32>(-8.507059e37);
        WS[2u] = select(vec3<f32>(1.0), vec3<f32>(0.0), masked);
        YS[2u] = select(YS[2u], vec3<f32>(0.0), masked);
    }
    {
        let masked = YS[3u] == vec3<f32>(-8.507059e37);
        WS[3u] = select(vec3<f32>(1.0), vec3<f32>(0.0), masked);
        YS[3u] = select(YS[3u], vec3<f32>(0.0), masked);
    }
}

fn rgb_sums(sigma: f32, specular: bool) -> RgbSums {
    var t: RgbSums;
    let ts_scale = torrance_sparrow_exponent_scale(sigma);
    let d_factors = oren_nayar_factors(sigma, INTERREFLECTION);
    {
        let w = weight(0u);
        let y = YS[0u];
        let ts = TsTerms(1.2920856e0, 5.1763043e-2);
        let on = OnTerms(3.0357754e-1, -2.0884303e-2, 5.3186763e-2);
        var s = 0e0;
        if (specular) { s = torrance_sparrow_of(ts, ts_scale); }
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        t.ss += w * s * s;
        t.sd += w * s * d;
        t.dd += w * d * d;
        t.sy += w * s * y;
        t.dy += w * d * y;
        t.yy += w * y * y;
    }
    {
        let w = weight(1u);
        let y = YS[1u];
        let ts = TsTerms(1.3715845e0, 1.6678067e-1);
        let on = OnTerms(3.0357754e-1, 8.1732655e-3, 5.1005214e-2);
        var s = 0e0;
        if (specular) { s = torrance_sparrow_of(ts, ts_scale); }
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        t.ss += w * s * s;
        t.sd += w * s * d;
        t.dd += w * d * d;
        t.sy += w * s * y;
        t.dy += w * d * y;
        t.yy += w * y * y;
    }
    {
        let w = weight(2u);
        let y = YS[2u];
        let ts = TsTerms(1.4184916e0, 2.2952999e-1);
        let on = OnTerms(3.0357754e-1, 2.6161458e-2, 4.9656946e-2);
        var s = 0e0;
        if (specular) { s = torrance_sparrow_of(ts, ts_scale); }
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        t.ss += w * s * s;
        t.sd += w * s * d;
        t.dd += w * d * d;
        t.sy += w * s * y;
        t.dy += w * d * y;
        t.yy += w * y * y;
    }
    {
        let w = weight(3u);
        let y = YS[3u];
        let ts = TsTerms(2.9177008e0, 3.451206e-1);
        let on = OnTerms(3.0357754e-1, -3.3734743e-2, 5.3186763e-2);
        var s = 0e0;
        if (specular) { s = torrance_sparrow_of(ts, ts_scale); }
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        t.ss += w * s * s;
        t.sd += w * s * d;
        t.dd += w * d * d;
        t.sy += w * s * y;
        t.dy += w * d * y;
        t.yy += w * y * y;
    }
    return t;
}

fn rgb_normal(sigma: f32, x: vec4<f32>) -> RgbNormal {
    var t: RgbNormal;
    let ts_scale = torrance_sparrow_exponent_scale(sigma);
    let inv_sigma3 = 1e0 / (sigma * sigma * sigma);
    let d_factors = oren_nayar_factors(sigma, INTERREFLECTION);
    let dd_factors = oren_nayar_dsigma_factors(sigma, INTERREFLECTION);
    {
        let w = weight(0u);
        let y = YS[0u];
        let ts = TsTerms(1.2920856e0, 5.1763043e-2);
        let on = OnTerms(3.0357754e-1, -2.0884303e-2, 5.3186763e-2);
        let s = torrance_sparrow_of(ts, ts_scale);
        let s1 = torrance_sparrow_dsigma_of(s, ts, inv_sigma3);
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        let d1 = oren_nayar_of(on, dd_factors, INTERREFLECTION);
        let r = x.x * s + x.yzw * d - y;
        let j0 = x.x * s1 + x.yzw * d1;
        let wr = w * r;
        t.cost += 5e-1 * dot(wr, r);
        t.wsum += (w.x + w.y + w.z);
        t.n += dot(select(vec3<f32>(0.0), vec3<f32>(1.0), w > vec3<f32>(0.0)), vec3<f32>(1.0));
        t.pp00 += dot(w * j0, j0);
        t.pp01 += s * dot(w, j0);
        t.pp11 += s * s * (w.x + w.y + w.z);
        t.pa0 += w * j0 * d;
        t.pa1 += w * s * d;
        t.aa += w * d * d;
        t.gp0 += dot(wr, j0);
        t.gp1 += s * (wr.x + wr.y + wr.z);
        t.ga += wr * d;
    }
    {
        let w = weight(1u);
        let y = YS[1u];
        let ts = TsTerms(1.3715845e0, 1.6678067e-1);
        let on = OnTerms(3.0357754e-1, 8.1732655e-3, 5.1005214e-2);
        let s = torrance_sparrow_of(ts, ts_scale);
        let s1 = torrance_sparrow_dsigma_of(s, ts, inv_sigma3);
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        let d1 = oren_nayar_of(on, dd_factors, INTERREFLECTION);
        let r = x.x * s + x.yzw * d - y;
        let j0 = x.x * s1 + x.yzw * d1;
        let wr = w * r;
        t.cost += 5e-1 * dot(wr, r);
        t.wsum += (w.x + w.y + w.z);
        t.n += dot(select(vec3<f32>(0.0), vec3<f32>(1.0), w > vec3<f32>(0.0)), vec3<f32>(1.0));
        t.pp00 += dot(w * j0, j0);
        t.pp01 += s * dot(w, j0);
        t.pp11 += s * s * (w.x + w.y + w.z);
        t.pa0 += w * j0 * d;
        t.pa1 += w * s * d;
        t.aa += w * d * d;
        t.gp0 += dot(wr, j0);
        t.gp1 += s * (wr.x + wr.y + wr.z);
        t.ga += wr * d;
    }
    {
        let w = weight(2u);
        let y = YS[2u];
        let ts = TsTerms(1.4184916e0, 2.2952999e-1);
        let on = OnTerms(3.0357754e-1, 2.6161458e-2, 4.9656946e-2);
        let s = torrance_sparrow_of(ts, ts_scale);
        let s1 = torrance_sparrow_dsigma_of(s, ts, inv_sigma3);
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        let d1 = oren_nayar_of(on, dd_factors, INTERREFLECTION);
        let r = x.x * s + x.yzw * d - y;
        let j0 = x.x * s1 + x.yzw * d1;
        let wr = w * r;
        t.cost += 5e-1 * dot(wr, r);
        t.wsum += (w.x + w.y + w.z);
        t.n += dot(select(vec3<f32>(0.0), vec3<f32>(1.0), w > vec3<f32>(0.0)), vec3<f32>(1.0));
        t.pp00 += dot(w * j0, j0);
        t.pp01 += s * dot(w, j0);
        t.pp11 += s * s * (w.x + w.y + w.z);
        t.pa0 += w * j0 * d;
        t.pa1 += w * s * d;
        t.aa += w * d * d;
        t.gp0 += dot(wr, j0);
        t.gp1 += s * (wr.x + wr.y + wr.z);
        t.ga += wr * d;
    }
    {
        let w = weight(3u);
        let y = YS[3u];
        let ts = TsTerms(2.9177008e0, 3.451206e-1);
        let on = OnTerms(3.0357754e-1, -3.3734743e-2, 5.3186763e-2);
        let s = torrance_sparrow_of(ts, ts_scale);
        let s1 = torrance_sparrow_dsigma_of(s, ts, inv_sigma3);
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        let d1 = oren_nayar_of(on, dd_factors, INTERREFLECTION);
        let r = x.x * s + x.yzw * d - y;
        let j0 = x.x * s1 + x.yzw * d1;
        let wr = w * r;
        t.cost += 5e-1 * dot(wr, r);
        t.wsum += (w.x + w.y + w.z);
        t.n += dot(select(vec3<f32>(0.0), vec3<f32>(1.0), w > vec3<f32>(0.0)), vec3<f32>(1.0));
        t.pp00 += dot(w * j0, j0);
        t.pp01 += s * dot(w, j0);
        t.pp11 += s * s * (w.x + w.y + w.z);
        t.pa0 += w * j0 * d;
        t.pa1 += w * s * d;
        t.aa += w * d * d;
        t.gp0 += dot(wr, j0);
        t.gp1 += s * (wr.x + wr.y + wr.z);
        t.ga += wr * d;
    }
    return t;
}

fn rgb_lambert_normal(a: vec3<f32>) -> RgbNormal {
    var t: RgbNormal;
    for (var j = 0u; j < N_OBS; j++) {
        let w = weight(j);
        let y = YS[j];
        let o0 = observation(j, 0u);
        let o1 = observation(j, 1u);
        let ts = TsTerms(o0.x, o0.y);
        let on = OnTerms(o0.z, o0.w, o1.x);
        let l = on.c;
        let r = a * l - y;
        let wr = w * r;
        t.cost += 5e-1 * dot(wr, r);
        t.wsum += (w.x + w.y + w.z);
        t.n += dot(select(vec3<f32>(0.0), vec3<f32>(1.0), w > vec3<f32>(0.0)), vec3<f32>(1.0));
        t.aa += w * l * l;
        t.ga += wr * l;
    }
    return t;
}

