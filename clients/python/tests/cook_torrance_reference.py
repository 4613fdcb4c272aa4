"""An independent NumPy implementation of ``cook_torrance`` for the tests.

Written from the formulas of the model's spec (``shared/models/cook_torrance.md``, "Formula"
and "Stable evaluation") and the horizon rules of ``shared/models/README.md``, not from the
server's code, and itself checked against the spec's
published reference values (mpmath, 30-40 digits) in ``test_cook_torrance.py``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

COS_MIN = 1e-6
_erfc = np.vectorize(math.erfc, otypes=[float])


def direction(theta: Any, phi: Any) -> np.ndarray:
    """(sin θ cos φ, sin θ sin φ, cos θ), the contract's convention."""
    theta, phi = np.asarray(theta, float), np.asarray(phi, float)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


def _rgb(value: Any) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, float), (3,))


def _lambda(w: np.ndarray, r: float, distribution: str) -> np.ndarray:
    sin2 = w[:, 0] ** 2 + w[:, 1] ** 2
    z = w[:, 2]
    if distribution == "ggx":
        t = sin2 / z**2
        return r * r * t / (2.0 * (1.0 + np.sqrt(1.0 + r * r * t)))
    sin_t = np.sqrt(sin2)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = z / (r * sin_t)
        lam = (np.exp(-a * a) / (a * math.sqrt(math.pi)) - _erfc(a)) / 2.0
    return np.where((sin_t == 0) | (a > 6), 0.0, lam)


def _fresnel(c: np.ndarray, f0: float, kind: str) -> np.ndarray:
    if kind == "schlick":
        return f0 + (1 - f0) * (1 - c) ** 5
    if f0 == 0:
        return np.zeros_like(c)
    if f0 == 1:
        return np.ones_like(c)
    s = math.sqrt(f0)
    eta2_minus_1 = 4 * s / (1 - s) ** 2
    g = np.sqrt(eta2_minus_1 + c * c)
    ratio = eta2_minus_1 / (g + c) ** 2  # (g - c)/(g + c) without cancellation
    return 0.5 * ratio**2 * (1 + ((c * (g + c) - 1) / (c * (g - c) + 1)) ** 2)


def cook_torrance(
    wi: np.ndarray,
    wo: np.ndarray,
    kd: Any = 0.0,
    ks: Any = 1.0,
    roughness: float = 0.3,
    f0: Any = 0.04,
    distribution: str = "beckmann",
    geometry: str = "v_cavity",
    fresnel: str = "dielectric",
    components: tuple[str, ...] = ("diffuse", "specular"),
) -> np.ndarray:
    """f(wi, wo) of shape [n, 3] for wi, wo of shape [n, 3] (0 at or below the horizon)."""
    wi, wo = np.atleast_2d(wi).astype(float), np.atleast_2d(wo).astype(float)
    wi = wi / np.linalg.norm(wi, axis=1, keepdims=True)
    wo = wo / np.linalg.norm(wo, axis=1, keepdims=True)
    above = (wi[:, 2] > 0) & (wo[:, 2] > 0)
    out = np.zeros((len(wi), 3))
    if not above.any():
        return out
    wi, wo = wi[above].copy(), wo[above].copy()
    # The cosine floor (shared/models/README.md, "The horizon and grazing angles"): z raised to
    # at least 1e-6, x and y unchanged, nothing renormalised.
    wi[:, 2] = np.maximum(wi[:, 2], COS_MIN)
    wo[:, 2] = np.maximum(wo[:, 2], COS_MIN)
    r = float(roughness)
    h_sum = wi + wo
    h = h_sum / np.linalg.norm(h_sum, axis=1, keepdims=True)
    c = 0.5 * (np.sum(wi * h, axis=1) + np.sum(wo * h, axis=1))  # symmetric in wi and wo
    t = (h[:, 0] ** 2 + h[:, 1] ** 2) / h[:, 2] ** 2
    if distribution == "ggx":
        d = r * r * (1 + t) ** 2 / (math.pi * (r * r + t) ** 2)
    else:
        d = np.where(
            t / (r * r) > 745, 0.0, np.exp(-t / (r * r)) * (1 + t) ** 2 / (math.pi * r * r)
        )
    if geometry == "v_cavity":
        g = np.minimum(1.0, 2 * h[:, 2] * np.minimum(wi[:, 2], wo[:, 2]) / c)
    elif geometry == "smith":
        g = 1.0 / (1.0 + _lambda(wi, r, distribution) + _lambda(wo, r, distribution))
    else:
        g = 1.0 / (1.0 + _lambda(wi, r, distribution)) / (1.0 + _lambda(wo, r, distribution))
    kd3, ks3, f03 = _rgb(kd), _rgb(ks), _rgb(f0)
    value = np.zeros((len(wi), 3))
    for ch in range(3):
        if "specular" in components:
            f = _fresnel(c, f03[ch], fresnel)
            value[:, ch] += ks3[ch] * f * d * g / (4 * wi[:, 2] * wo[:, 2])
        if "diffuse" in components:
            value[:, ch] += kd3[ch] / math.pi
    out[above] = value
    return out
