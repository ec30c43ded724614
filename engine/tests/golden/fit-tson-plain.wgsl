// ---- generated for this batch by engine/src/gpu/fit/
const N_OBS: u32 = 4u;
const HAS_WEIGHTS: bool = false;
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

fn solve(base: u32) -> Chosen {
    return fit_fixed(base);
}

fn solver(base: u32, model: u32, only_start: u32) -> Chosen {
    return plain(base, model, REFINE_ALL, only_start);
}

const N_QUADS: u32 = 1u;

fn load_fit(i: u32) {
    let n = params.n_fits;
    let v0 = values[0u * n + i];
    YS[0u] = v0.x;
    YS[1u] = v0.y;
    YS[2u] = v0.z;
    YS[3u] = v0.w;
}

fn start_sigma(i: u32) -> f32 {
    var sigma = STARTS[0];
    sigma = select(sigma, STARTS[1], i == 1u);
    sigma = select(sigma, STARTS[2], i == 2u);
    sigma = select(sigma, STARTS[3], i == 3u);
    sigma = select(sigma, STARTS[4], i == 4u);
    sigma = select(sigma, STARTS[5], i == 5u);
    return sigma;
}

fn sums(base: u32, sigma_s: f32, sigma_d: f32, specular: bool) -> ValueSums {
    var t: ValueSums;
    let ts_scale = torrance_sparrow_exponent_scale(sigma_s);
    let d_factors = oren_nayar_factors(sigma_d, INTERREFLECTION);
    for (var j = 0u; j < N_OBS; j++) {
        let y = YS[j];
        let o0 = observation(j, 0u);
        let o1 = observation(j, 1u);
        let ts = TsTerms(o0.x, o0.y);
        let on = OnTerms(o0.z, o0.w, o1.x);
        let s = torrance_sparrow_of(ts, ts_scale);
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        t.ss += s * s;
        t.sd += s * d;
        t.dd += d * d;
        t.sy += s * y;
        t.dy += d * y;
        t.yy += y * y;
    }
    return t;
}

fn start_sums(base: u32, specular: bool) -> array<ValueSums, N_STARTS> {
    var yy = 0.0;
    var ty0 = 0.0;
    var ty1 = 0.0;
    var sy0 = 0.0;
    var sy1 = 0.0;
    var sy2 = 0.0;
    var sy3 = 0.0;
    var sy4 = 0.0;
    var sy5 = 0.0;
    {
        let wy = YS[0u];
        yy += YS[0u] * YS[0u];
        ty0 += 3.0357754e-1 * wy;
        ty1 += -2.0884303e-2 * wy;
        if (specular) {
            sy0 += 4.1229756e-5 * wy;
            sy1 += 9.711161e-2 * wy;
            sy2 += 6.7652875e-1 * wy;
            sy3 += 1.0460069e0 * wy;
            sy4 += 1.2024541e0 * wy;
            sy5 += 1.2590736e0 * wy;
        }
    }
    {
        let wy = YS[1u];
        yy += YS[1u] * YS[1u];
        ty0 += 3.0357754e-1 * wy;
        ty1 += 8.1732655e-3 * wy;
        if (specular) {
            sy0 += 4.475469e-15 * wy;
            sy1 += 3.278133e-4 * wy;
            sy2 += 1.7053895e-1 * wy;
            sy3 += 6.9435585e-1 * wy;
            sy4 += 1.0879844e0 * wy;
            sy5 += 1.2618468e0 * wy;
        }
    }
    {
        let wy = YS[2u];
        yy += YS[2u] * YS[2u];
        ty0 += 3.0357754e-1 * wy;
        ty1 += 2.6161458e-2 * wy;
        if (specular) {
            sy0 += 1.6409901e-20 * wy;
            sy1 += 1.4711148e-5 * wy;
            sy2 += 8.049738e-2 * wy;
            sy3 += 5.558465e-1 * wy;
            sy4 += 1.0312817e0 * wy;
            sy5 += 1.2646925e0 * wy;
        }
    }
    {
        let wy = YS[3u];
        yy += YS[3u] * YS[3u];
        ty0 += 3.0357754e-1 * wy;
        ty1 += -3.3734743e-2 * wy;
        if (specular) {
            sy0 += 3.0778482e-30 * wy;
            sy1 += 9.350662e-8 * wy;
            sy2 += 3.9038323e-2 * wy;
            sy3 += 7.1329534e-1 * wy;
            sy4 += 1.8066273e0 * wy;
            sy5 += 2.4552672e0 * wy;
        }
    }
    return array<ValueSums, N_STARTS>(
        ValueSums(1.6998927e-9, 1.2446101e-5, 3.6554086e-1, sy0, 9.962406e-1 * ty0 + 2.7027028e-2 * ty1, yy),
        ValueSums(9.430773e-3, 2.8947338e-2, 3.566845e-1, sy1, 9.852941e-1 * ty0 + 1e-1 * ty1, yy),
        ValueSums(4.947785e-1, 2.7390182e-1, 3.2649723e-1, sy2, 9.459459e-1 * ty0 + 3.0769232e-1 * ty1, yy),
        ValueSums(2.394016e0, 7.7514136e-1, 2.7022877e-1, sy3, 8.646409e-1 * ty0 + 5.7647055e-1 * ty1, yy),
        ValueSums(6.9570503e0, 1.110567e0, 1.9559754e-1, sy4, 7.3913044e-1 * ty0 + 8e-1 * ty1, yy),
        ValueSums(1.0805307e1, 1.1220423e0, 1.3847229e-1, sy5, 6.2406015e-1 * ty0 + 9.174312e-1 * ty1, yy),
    );
}

fn probe_sums(base: u32, sigma_d: f32) -> array<ValueSums, N_STARTS> {
    var all: array<ValueSums, N_STARTS>;
    for (var i = 0u; i < N_STARTS; i++) {
        let sigma = start_sigma(i);
        all[i] = sums(base, sigma, sigma_d, true);
    }
    return all;
}

fn sums_full_tson(base: u32, sigma: f32, xhat: vec2<f32>) -> Sums {
    var t: Sums;
    let ts_scale = torrance_sparrow_exponent_scale(sigma);
    let inv_sigma3 = 1e0 / (sigma * sigma * sigma);
    let d_factors = oren_nayar_factors(sigma, INTERREFLECTION);
    let dd_factors = oren_nayar_dsigma_factors(sigma, INTERREFLECTION);
    for (var j = 0u; j < N_OBS; j++) {
        let y = YS[j];
        let o0 = observation(j, 0u);
        let o1 = observation(j, 1u);
        let ts = TsTerms(o0.x, o0.y);
        let on = OnTerms(o0.z, o0.w, o1.x);
        let s = torrance_sparrow_of(ts, ts_scale);
        let s1 = torrance_sparrow_dsigma_of(s, ts, inv_sigma3);
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        let d1 = oren_nayar_of(on, dd_factors, INTERREFLECTION);
        let r = xhat.x * s + xhat.y * d - y;
        t.ss += s * s;
        t.sd += s * d;
        t.dd += d * d;
        t.sy += s * y;
        t.dy += d * y;
        t.yy += y * y;
        t.s1s += s1 * s;
        t.s1d += s1 * d;
        t.d1s += d1 * s;
        t.d1d += d1 * d;
        t.s1s1 += s1 * s1;
        t.s1d1 += s1 * d1;
        t.d1d1 += d1 * d1;
        t.rr += r * r;
        t.sr += s * r;
        t.dr += d * r;
        t.s1r += s1 * r;
        t.d1r += d1 * r;
    }
    return t;
}

fn sums_full_on(base: u32, sigma: f32, xhat: vec2<f32>) -> Sums {
    var t: Sums;
    let ts_scale = torrance_sparrow_exponent_scale(sigma);
    let inv_sigma3 = 1e0 / (sigma * sigma * sigma);
    let d_factors = oren_nayar_factors(sigma, INTERREFLECTION);
    let dd_factors = oren_nayar_dsigma_factors(sigma, INTERREFLECTION);
    for (var j = 0u; j < N_OBS; j++) {
        let y = YS[j];
        let o0 = observation(j, 0u);
        let o1 = observation(j, 1u);
        let ts = TsTerms(o0.x, o0.y);
        let on = OnTerms(o0.z, o0.w, o1.x);
        let s = 0e0;
        let s1 = 0e0;
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        let d1 = oren_nayar_of(on, dd_factors, INTERREFLECTION);
        let r = xhat.x * s + xhat.y * d - y;
        t.ss += s * s;
        t.sd += s * d;
        t.dd += d * d;
        t.sy += s * y;
        t.dy += d * y;
        t.yy += y * y;
        t.s1s += s1 * s;
        t.s1d += s1 * d;
        t.d1s += d1 * s;
        t.d1d += d1 * d;
        t.s1s1 += s1 * s1;
        t.s1d1 += s1 * d1;
        t.d1d1 += d1 * d1;
        t.rr += r * r;
        t.sr += s * r;
        t.dr += d * r;
        t.s1r += s1 * r;
        t.d1r += d1 * r;
    }
    return t;
}

fn normal_tson(base: u32, sigma: f32, k: f32, a: f32) -> Normal {
    var t: Normal;
    let m = 1e0 - k;
    let ak_per_sigma3 = a * k / (sigma * sigma * sigma);
    let am_dd = oren_nayar_scaled(oren_nayar_dsigma_factors(sigma, INTERREFLECTION), a * m);
    let ts_scale = torrance_sparrow_exponent_scale(sigma);
    let d_factors = oren_nayar_factors(sigma, INTERREFLECTION);
    {
        let y = YS[0u];
        let ts = TsTerms(1.2920856e0, 5.1763043e-2);
        let on = OnTerms(3.0357754e-1, -2.0884303e-2, 5.3186763e-2);
        let s = torrance_sparrow_of(ts, ts_scale);
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        let l = k * s + m * d;
        let pred = a * l;
        let j0 = torrance_sparrow_dsigma_of(s, ts, ak_per_sigma3) + oren_nayar_of(on, am_dd, INTERREFLECTION);
        let j1 = a * (s - d);
        let j2 = l;
        let r = pred - y;
        t.cost += r * r;
        t.j00 += j0 * j0;
        t.j01 += j0 * j1;
        t.j02 += j0 * j2;
        t.j11 += j1 * j1;
        t.j12 += j1 * j2;
        t.j22 += j2 * j2;
        t.g0 += j0 * r;
        t.g1 += j1 * r;
        t.g2 += j2 * r;
    }
    {
        let y = YS[1u];
        let ts = TsTerms(1.3715845e0, 1.6678067e-1);
        let on = OnTerms(3.0357754e-1, 8.1732655e-3, 5.1005214e-2);
        let s = torrance_sparrow_of(ts, ts_scale);
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        let l = k * s + m * d;
        let pred = a * l;
        let j0 = torrance_sparrow_dsigma_of(s, ts, ak_per_sigma3) + oren_nayar_of(on, am_dd, INTERREFLECTION);
        let j1 = a * (s - d);
        let j2 = l;
        let r = pred - y;
        t.cost += r * r;
        t.j00 += j0 * j0;
        t.j01 += j0 * j1;
        t.j02 += j0 * j2;
        t.j11 += j1 * j1;
        t.j12 += j1 * j2;
        t.j22 += j2 * j2;
        t.g0 += j0 * r;
        t.g1 += j1 * r;
        t.g2 += j2 * r;
    }
    {
        let y = YS[2u];
        let ts = TsTerms(1.4184916e0, 2.2952999e-1);
        let on = OnTerms(3.0357754e-1, 2.6161458e-2, 4.9656946e-2);
        let s = torrance_sparrow_of(ts, ts_scale);
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        let l = k * s + m * d;
        let pred = a * l;
        let j0 = torrance_sparrow_dsigma_of(s, ts, ak_per_sigma3) + oren_nayar_of(on, am_dd, INTERREFLECTION);
        let j1 = a * (s - d);
        let j2 = l;
        let r = pred - y;
        t.cost += r * r;
        t.j00 += j0 * j0;
        t.j01 += j0 * j1;
        t.j02 += j0 * j2;
        t.j11 += j1 * j1;
        t.j12 += j1 * j2;
        t.j22 += j2 * j2;
        t.g0 += j0 * r;
        t.g1 += j1 * r;
        t.g2 += j2 * r;
    }
    {
        let y = YS[3u];
        let ts = TsTerms(2.9177008e0, 3.451206e-1);
        let on = OnTerms(3.0357754e-1, -3.3734743e-2, 5.3186763e-2);
        let s = torrance_sparrow_of(ts, ts_scale);
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        let l = k * s + m * d;
        let pred = a * l;
        let j0 = torrance_sparrow_dsigma_of(s, ts, ak_per_sigma3) + oren_nayar_of(on, am_dd, INTERREFLECTION);
        let j1 = a * (s - d);
        let j2 = l;
        let r = pred - y;
        t.cost += r * r;
        t.j00 += j0 * j0;
        t.j01 += j0 * j1;
        t.j02 += j0 * j2;
        t.j11 += j1 * j1;
        t.j12 += j1 * j2;
        t.j22 += j2 * j2;
        t.g0 += j0 * r;
        t.g1 += j1 * r;
        t.g2 += j2 * r;
    }
    t.cost = 5e-1 * t.cost;
    t.wsum = f32(N_OBS);
    t.n = f32(N_OBS);
    return t;
}

fn normal_on(base: u32, sigma: f32, a: f32) -> Normal {
    var t: Normal;
    let a_dd = oren_nayar_scaled(oren_nayar_dsigma_factors(sigma, INTERREFLECTION), a);
    let d_factors = oren_nayar_factors(sigma, INTERREFLECTION);
    for (var j = 0u; j < N_OBS; j++) {
        let y = YS[j];
        let o0 = observation(j, 0u);
        let o1 = observation(j, 1u);
        let ts = TsTerms(o0.x, o0.y);
        let on = OnTerms(o0.z, o0.w, o1.x);
        let d = oren_nayar_of(on, d_factors, INTERREFLECTION);
        let pred = a * d;
        let j0 = oren_nayar_of(on, a_dd, INTERREFLECTION);
        let j1 = -pred;
        let j2 = d;
        let r = pred - y;
        t.cost += r * r;
        t.j00 += j0 * j0;
        t.j01 += j0 * j1;
        t.j02 += j0 * j2;
        t.j11 += j1 * j1;
        t.j12 += j1 * j2;
        t.j22 += j2 * j2;
        t.g0 += j0 * r;
        t.g1 += j1 * r;
        t.g2 += j2 * r;
    }
    t.cost = 5e-1 * t.cost;
    t.wsum = f32(N_OBS);
    t.n = f32(N_OBS);
    return t;
}

fn normal_lambert(base: u32, a: f32) -> Normal {
    var t: Normal;
    for (var j = 0u; j < N_OBS; j++) {
        let y = YS[j];
        let o0 = observation(j, 0u);
        let o1 = observation(j, 1u);
        let ts = TsTerms(o0.x, o0.y);
        let on = OnTerms(o0.z, o0.w, o1.x);
        let c = on.c;
        let pred = a * c;
        let j0 = 0e0;
        let j1 = 0e0;
        let j2 = c;
        let r = pred - y;
        t.cost += r * r;
        t.j00 += j0 * j0;
        t.j01 += j0 * j1;
        t.j02 += j0 * j2;
        t.j11 += j1 * j1;
        t.j12 += j1 * j2;
        t.j22 += j2 * j2;
        t.g0 += j0 * r;
        t.g1 += j1 * r;
        t.g2 += j2 * r;
    }
    t.cost = 5e-1 * t.cost;
    t.wsum = f32(N_OBS);
    t.n = f32(N_OBS);
    return t;
}

