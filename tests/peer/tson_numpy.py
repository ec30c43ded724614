"""An independent NumPy transcription of the TSON model (docs/model.md#the-tson-model), written from the formulas
with angles as printed, for the SciPy peer tests. Valid away from the degenerate directions
(θ = 0, θ = 90°), which the CUReT geometries avoid."""

import numpy as np


def angles_to_vectors(theta, phi):
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)


class Geometry:
    """Everything that does not depend on σ, k or the scale, for arrays of (l, v)."""

    def __init__(self, theta_i, phi_i, theta_r, phi_r, brdf):
        l = angles_to_vectors(theta_i, phi_i)
        v = angles_to_vectors(theta_r, phi_r)
        h = l + v
        h /= np.linalg.norm(h, axis=-1, keepdims=True)
        self.theta_a = np.arccos(np.clip(h[..., 2], -1, 1))
        nh, nl, nv = h[..., 2], l[..., 2], v[..., 2]
        vh = np.sum(v * h, axis=-1)
        self.g = np.clip(np.minimum(1.0, np.minimum(2 * nh * nl / vh, 2 * nh * nv / vh)), 0, 1)
        self.cos_r, self.cos_a = np.cos(theta_r), np.cos(self.theta_a)
        self.cos_i = np.cos(theta_i)
        self.alpha = np.maximum(theta_i, theta_r)
        self.beta = np.minimum(theta_i, theta_r)
        self.c_phi = np.cos(phi_r - phi_i)
        self.factor = 1 / self.cos_i if brdf else np.ones_like(theta_i)

    def specular(self, sigma):
        s = self.g * np.exp(-self.theta_a**2 / (2 * sigma**2)) / (self.cos_r * self.cos_a)
        return s, s * self.theta_a**2 / sigma**3

    def diffuse(self, sigma):
        s2 = sigma**2
        a, b, c = self.alpha, self.beta, self.c_phi
        c1 = 1 - 0.5 * s2 / (s2 + 0.33)
        ang2 = np.where(c >= 0, np.sin(a), np.sin(a) - (2 * b / np.pi) ** 3)
        c2 = 0.45 * s2 / (s2 + 0.09) * ang2
        c3 = 0.125 * s2 / (s2 + 0.09) * (4 * a * b / np.pi**2) ** 2
        t2, t3 = c * np.tan(b), (1 - np.abs(c)) * np.tan((a + b) / 2)
        d = self.cos_i / np.pi * (c1 + c2 * t2 + c3 * t3)
        # ∂/∂σ = 2σ ∂/∂s2
        dc1 = -0.5 * 0.33 / (s2 + 0.33) ** 2
        dr = 0.09 / (s2 + 0.09) ** 2
        dd = self.cos_i / np.pi * (dc1 + 0.45 * dr * ang2 * t2 + 0.125 * dr * (4 * a * b / np.pi**2) ** 2 * t3) * 2 * sigma
        return d, dd

    def residuals(self, params, y):
        sigma, k, scale = params
        s, _ = self.specular(sigma)
        d, _ = self.diffuse(sigma)
        return scale * self.factor * (k * s + (1 - k) * d) - y

    def jacobian(self, params, y):
        sigma, k, scale = params
        s, ds = self.specular(sigma)
        d, dd = self.diffuse(sigma)
        f = self.factor
        return np.stack([scale * f * (k * ds + (1 - k) * dd), scale * f * (s - d), f * (k * s + (1 - k) * d)], axis=-1)
