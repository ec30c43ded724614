"""The TSON BSDF for Mitsuba 3 (docs/export.md#mitsuba-3): the exact model tson fits, so that a
scene ``tson export --to mitsuba`` writes renders the sample as ``tson render`` relights it.

Usage::

    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    import tson.mitsuba3
    tson.mitsuba3.register()          # the plugin "tson"
    scene = mi.load_file("exported/scene.xml")
    image = mi.render(scene)

The BSDF's parameters, each a texture or a constant: ``sigma`` (the facet slope deviation σ, in
radians), ``specular`` (the specular weight a_s) and ``albedo`` (the diffuse weight a_c, RGB). With
the light direction l (Mitsuba's ``wo``) and the view v (``si.wi``) in the local frame (n = +z),

    eval(l, v) = f(l, v) · cos θi = a_s · S(l, v; σ) + a_c · D(l, v; σ)

where S is Torrance–Sparrow's eq. 2 and D Oren–Nayar's eq. 3 as docs/model.md states them: the
radiance for unit head-on irradiance, which is what Mitsuba's ``eval`` returns (the BSDF times the
cosine of the sampled direction). The code mirrors engine/src/model/ line for line, in the
grazing-stable forms of docs/model.md#grazing-stable-forms.

``sample`` mixes two strategies: a half vector from Beckmann's distribution with α = √2·σ (the
small-angle limit of TSON's Gaussian in θa) reflected about, and the cosine-weighted hemisphere;
``pdf`` is the same mixture's density over solid angle. The mixture weight is the specular weight's
share of a_s + mean(a_c) at the texel.

The code uses Dr.Jit's operations throughout; it is tested in the ``scalar_rgb`` variant.
"""

from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi

# shaders/constants.wgsl's Oren–Nayar coefficients (the single source of them); the tests compare
# this BSDF with `tson eval`, which reads them from there.
ON_C1_GAIN = 0.5
ON_C1_SIGMA2 = 0.33
ON_C2_GAIN = 0.45
ON_C23_SIGMA2 = 0.09
ON_C3_GAIN = 0.125

# Denominators are guarded so that the branch dr.select discards stays finite.
_TINY = 1e-30

PLUGIN_NAME = "tson"


def _safe(x):
    return dr.maximum(x, _TINY)


def _sin_theta(w):
    return dr.sqrt(dr.maximum(w.x * w.x + w.y * w.y, 0.0))


def _polar_angle(w):
    return dr.atan2(_sin_theta(w), w.z)


def torrance_sparrow(l, v, sigma):
    """S = G · exp(−θa² / (2σ²)) / (cos θr · cos θa), paper eqs. 1–2, with G/(cos θr cos θa)
    reduced branch by branch (engine/src/model/torrance_sparrow.rs)."""
    total = l + v
    length = dr.norm(total)
    h = total / _safe(length)
    # v·h = l·h = |l + v| / 2 exactly.
    vh = 0.5 * length
    nh, nl, nv = h.z, l.z, v.z
    theta_a = _polar_angle(h)
    m = dr.minimum(nl, nv)
    attenuated = 2.0 * nh * m < vh
    masking = 2.0 / _safe(vh)
    shadowing = 2.0 * nl / _safe(vh * nv)
    unattenuated = 1.0 / _safe(nv * nh)
    gain = dr.select(attenuated, dr.select(nv <= nl, masking, shadowing), unattenuated)
    gain = dr.select(length > 0.0, gain, 0.0)
    return gain * dr.exp(-(theta_a * theta_a) / (2.0 * sigma * sigma))


def oren_nayar(l, v, sigma):
    """D = (1/π) cos θi [C1 + cos(φr−φi) C2 tan β + (1 − |cos(φr−φi)|) C3 tan((α+β)/2)], paper
    eq. 3 with 0.09 in both branches of C2 (engine/src/model/oren_nayar.rs)."""
    cos_i = l.z
    sin_l, sin_v = _sin_theta(l), _sin_theta(v)
    d = sin_l * sin_v
    cos_phi = dr.select(d > 0.0, dr.clip((l.x * v.x + l.y * v.y) / _safe(d), -1.0, 1.0), 0.0)
    # α = max(θi, θr) from the direction with the smaller cosine, β = min(θi, θr).
    v_is_beta = v.z > l.z
    sin_alpha = dr.select(v_is_beta, sin_l, sin_v)
    sin_beta = dr.select(v_is_beta, sin_v, sin_l)
    cos_alpha = dr.select(v_is_beta, l.z, v.z)
    cos_beta = dr.select(v_is_beta, v.z, l.z)
    alpha = dr.atan2(sin_alpha, cos_alpha)
    beta = dr.atan2(sin_beta, cos_beta)
    beta_frac = 2.0 * beta / math.pi
    c2_angle = dr.select(cos_phi < 0.0, sin_alpha - beta_frac * beta_frac * beta_frac, sin_alpha)
    # cos θi · tan β = sin β · (cos θi / cos β), bounded by sin β.
    ratio_beta = dr.select(cos_i < cos_beta, cos_i / _safe(cos_beta), 1.0)
    # cos θi · tan((α+β)/2) = cos θi (sin α + sin β)/(cos α + cos β); 1 where both are grazing.
    cos_sum = cos_alpha + cos_beta
    ci_tan_mid = dr.select(cos_sum > 0.0, cos_i * (sin_alpha + sin_beta) / _safe(cos_sum), 1.0)
    c3_angle = 4.0 * alpha * beta / (math.pi * math.pi)
    c = cos_i / math.pi
    e = (
        cos_phi * ON_C2_GAIN * c2_angle * sin_beta * ratio_beta
        + (1.0 - dr.abs(cos_phi)) * ON_C3_GAIN * c3_angle * c3_angle * ci_tan_mid
    ) / math.pi
    s = sigma * sigma
    return c * (1.0 - ON_C1_GAIN * (s / (s + ON_C1_SIGMA2))) + e * (s / (s + ON_C23_SIGMA2))


def beckmann_alpha(sigma):
    """The Beckmann roughness whose slope distribution matches TSON's Gaussian in θa for small
    angles: exp(−tan²θ/α²) ≈ exp(−θ²/(2σ²)) gives α = √2·σ."""
    return math.sqrt(2.0) * sigma


def beckmann_half_pdf(h, alpha):
    """The density over solid angle of the half vector h under Beckmann's distribution, D(h) cos θh,
    with D(h) = exp(−tan²θh/α²) / (π α² cos⁴θh)."""
    cos2 = h.z * h.z
    tan2 = dr.maximum(1.0 - cos2, 0.0) / _safe(cos2)
    value = dr.exp(-tan2 / (alpha * alpha)) / _safe(math.pi * alpha * alpha * cos2 * h.z)
    return dr.select(h.z > 0.0, value, 0.0)


def bsdf_class():
    """The BSDF's class for the Mitsuba variant set now (Mitsuba's classes exist per variant)."""

    class TsonBSDF(mi.BSDF):
        """TSON, L = a_s·S + a_c·D per texel, as a Mitsuba 3 BSDF (see the module's documentation)."""

        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            self.sigma = self._parameter(props, "sigma", 0.1)
            self.specular = self._parameter(props, "specular", 0.0)
            self.albedo = self._parameter(props, "albedo", 0.5)
            glossy = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
            diffuse = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
            self.m_components = [glossy, diffuse]
            self.m_flags = glossy | diffuse

        @staticmethod
        def _parameter(props, name, default):
            return props[name] if name in props else default

        def _weights(self, si, active):
            def lookup(p, colour):
                if isinstance(p, mi.Texture):
                    return p.eval(si, active) if colour else p.eval_1(si, active)
                return mi.Color3f(p) if colour else mi.Float(p)

            sigma = dr.maximum(lookup(self.sigma, False), 1e-3)
            return sigma, lookup(self.specular, False), lookup(self.albedo, True)

        @staticmethod
        def _specular_share(specular, albedo):
            diffuse = (albedo[0] + albedo[1] + albedo[2]) / 3.0
            total = specular + diffuse
            return dr.select(total > 0.0, specular / _safe(total), 0.5)

        def _value(self, wi, wo, sigma, specular, albedo):
            s = torrance_sparrow(wo, wi, sigma)
            d = oren_nayar(wo, wi, sigma)
            return albedo * d + specular * s

        def _pdf(self, wi, wo, sigma, share):
            total = wi + wo
            h = dr.normalize(total)
            wo_h = dr.dot(wo, h)
            spec = beckmann_half_pdf(h, beckmann_alpha(sigma)) / _safe(4.0 * dr.abs(wo_h))
            spec = dr.select(dr.norm(total) > 0.0, spec, 0.0)
            cosine = dr.maximum(wo.z, 0.0) / math.pi
            return dr.select((wi.z > 0.0) & (wo.z > 0.0), share * spec + (1.0 - share) * cosine, 0.0)

        def eval(self, ctx, si, wo, active=True):
            wi = si.wi
            sigma, specular, albedo = self._weights(si, active)
            value = self._value(wi, wo, sigma, specular, albedo)
            return dr.select(active & (wi.z > 0.0) & (wo.z > 0.0), value, mi.Color3f(0.0))

        def pdf(self, ctx, si, wo, active=True):
            sigma, specular, albedo = self._weights(si, active)
            return dr.select(active, self._pdf(si.wi, wo, sigma, self._specular_share(specular, albedo)), 0.0)

        def eval_pdf(self, ctx, si, wo, active=True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def sample(self, ctx, si, sample1, sample2, active=True):
            wi = si.wi
            sigma, specular, albedo = self._weights(si, active)
            share = self._specular_share(specular, albedo)
            # The specular strategy: a Beckmann half vector (tan²θh = −α² ln(1 − u)), wi mirrored about it.
            alpha = beckmann_alpha(sigma)
            tan2 = -alpha * alpha * dr.log(dr.maximum(1.0 - sample2.x, _TINY))
            cos_h = 1.0 / dr.sqrt(1.0 + tan2)
            sin_h = dr.sqrt(dr.maximum(1.0 - cos_h * cos_h, 0.0))
            phi = 2.0 * math.pi * sample2.y
            h = mi.Vector3f(sin_h * dr.cos(phi), sin_h * dr.sin(phi), cos_h)
            mirrored = 2.0 * dr.dot(wi, h) * h - wi
            pick_specular = sample1 < share
            wo = dr.select(pick_specular, mirrored, mi.warp.square_to_cosine_hemisphere(sample2))
            pdf = self._pdf(wi, wo, sigma, share)
            value = self._value(wi, wo, sigma, specular, albedo)
            ok = active & (wi.z > 0.0) & (wo.z > 0.0) & (pdf > 0.0)
            bs = mi.BSDFSample3f()
            bs.wo = wo
            bs.pdf = dr.select(ok, pdf, 0.0)
            bs.eta = 1.0
            bs.sampled_component = dr.select(pick_specular, mi.UInt32(0), mi.UInt32(1))
            bs.sampled_type = dr.select(
                pick_specular, mi.UInt32(+mi.BSDFFlags.GlossyReflection), mi.UInt32(+mi.BSDFFlags.DiffuseReflection)
            )
            return bs, dr.select(ok, value / _safe(pdf), mi.Color3f(0.0))

        def to_string(self):
            return f"TsonBSDF[sigma={self.sigma}, specular={self.specular}, albedo={self.albedo}]"

    return TsonBSDF


def register() -> None:
    """Registers the BSDF as the plugin ``tson`` in the variant set now (``mi.set_variant`` first)."""
    if mi.variant() is None:
        raise RuntimeError("tson.mitsuba3.register: choose a Mitsuba variant first (mi.set_variant('scalar_rgb'))")
    cls = bsdf_class()
    mi.register_bsdf(PLUGIN_NAME, lambda props: cls(props))
