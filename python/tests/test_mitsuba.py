"""The TSON BSDF in Mitsuba 3 (tson.mitsuba3) and the scenes `tson export --to mitsuba` writes:
the BSDF is the model `tson eval` computes, the exported scene renders in Mitsuba's scalar variant
as `tson render` relights the maps, and the BSDF's sampling matches its pdf and its eval."""

import math
import random

import mitsuba as mi
import numpy as np
import pytest
from scipy import stats

import tson
from conftest import run_cli

mi.set_variant("scalar_rgb")

import tson.mitsuba3  # noqa: E402

tson.mitsuba3.register()

# The paper's geometries (docs/reference-values.md): its incident directions with the source at
# φ = 180°, seen from the mirror direction, the normal and positions of its capture rings.
GEOMETRIES = [
    ((17.5, 180.0), (17.5, 0.0)),
    ((37.4, 180.0), (0.0, 0.0)),
    ((37.4, 180.0), (49.9, -85.3)),
    ((62.0, 180.0), (69.9, -161.7)),
    ((17.5, 180.0), (79.2, 36.0)),
]


def direction(theta, phi):
    t, p = math.radians(theta), math.radians(phi)
    return mi.Vector3f(math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t))


def angles(w):
    """(θ, φ) in degrees of a Mitsuba vector as it is stored (f32)."""
    x, y, z = float(w[0]), float(w[1]), float(w[2])
    return math.degrees(math.atan2(math.hypot(x, y), z)), math.degrees(math.atan2(y, x))


def constant_bsdf(sigma, specular, albedo):
    return mi.load_dict({"type": "tson", "sigma": sigma, "specular": specular, "albedo": albedo})


def interaction(wi):
    si = mi.SurfaceInteraction3f()
    si.wi = wi
    return si


def test_the_bsdf_is_the_model_tson_eval_computes():
    rng = random.Random(7)
    ctx = mi.BSDFContext()
    rows = []
    for sigma in (0.05, 0.1064, 0.35, 1.2):
        k = 0.3
        bsdf = constant_bsdf(sigma, k, [1.0 - k] * 3)
        for _ in range(60):
            light = direction(rng.uniform(0, 89), rng.uniform(-180, 180))
            view = direction(rng.uniform(0, 89), rng.uniform(-180, 180))
            value = bsdf.eval(ctx, interaction(view), light)
            rows.append((*angles(light), *angles(view), sigma, k, float(value[0])))
    r = np.array(rows)
    expected = tson.eval(r[:, 0], r[:, 1], r[:, 2], r[:, 3], sigma=r[:, 4], k=r[:, 5], backend="cpu")
    np.testing.assert_allclose(r[:, 6], expected, rtol=2e-5, atol=1e-12)
    assert (expected > 0).all()


@pytest.fixture(scope="module")
def colour_maps(capture_set, tmp_path_factory):
    """`tson fit --rgb` of the mixed capture set (brick beside a glazed tile)."""
    out = tmp_path_factory.mktemp("mitsuba") / "maps"
    run_cli("fit", capture_set, "--rgb", "--out", out)
    return out


@pytest.mark.parametrize("light,view", GEOMETRIES)
def test_the_exported_scene_renders_as_tson_render(colour_maps, tmp_path, light, view):
    # Integrator set-up (the exported scene's): `direct`, one emitter sample and no BSDF sample,
    # a directional light of unit irradiance (sampled deterministically), an orthographic camera
    # sheared so that each pixel sees one texel, a box filter, nearest-texel lookups.
    lt, vw = f"{light[0]},{light[1]}", f"{view[0]},{view[1]}"
    run_cli("export", colour_maps, "--to", "mitsuba", "--light", lt, "--view", vw, "--out", tmp_path / "scene")
    run_cli("render", colour_maps, "--light", lt, "--view", vw, "--exposure", "1", "--out", tmp_path / "tson.exr")
    scene = mi.load_file(str(tmp_path / "scene" / "scene.xml"))
    rendered = np.array(mi.render(scene, seed=3), dtype=np.float64)
    reference = np.array(mi.Bitmap(str(tmp_path / "tson.exr")), dtype=np.float64)
    assert rendered.shape == reference.shape == (16, 16, 3)
    assert (reference > 0).all() and np.ptp(reference) > 0.01
    relative = np.abs(rendered - reference) / reference
    assert relative.max() <= 1e-3, f"worst pixel {np.unravel_index(relative.argmax(), relative.shape)}: {relative.max()}"


def test_export_refuses_an_edge_on_view_and_missing_maps(colour_maps, tmp_path):
    p = run_cli("export", colour_maps, "--to", "mitsuba", "--view", "90,0", "--out", tmp_path / "a", check=False)
    assert p.returncode == 2 and "--view" in p.stderr
    p = run_cli("export", tmp_path / "none", "--to", "mitsuba", "--out", tmp_path / "b", check=False)
    assert p.returncode == 2 and "none" in p.stderr
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def solid_angle_bins(n_cos, n_phi):
    """Bins of equal solid angle: cos θ in n_cos equal steps of [0, 1], φ in n_phi of [−π, π]."""
    return np.linspace(0.0, 1.0, n_cos + 1), np.linspace(-math.pi, math.pi, n_phi + 1)


def pdf_bin_integrals(bsdf, si, cos_edges, phi_edges, sub=6):
    """∫ pdf dω over each bin (midpoint rule on sub × sub cells; dω = d(cos θ) dφ)."""
    ctx = mi.BSDFContext()
    out = np.zeros((len(cos_edges) - 1, len(phi_edges) - 1))
    for i in range(len(cos_edges) - 1):
        cs = cos_edges[i] + (np.arange(sub) + 0.5) / sub * (cos_edges[i + 1] - cos_edges[i])
        for j in range(len(phi_edges) - 1):
            ps = phi_edges[j] + (np.arange(sub) + 0.5) / sub * (phi_edges[j + 1] - phi_edges[j])
            total = 0.0
            for c in cs:
                s = math.sqrt(max(1.0 - c * c, 0.0))
                for p in ps:
                    total += bsdf.pdf(ctx, si, mi.Vector3f(s * math.cos(p), s * math.sin(p), c))
            cell = (cos_edges[i + 1] - cos_edges[i]) * (phi_edges[j + 1] - phi_edges[j]) / (sub * sub)
            out[i, j] = total * cell
    return out


# (σ, specular weight, albedo, view θ): a sharp and a broad specular lobe, a mostly diffuse texel.
SAMPLING_CASES = [(0.12, 0.6, 0.3, 30.0), (0.45, 0.3, 0.5, 60.0), (0.3, 0.02, 0.8, 10.0)]


@pytest.mark.parametrize("sigma,specular,albedo,view_theta", SAMPLING_CASES)
def test_sample_matches_pdf_and_eval(sigma, specular, albedo, view_theta):
    bsdf = constant_bsdf(sigma, specular, [albedo] * 3)
    si = interaction(direction(view_theta, 20.0))
    ctx = mi.BSDFContext()
    rng = random.Random(11)
    n = 20000
    cos_edges, phi_edges = solid_angle_bins(10, 16)
    counts = np.zeros((10, 16))
    weights = []
    below_horizon = 0
    for _ in range(n):
        bs, weight = bsdf.sample(ctx, si, rng.random(), mi.Point2f(rng.random(), rng.random()))
        if bs.pdf <= 0:
            # A half vector that mirrors wi below the horizon: no sample (Mitsuba skips it).
            assert float(bs.wo[2]) <= 0 and float(weight[0]) == 0
            below_horizon += 1
            weights.append(0.0)
            continue
        wo = bs.wo
        # The sample's weight is eval / pdf at its direction: sample is consistent with eval.
        value = bsdf.eval(ctx, si, wo)
        assert abs(float(weight[0]) * bs.pdf - float(value[0])) <= 1e-5 * float(value[0]) + 1e-12
        assert abs(bs.pdf - bsdf.pdf(ctx, si, wo)) <= 1e-5 * bs.pdf
        weights.append(float(weight[0]))
        i = min(int(float(wo[2]) * 10), 9)
        j = min(int((math.atan2(float(wo[1]), float(wo[0])) + math.pi) / (2 * math.pi) * 16), 15)
        counts[i, j] += 1
    # Pearson's χ² of the histogram against the pdf's integrals, bins of expected count < 5 pooled
    # (as Mitsuba's own BSDF tests do), at significance 0.01. The pdf integrates to the share of
    # samples above the horizon; the rest are one more bin.
    expected = n * pdf_bin_integrals(bsdf, si, cos_edges, phi_edges)
    assert 0.5 < expected.sum() / n < 1.01
    e = np.append(expected.ravel(), max(n - expected.sum(), 0.0))
    c = np.append(counts.ravel(), below_horizon)
    order = np.argsort(e)
    e, c = e[order], c[order]
    low = e < 5
    pooled_e = np.append(e[~low], e[low].sum()) if low.any() else e
    pooled_c = np.append(c[~low], c[low].sum()) if low.any() else c
    assert pooled_c[pooled_e <= 0].sum() == 0, "samples where the pdf is 0"
    pooled_c, pooled_e = pooled_c[pooled_e > 0], pooled_e[pooled_e > 0]
    chi2 = float(((pooled_c - pooled_e) ** 2 / pooled_e).sum())
    p_value = stats.chi2.sf(chi2, len(pooled_e) - 1)
    assert p_value > 0.01, f"χ² = {chi2:.1f} over {len(pooled_e)} bins, p = {p_value:.2e}"
    # The mean sample weight estimates ∫ f cos dω, the same integral of eval by quadrature.
    albedo_mc = float(np.mean(weights))
    quadrature = eval_integral(bsdf, si)
    assert abs(albedo_mc - quadrature) < 0.03 * quadrature, (albedo_mc, quadrature)


def eval_integral(bsdf, si, n_cos=64, n_phi=64):
    """∫ eval dω over the hemisphere by the midpoint rule in (cos θ, φ)."""
    ctx = mi.BSDFContext()
    total = 0.0
    for i in range(n_cos):
        c = (i + 0.5) / n_cos
        s = math.sqrt(1.0 - c * c)
        for j in range(n_phi):
            p = -math.pi + (j + 0.5) / n_phi * 2 * math.pi
            total += float(bsdf.eval(ctx, si, mi.Vector3f(s * math.cos(p), s * math.sin(p), c))[0])
    return total * (1.0 / n_cos) * (2 * math.pi / n_phi)
