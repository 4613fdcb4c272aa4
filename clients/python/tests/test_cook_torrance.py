"""cook_torrance from the server against an independent NumPy implementation of its spec."""

from __future__ import annotations

import itertools
import math
import zlib

import numpy as np
import pytest

import merl_reference
from cook_torrance_reference import cook_torrance, direction
from reflectance_client import Client, angle_pairs, rusinkiewicz

DEG = math.pi / 180
# The spec's configurations A and B (shared/models/cook_torrance.md, "Reference values").
CONFIG_A = (direction(30 * DEG, 0.0)[None], direction(45 * DEG, 150 * DEG)[None], 0.3)
CONFIG_B = (direction(75 * DEG, 0.0)[None], direction(80 * DEG, 200 * DEG)[None], 0.5)

# Specular values at A and B, kd = 0, ks = 1, f0 = 0.04, from the spec's table (mpmath).
PUBLISHED = {
    ("beckmann", "v_cavity", "dielectric"): (0.0377482563336802, 0.367134623070175),
    ("beckmann", "v_cavity", "schlick"): (0.0349094536549653, 0.364492058079793),
    ("beckmann", "smith", "dielectric"): (0.0377482544248676, 0.235473181385759),
    ("beckmann", "smith", "schlick"): (0.0349094518897021, 0.233778290339799),
    ("ggx", "v_cavity", "dielectric"): (0.0267511231767086, 0.35917764144763),
    ("ggx", "v_cavity", "schlick"): (0.0247393438918, 0.356592349293),
    ("ggx", "smith", "dielectric"): (0.0259855901920592, 0.141005105217369),
    ("ggx", "smith", "schlick"): (0.0240313817011259, 0.139990177365028),
}
# The spec's separable-Smith value at B (beckmann, dielectric).
PUBLISHED_SEPARABLE_B = 0.225707726893


@pytest.mark.parametrize("variant", sorted(PUBLISHED))
def test_reference_implementation_matches_the_published_values(
    variant: tuple[str, str, str],
) -> None:
    # Checks the test's own NumPy reference before it is used to judge the server.
    distribution, geometry, fresnel = variant
    for (wi, wo, r), want in zip((CONFIG_A, CONFIG_B), PUBLISHED[variant]):
        got = cook_torrance(
            wi,
            wo,
            roughness=r,
            distribution=distribution,
            geometry=geometry,
            fresnel=fresnel,
            components=("specular",),
        )
        np.testing.assert_allclose(got, want, rtol=1e-10)
    wi, wo, r = CONFIG_B
    got = cook_torrance(wi, wo, roughness=r, geometry="smith_separable", components=("specular",))
    np.testing.assert_allclose(got, PUBLISHED_SEPARABLE_B, rtol=1e-10)


def _random_angles(n: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    # Polar angles up to 88° keep clear of the cosine floor; some pairs near the mirror
    # direction exercise the lobe's peak.
    theta_i = rng.uniform(0.0, 88 * DEG, n)
    theta_o = rng.uniform(0.0, 88 * DEG, n)
    phi_i = rng.uniform(0.0, 2 * math.pi, n)
    phi_o = rng.uniform(0.0, 2 * math.pi, n)
    mirror = slice(0, n // 4)
    theta_o[mirror] = theta_i[mirror] + rng.normal(0.0, 0.02, n // 4)
    theta_o = np.clip(theta_o, 0.0, 88 * DEG)
    phi_o[mirror] = phi_i[mirror] + math.pi + rng.normal(0.0, 0.02, n // 4)
    return theta_i, phi_i, theta_o, phi_o


@pytest.mark.parametrize(
    "variant",
    list(
        itertools.product(
            ["beckmann", "ggx"], ["v_cavity", "smith", "smith_separable"], ["dielectric", "schlick"]
        )
    ),
)
def test_reference_precision_agrees_with_numpy(
    client: Client, variant: tuple[str, str, str]
) -> None:
    distribution, geometry, fresnel = variant
    params = {
        "kd": [0.05, 0.1, 0.2],
        "ks": [1.0, 0.5, 2.0],
        "roughness": 0.27,
        "f0": [0.04, 0.5, 0.9],
        "distribution": distribution,
        "geometry": geometry,
        "fresnel": fresnel,
    }
    angles = _random_angles(400, seed=zlib.crc32(repr(variant).encode()))
    table = client.evaluate(
        "cook_torrance", params, directions=angle_pairs(*angles), dtype="float64"
    )
    assert table.shape == (400, 3) and table.values.dtype == np.float64
    assert table.metadata["precision"] == "reference"
    want = cook_torrance(
        direction(angles[0], angles[1]),
        direction(angles[2], angles[3]),
        **{k: v for k, v in params.items()},
    )
    np.testing.assert_allclose(table.values, want, rtol=1e-10, atol=1e-300)


def test_fast_precision_is_within_the_contract(client: Client) -> None:
    params = {"roughness": 0.15, "distribution": "ggx", "geometry": "smith", "f0": 0.04}
    wi_angles = _random_angles(1000, seed=7)
    wi = direction(wi_angles[0], wi_angles[1])
    wo = direction(wi_angles[2], wi_angles[3])
    table = client.evaluate(
        "cook_torrance", params, wi=wi, wo=wo, precision="fast", dtype="float64"
    )
    assert table.metadata["precision"] == "fast"
    want = cook_torrance(wi, wo, **params)
    # The contract: relative error of `fast` within 1e-4 of the reference.
    assert np.max(np.abs(table.values - want) / want) < 1e-4


def test_small_roughness_peak_from_numpy_arrays(client: Client) -> None:
    # The spec's minimum-roughness rows: h tilted by δ from n in the x-z plane, wo the mirror
    # of wi = (30°, 0°) about h; published values for beckmann + v_cavity + dielectric.
    wi = direction(30 * DEG, 0.0)
    rows = []
    for delta in (0.0, 1e-4, 3e-4):
        h = np.array([math.sin(delta), 0.0, math.cos(delta)])
        rows.append(2 * np.dot(wi, h) * h - wi)
    wo = np.array(rows)
    table = client.evaluate(
        "cook_torrance",
        {"roughness": 1e-4},
        wi=np.repeat(wi[None], 3, axis=0),
        wo=wo,
        dtype="float64",
    )
    np.testing.assert_allclose(
        table.values[:, 0], [440568.7449472, 162052.4344325, 54.34659537146], rtol=1e-9
    )


def test_rusinkiewicz_grid_at_the_merl_bin_edges(client: Client) -> None:
    # θh = (i/90)²·π/2 and θd = j/90·π/2 for every MERL bin, three φd bins: the directions
    # come from the inverse mapping of shared/formats.md §1, made in NumPy (merl_reference).
    wi, wo, valid = merl_reference.directions()
    k = np.array([0, 45, 130])
    theta_h = (np.arange(90) / 90.0) ** 2 * (math.pi / 2)
    theta_d = np.arange(90) / 90.0 * (math.pi / 2)
    params = {"kd": 0.02, "roughness": 0.1, "distribution": "ggx", "geometry": "smith"}
    table = client.evaluate(
        "cook_torrance",
        params,
        dtype="float64",
        directions=rusinkiewicz(theta_h, theta_d, k / 180.0 * math.pi),
    )
    assert table.shape == (90, 90, 3, 3)
    pick = (
        np.arange(90)[:, None, None] * 16200 + np.arange(90)[None, :, None] * 180 + k[None, None, :]
    ).ravel()
    want = cook_torrance(wi[pick], wo[pick], **params).reshape(90, 90, 3, 3)
    got = table.values
    # The grid has no validity threshold: the two bins whose direction lies on the horizon
    # analytically (z ≈ 1e-16 in double) may come out either way; every other bin must agree.
    on_horizon = ~valid[pick].reshape(90, 90, 3) & (
        np.minimum(wi[pick, 2], wo[pick, 2]) > 0
    ).reshape(90, 90, 3)
    np.testing.assert_allclose(got[~on_horizon], want[~on_horizon], rtol=1e-10, atol=1e-300)
    assert (got[~valid[pick].reshape(90, 90, 3) & ~on_horizon] == 0).all()
