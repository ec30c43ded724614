//! Lambertian reflection: radiance cos θi / π for unit head-on irradiance and unit albedo.
//! Mirrors `shaders/lambert.wgsl`.

use std::f64::consts::PI;

pub fn lambert(cos_theta_i: f64) -> f64 {
    cos_theta_i / PI
}
