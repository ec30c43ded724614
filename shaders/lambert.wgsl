// Lambertian reflection: radiance cos θi / π for unit head-on irradiance and unit albedo.

fn lambert(cos_theta_i: f32) -> f32 {
    return cos_theta_i / PI;
}
