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
const FIT_MODEL: u32 = 3u;
const LOBE_PROBE: bool = true;

const WEIGHTS_BOUND: bool = true;

fn solve(base: u32) -> Chosen {
    return fit_auto(base);
}

fn solver(base: u32, model: u32, only_start: u32) -> Chosen {
    return plain(base, model, REFINE_ALL, only_start);
}

var<private> FIT_WSUM: f32;
var<private> FIT_N: f32;

const N_QUADS: u32 = 1u;

fn load_fit(i: u32) {
    let n = params.n_fits;
    let v0 = values[0u * n + i];
    YS[0u] = v0.x;
    YS[1u] = v0.y;
    YS[2u] = v0.z;
    YS[3u] = v0.w;
    let w0 = weights[0u * n + i];
    WS[0u] = w0.x;
    WS[1u] = w0.y;
    WS[2u] = w0.z;
    WS[3u] = w0.w;
    var wsum = 0.0;
    var n_valid = 0.0;
    {
        let w = WS[0u];
        wsum += w;
        n_valid += select(0.0, 1.0, w > 0.0);
        WS[0u] = sqrt(w);
        YS[0u] = WS[0u] * YS[0u];
    }
    {
        let w = WS[1u];
        wsum += w;
        n_valid += select(0.0, 1.0, w > 0.0);
        WS[1u] = sqrt(w);
        YS[1u] = WS[1u] * YS[1u];
    }
    {
        let w = WS[2u];
        wsum += w;
        n_valid += select(0.0, 1.0, w > 0.0);
        WS[2u] = sqrt(w);
        YS[2u] = WS[2u] * YS[2u];
    }
    {
        let w = WS[3u];
        wsum += w;
        n_valid += select(0.0, 1.0, w > 0.0);
        WS[3u] = sqrt(w);
        YS[3u] = WS[3u] * YS[3u];
    }
    FIT_WSUM = wsum;
    FIT_N = n_valid;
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
        let w = weight(j);
        let y = YS[j];
        let o0 = observation(j, 0u);
        let o1 = observation(j, 1u);
        let ts = TsTerms(o0.x, o0.y);
        let on = OnTerms(o0.z, o0.w, o1.x);
        var s = 0e0;
        if (specular) { s = w * torrance_sparrow_of(ts, ts_scale); }
        let d = w * oren_nayar_of(on, d_factors, INTERREFLECTION);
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
    var tt00 = 0.0;
    var tt01 = 0.0;
    var tt11 = 0.0;
    var sy0 = 0.0;
    var ss0 = 0.0;
    var sd0 = 0.0;
    var sy1 = 0.0;
    var ss1 = 0.0;
    var sd1 = 0.0;
    var sy2 = 0.0;
    var ss2 = 0.0;
    var sd2 = 0.0;
    var sy3 = 0.0;
    var ss3 = 0.0;
    var sd3 = 0.0;
    var sy4 = 0.0;
    var ss4 = 0.0;
    var sd4 = 0.0;
    var sy5 = 0.0;
    var ss5 = 0.0;
    var sd5 = 0.0;
    {
        let w = weight(0u);
        let w2 = w * w;
        let wy = w * YS[0u];
        yy += YS[0u] * YS[0u];
        ty0 += 3.0357754e-1 * wy;
        ty1 += -2.0884303e-2 * wy;
        tt00 += 9.2159316e-2 * w2;
        tt01 += -6.3400054e-3 * w2;
        tt11 += 4.361541e-4 * w2;
        if (specular) {
            sy0 += 4.1229756e-5 * wy;
            ss0 += 1.6998927e-9 * w2;
            sd0 += 1.2446101e-5 * w2;
            sy1 += 9.711161e-2 * wy;
            ss1 += 9.4306655e-3 * w2;
            sd1 += 2.884455e-2 * w2;
            sy2 += 6.7652875e-1 * wy;
            ss2 += 4.5769116e-1 * w2;
            sd2 += 1.8993004e-1 * w2;
            sy3 += 1.0460069e0 * wy;
            ss3 += 1.0941304e0 * w2;
            sd3 += 2.619686e-1 * w2;
            sy4 += 1.2024541e0 * wy;
            ss4 += 1.445896e0 * w2;
            sd4 += 2.4972081e-1 * w2;
            sy5 += 1.2590736e0 * wy;
            ss5 += 1.5852662e0 * w2;
            sd5 += 2.1440856e-1 * w2;
        }
    }
    {
        let w = weight(1u);
        let w2 = w * w;
        let wy = w * YS[1u];
        yy += YS[1u] * YS[1u];
        ty0 += 3.0357754e-1 * wy;
        ty1 += 8.1732655e-3 * wy;
        tt00 += 9.2159316e-2 * w2;
        tt01 += 2.4812196e-3 * w2;
        tt11 += 6.680226e-5 * w2;
        if (specular) {
            sy0 += 4.475469e-15 * wy;
            ss0 += 2.0029822e-29 * w2;
            sd0 += 1.3545327e-15 * w2;
            sy1 += 3.278133e-4 * wy;
            ss1 += 1.0746157e-7 * w2;
            sd1 += 9.83212e-5 * w2;
            sy2 += 1.7053895e-1 * wy;
            ss2 += 2.9083533e-2 * w2;
            sd2 += 4.94022e-2 * w2;
            sy3 += 6.9435585e-1 * wy;
            ss3 += 4.8213e-1 * w2;
            sd3 += 1.8552993e-1 * w2;
            sy4 += 1.0879844e0 * wy;
            ss4 += 1.1837102e0 * w2;
            sd4 += 2.5123957e-1 * w2;
            sy5 += 1.2618468e0 * wy;
            ss5 += 1.5922574e0 * w2;
            sd5 += 2.4851952e-1 * w2;
        }
    }
    {
        let w = weight(2u);
        let w2 = w * w;
        let wy = w * YS[2u];
        yy += YS[2u] * YS[2u];
        ty0 += 3.0357754e-1 * wy;
        ty1 += 2.6161458e-2 * wy;
        tt00 += 9.2159316e-2 * w2;
        tt01 += 7.942031e-3 * w2;
        tt11 += 6.844219e-4 * w2;
        if (specular) {
            sy0 += 1.6409901e-20 * wy;
            ss0 += 2.69285e-40 * w2;
            sd0 += 4.9745523e-21 * w2;
            sy1 += 1.4711148e-5 * wy;
            ss1 += 2.1641788e-10 * w2;
            sd1 += 4.4387843e-6 * w2;
            sy2 += 8.049738e-2 * wy;
            ss2 += 6.479827e-3 * w2;
            sd2 += 2.3764243e-2 * w2;
            sy3 += 5.558465e-1 * wy;
            ss3 += 3.0896536e-1 * w2;
            sd3 += 1.5428457e-1 * w2;
            sy4 += 1.0312817e0 * wy;
            ss4 += 1.063542e0 * w2;
            sd4 += 2.5298637e-1 * w2;
            sy5 += 1.2646925e0 * wy;
            ss5 += 1.5994473e0 * w2;
            sd5 += 2.6995113e-1 * w2;
        }
    }
    {
        let w = weight(3u);
        let w2 = w * w;
        let wy = w * YS[3u];
        yy += YS[3u] * YS[3u];
        ty0 += 3.0357754e-1 * wy;
        ty1 += -3.3734743e-2 * wy;
        tt00 += 9.2159316e-2 * w2;
        tt01 += -1.024111e-2 * w2;
        tt11 += 1.1380329e-3 * w2;
        if (specular) {
            sy0 += 3.0778482e-30 * wy;
            ss0 += 0e0 * w2;
            sd0 += 9.280467e-31 * w2;
            sy1 += 9.350662e-8 * wy;
            ss1 += 8.743488e-15 * w2;
            sd1 += 2.7653618e-8 * w2;
            sy2 += 3.9038323e-2 * wy;
            ss2 += 1.5239906e-3 * w2;
            sd2 += 1.080534e-2 * w2;
            sy3 += 7.1329534e-1 * wy;
            ss3 += 5.0879025e-1 * w2;
            sd3 += 1.733582e-1 * w2;
            sy4 += 1.8066273e0 * wy;
            ss4 += 3.2639022e0 * w2;
            sd4 += 3.5662028e-1 * w2;
            sy5 += 2.4552672e0 * wy;
            ss5 += 6.028337e0 * w2;
            sd5 += 3.8916314e-1 * w2;
        }
    }
    return array<ValueSums, N_STARTS>(
        ValueSums(ss0, sd0, 9.9249536e-1 * tt00 + 5.3850845e-2 * tt01 + 7.304602e-4 * tt11, sy0, 9.962406e-1 * ty0 + 2.7027028e-2 * ty1, yy),
        ValueSums(ss1, sd1, 9.708045e-1 * tt00 + 1.9705883e-1 * tt01 + 1.0000001e-2 * tt11, sy1, 9.852941e-1 * ty0 + 1e-1 * ty1, yy),
        ValueSums(ss2, sd2, 8.948137e-1 * tt00 + 5.821206e-1 * tt01 + 9.467456e-2 * tt11, sy2, 9.459459e-1 * ty0 + 3.0769232e-1 * ty1, yy),
        ValueSums(ss3, sd3, 7.476039e-1 * tt00 + 9.9688005e-1 * tt01 + 3.3231834e-1 * tt11, sy3, 8.646409e-1 * ty0 + 5.7647055e-1 * ty1, yy),
        ValueSums(ss4, sd4, 5.4631376e-1 * tt00 + 1.1826087e0 * tt01 + 6.4000005e-1 * tt11, sy4, 7.3913044e-1 * ty0 + 8e-1 * ty1, yy),
        ValueSums(ss5, sd5, 3.8945106e-1 * tt00 + 1.1450645e0 * tt01 + 8.4168e-1 * tt11, sy5, 6.2406015e-1 * ty0 + 9.174312e-1 * ty1, yy),
    );
}

fn probe_sums(base: u32, sigma_d: f32) -> array<ValueSums, N_STARTS> {
    let d_factors = oren_nayar_factors(sigma_d, INTERREFLECTION);
    var yy = 0.0;
    var dd = 0.0;
    var dy = 0.0;
    var sy0 = 0.0;
    var sd0 = 0.0;
    var ss0 = 0.0;
    var sy1 = 0.0;
    var sd1 = 0.0;
    var ss1 = 0.0;
    var sy2 = 0.0;
    var sd2 = 0.0;
    var ss2 = 0.0;
    var sy3 = 0.0;
    var sd3 = 0.0;
    var ss3 = 0.0;
    var sy4 = 0.0;
    var sd4 = 0.0;
    var ss4 = 0.0;
    var sy5 = 0.0;
    var sd5 = 0.0;
    var ss5 = 0.0;
    {
        let w = weight(0u);
        let w2 = w * w;
        let y = YS[0u];
        let d = w * oren_nayar_of(OnTerms(3.0357754e-1, -2.0884303e-2, 5.3186763e-2), d_factors, INTERREFLECTION);
        let wd = w * d;
        let wy = w * y;
        yy += y * y;
        dd += d * d;
        dy += d * y;
        sy0 += 4.1229756e-5 * wy;
        sd0 += 4.1229756e-5 * wd;
        ss0 += 1.6998927e-9 * w2;
        sy1 += 9.711161e-2 * wy;
        sd1 += 9.711161e-2 * wd;
        ss1 += 9.4306655e-3 * w2;
        sy2 += 6.7652875e-1 * wy;
        sd2 += 6.7652875e-1 * wd;
        ss2 += 4.5769116e-1 * w2;
        sy3 += 1.0460069e0 * wy;
        sd3 += 1.0460069e0 * wd;
        ss3 += 1.0941304e0 * w2;
        sy4 += 1.2024541e0 * wy;
        sd4 += 1.2024541e0 * wd;
        ss4 += 1.445896e0 * w2;
        sy5 += 1.2590736e0 * wy;
        sd5 += 1.2590736e0 * wd;
        ss5 += 1.5852662e0 * w2;
    }
    {
        let w = weight(1u);
        let w2 = w * w;
        let y = YS[1u];
        let d = w * oren_nayar_of(OnTerms(3.0357754e-1, 8.1732655e-3, 5.1005214e-2), d_factors, INTERREFLECTION);
        let wd = w * d;
        let wy = w * y;
        yy += y * y;
        dd += d * d;
        dy += d * y;
        sy0 += 4.475469e-15 * wy;
        sd0 += 4.475469e-15 * wd;
        ss0 += 2.0029822e-29 * w2;
        sy1 += 3.278133e-4 * wy;
        sd1 += 3.278133e-4 * wd;
        ss1 += 1.0746157e-7 * w2;
        sy2 += 1.7053895e-1 * wy;
        sd2 += 1.7053895e-1 * wd;
        ss2 += 2.9083533e-2 * w2;
        sy3 += 6.9435585e-1 * wy;
        sd3 += 6.9435585e-1 * wd;
        ss3 += 4.8213e-1 * w2;
        sy4 += 1.0879844e0 * wy;
        sd4 += 1.0879844e0 * wd;
        ss4 += 1.1837102e0 * w2;
        sy5 += 1.2618468e0 * wy;
        sd5 += 1.2618468e0 * wd;
        ss5 += 1.5922574e0 * w2;
    }
    {
        let w = weight(2u);
        let w2 = w * w;
        let y = YS[2u];
        let d = w * oren_nayar_of(OnTerms(3.0357754e-1, 2.6161458e-2, 4.9656946e-2), d_factors, INTERREFLECTION);
        let wd = w * d;
        let wy = w * y;
        yy += y * y;
        dd += d * d;
        dy += d * y;
        sy0 += 1.6409901e-20 * wy;
        sd0 += 1.6409901e-20 * wd;
        ss0 += 2.69285e-40 * w2;
        sy1 += 1.4711148e-5 * wy;
        sd1 += 1.4711148e-5 * wd;
        ss1 += 2.1641788e-10 * w2;
        sy2 += 8.049738e-2 * wy;
        sd2 += 8.049738e-2 * wd;
        ss2 += 6.479827e-3 * w2;
        sy3 += 5.558465e-1 * wy;
        sd3 += 5.558465e-1 * wd;
        ss3 += 3.0896536e-1 * w2;
        sy4 += 1.0312817e0 * wy;
        sd4 += 1.0312817e0 * wd;
        ss4 += 1.063542e0 * w2;
        sy5 += 1.2646925e0 * wy;
        sd5 += 1.2646925e0 * wd;
        ss5 += 1.5994473e0 * w2;
    }
    {
        let w = weight(3u);
        let w2 = w * w;
        let y = YS[3u];
        let d = w * oren_nayar_of(OnTerms(3.0357754e-1, -3.3734743e-2, 5.3186763e-2), d_factors, INTERREFLECTION);
        let wd = w * d;
        let wy = w * y;
        yy += y * y;
        dd += d * d;
        dy += d * y;
        sy0 += 3.0778482e-30 * wy;
        sd0 += 3.0778482e-30 * wd;
        ss0 += 0e0 * w2;
        sy1 += 9.350662e-8 * wy;
        sd1 += 9.350662e-8 * wd;
        ss1 += 8.743488e-15 * w2;
        sy2 += 3.9038323e-2 * wy;
        sd2 += 3.9038323e-2 * wd;
        ss2 += 1.5239906e-3 * w2;
        sy3 += 7.1329534e-1 * wy;
        sd3 += 7.1329534e-1 * wd;
        ss3 += 5.0879025e-1 * w2;
        sy4 += 1.8066273e0 * wy;
        sd4 += 1.8066273e0 * wd;
        ss4 += 3.2639022e0 * w2;
        sy5 += 2.4552672e0 * wy;
        sd5 += 2.4552672e0 * wd;
        ss5 += 6.028337e0 * w2;
    }
    return array<ValueSums, N_STARTS>(
        ValueSums(ss0, sd0, dd, sy0, dy, yy),
        ValueSums(ss1, sd1, dd, sy1, dy, yy),
        ValueSums(ss2, sd2, dd, sy2, dy, yy),
        ValueSums(ss3, sd3, dd, sy3, dy, yy),
        ValueSums(ss4, sd4, dd, sy4, dy, yy),
        ValueSums(ss5, sd5, dd, sy5, dy, yy),
    );
}

fn sums_full_tson(base: u32, sigma: f32, xhat: vec2<f32>) -> Sums {
    var t: Sums;
    let ts_scale = torrance_sparrow_exponent_scale(sigma);
    let inv_sigma3 = 1e0 / (sigma * sigma * sigma);
    let d_factors = oren_nayar_factors(sigma, INTERREFLECTION);
    let dd_factors = oren_nayar_dsigma_factors(sigma, INTERREFLECTION);
    for (var j = 0u; j < N_OBS; j++) {
        let w = weight(j);
        let y = YS[j];
        let o0 = observation(j, 0u);
        let o1 = observation(j, 1u);
        let ts = TsTerms(o0.x, o0.y);
        let on = OnTerms(o0.z, o0.w, o1.x);
        let s = w * torrance_sparrow_of(ts, ts_scale);
        let s1 = torrance_sparrow_dsigma_of(s, ts, inv_sigma3);
        let d = w * oren_nayar_of(on, d_factors, INTERREFLECTION);
        let d1 = w * oren_nayar_of(on, dd_factors, INTERREFLECTION);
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
        let w = weight(j);
        let y = YS[j];
        let o0 = observation(j, 0u);
        let o1 = observation(j, 1u);
        let ts = TsTerms(o0.x, o0.y);
        let on = OnTerms(o0.z, o0.w, o1.x);
        let s = 0e0;
        let s1 = 0e0;
        let d = w * oren_nayar_of(on, d_factors, INTERREFLECTION);
        let d1 = w * oren_nayar_of(on, dd_factors, INTERREFLECTION);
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
        let w = weight(0u);
        let y = YS[0u];
        let ts = TsTerms(1.2920856e0, 5.1763043e-2);
        let on = OnTerms(3.0357754e-1, -2.0884303e-2, 5.3186763e-2);
        let s = w * torrance_sparrow_of(ts, ts_scale);
        let d = w * oren_nayar_of(on, d_factors, INTERREFLECTION);
        let l = k * s + m * d;
        let pred = a * l;
        let j0 = torrance_sparrow_dsigma_of(s, ts, ak_per_sigma3) + w * oren_nayar_of(on, am_dd, INTERREFLECTION);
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
        let w = weight(1u);
        let y = YS[1u];
        let ts = TsTerms(1.3715845e0, 1.6678067e-1);
        let on = OnTerms(3.0357754e-1, 8.1732655e-3, 5.1005214e-2);
        let s = w * torrance_sparrow_of(ts, ts_scale);
        let d = w * oren_nayar_of(on, d_factors, INTERREFLECTION);
        let l = k * s + m * d;
        let pred = a * l;
        let j0 = torrance_sparrow_dsigma_of(s, ts, ak_per_sigma3) + w * oren_nayar_of(on, am_dd, INTERREFLECTION);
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
        let w = weight(2u);
        let y = YS[2u];
        let ts = TsTerms(1.4184916e0, 2.2952999e-1);
        let on = OnTerms(3.0357754e-1, 2.6161458e-2, 4.9656946e-2);
        let s = w * torrance_sparrow_of(ts, ts_scale);
        let d = w * oren_nayar_of(on, d_factors, INTERREFLECTION);
        let l = k * s + m * d;
        let pred = a * l;
        let j0 = torrance_sparrow_dsigma_of(s, ts, ak_per_sigma3) + w * oren_nayar_of(on, am_dd, INTERREFLECTION);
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
        let w = weight(3u);
        let y = YS[3u];
        let ts = TsTerms(2.9177008e0, 3.451206e-1);
        let on = OnTerms(3.0357754e-1, -3.3734743e-2, 5.3186763e-2);
        let s = w * torrance_sparrow_of(ts, ts_scale);
        let d = w * oren_nayar_of(on, d_factors, INTERREFLECTION);
        let l = k * s + m * d;
        let pred = a * l;
        let j0 = torrance_sparrow_dsigma_of(s, ts, ak_per_sigma3) + w * oren_nayar_of(on, am_dd, INTERREFLECTION);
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
    t.wsum = FIT_WSUM;
    t.n = FIT_N;
    return t;
}

fn normal_on(base: u32, sigma: f32, a: f32) -> Normal {
    var t: Normal;
    let a_dd = oren_nayar_scaled(oren_nayar_dsigma_factors(sigma, INTERREFLECTION), a);
    let d_factors = oren_nayar_factors(sigma, INTERREFLECTION);
    {
        let w = weight(0u);
        let y = YS[0u];
        let ts = TsTerms(1.2920856e0, 5.1763043e-2);
        let on = OnTerms(3.0357754e-1, -2.0884303e-2, 5.3186763e-2);
        let d = w * oren_nayar_of(on, d_factors, INTERREFLECTION);
        let pred = a * d;
        let j0 = w * oren_nayar_of(on, a_dd, INTERREFLECTION);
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
    {
        let w = weight(1u);
        let y = YS[1u];
        let ts = TsTerms(1.3715845e0, 1.6678067e-1);
        let on = OnTerms(3.0357754e-1, 8.1732655e-3, 5.1005214e-2);
        let d = w * oren_nayar_of(on, d_factors, INTERREFLECTION);
        let pred = a * d;
        let j0 = w * oren_nayar_of(on, a_dd, INTERREFLECTION);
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
    {
        let w = weight(2u);
        let y = YS[2u];
        let ts = TsTerms(1.4184916e0, 2.2952999e-1);
        let on = OnTerms(3.0357754e-1, 2.6161458e-2, 4.9656946e-2);
        let d = w * oren_nayar_of(on, d_factors, INTERREFLECTION);
        let pred = a * d;
        let j0 = w * oren_nayar_of(on, a_dd, INTERREFLECTION);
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
    {
        let w = weight(3u);
        let y = YS[3u];
        let ts = TsTerms(2.9177008e0, 3.451206e-1);
        let on = OnTerms(3.0357754e-1, -3.3734743e-2, 5.3186763e-2);
        let d = w * oren_nayar_of(on, d_factors, INTERREFLECTION);
        let pred = a * d;
        let j0 = w * oren_nayar_of(on, a_dd, INTERREFLECTION);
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
    t.wsum = FIT_WSUM;
    t.n = FIT_N;
    return t;
}

fn normal_lambert(base: u32, a: f32) -> Normal {
    var t: Normal;
    {
        let w = weight(0u);
        let y = YS[0u];
        let ts = TsTerms(1.2920856e0, 5.1763043e-2);
        let on = OnTerms(3.0357754e-1, -2.0884303e-2, 5.3186763e-2);
        let c = w * on.c;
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
    {
        let w = weight(1u);
        let y = YS[1u];
        let ts = TsTerms(1.3715845e0, 1.6678067e-1);
        let on = OnTerms(3.0357754e-1, 8.1732655e-3, 5.1005214e-2);
        let c = w * on.c;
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
    {
        let w = weight(2u);
        let y = YS[2u];
        let ts = TsTerms(1.4184916e0, 2.2952999e-1);
        let on = OnTerms(3.0357754e-1, 2.6161458e-2, 4.9656946e-2);
        let c = w * on.c;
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
    {
        let w = weight(3u);
        let y = YS[3u];
        let ts = TsTerms(2.9177008e0, 3.451206e-1);
        let on = OnTerms(3.0357754e-1, -3.3734743e-2, 5.3186763e-2);
        let c = w * on.c;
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
    t.wsum = FIT_WSUM;
    t.n = FIT_N;
    return t;
}

