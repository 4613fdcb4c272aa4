"""/v1/albedo and /v1/lut through the client, against closed forms and published tables."""

from __future__ import annotations


import numpy as np
import pytest

from reflectance_client import Client, axis

# Single-scattering E(μ) with F = 1 for cook_torrance, shared/models/cook_torrance.md
# ("Albedo tables", double-precision quadrature cross-checked with a coarser rule, given to
# 4 decimals with a tolerance of 1.5e-4): μ = 1, 0.75, 0.5, 0.25 per roughness.
MU = np.array([1.0, 0.75, 0.5, 0.25])
GGX_SMITH = {
    0.25: [0.9158, 0.8915, 0.8573, 0.8401],
    0.50: [0.6878, 0.6821, 0.6983, 0.7652],
    0.75: [0.4639, 0.5014, 0.5646, 0.6802],
    1.00: [0.3069, 0.3645, 0.4507, 0.5976],
}
BECKMANN_V_CAVITY = {0.25: [0.9994, 0.9826, 0.9430, 0.9265], 0.50: [0.8924, 0.8687, 0.8869, 0.9365]}
# E_avg = 2∫E(μ)μ dμ, ggx + smith, same source, r = 0.25, 0.5, 0.75, 1.
GGX_SMITH_AVERAGE = [0.8823, 0.7002, 0.5363, 0.4091]
TABLE_TOLERANCE = 2e-4  # the table's 1.5e-4 plus its rounding to 4 decimals

GGX = {"distribution": "ggx", "geometry": "smith"}


def test_lambert_albedo_is_its_parameter(client: Client) -> None:
    # Closed form: ∫ (ρ/π) cos θi dωi = ρ for every view direction.
    result = client.albedo(
        "lambert", {"albedo": [0.2, 0.4, 0.6]}, theta_o=axis(0, 1.5, 6), errors=True
    )
    assert result.shape == (6, 3) and result.transfer == "json"
    np.testing.assert_allclose(result.values, np.broadcast_to([0.2, 0.4, 0.6], (6, 3)), rtol=1e-7)
    assert result.errors is not None and result.errors.shape == (6, 3)
    assert result.errors.max() <= result.max_error < 1e-6
    assert result.converged and result.rule["radial"] > 0
    assert result.timing.eval_ms is not None


def test_albedo_by_default_travels_as_npy(client: Client) -> None:
    result = client.albedo("lambert", {"albedo": 0.3}, theta_o=[0.1, 0.7], dtype="float16")
    assert result.transfer == "npy" and result.errors is None
    assert result.values.dtype == np.float16 and result.shape == (2, 3)
    np.testing.assert_allclose(result.values, 0.3, rtol=1e-3)  # binary16 has 11 bits
    assert result.max_error < 1e-6 and result.metadata["model"] == "lambert"


@pytest.mark.parametrize("r", sorted(GGX_SMITH))
def test_cook_torrance_albedo_matches_the_published_table(client: Client, r: float) -> None:
    result = client.albedo(
        "cook_torrance",
        {"roughness": r, "f0": 1.0, "kd": 0.0, **GGX},
        components=["specular"],
        theta_o=np.arccos(MU),
    )
    np.testing.assert_allclose(result.values[:, 0], GGX_SMITH[r], atol=TABLE_TOLERANCE)


def test_albedo_lut_matches_the_published_table(client: Client) -> None:
    # Node texels on a 5 × 5 table: μ = 0 (floor), 0.25, ..., 1 and r = 0, 0.25, ..., 1 with
    # the direct mapping, so rows 1-4 and columns 1-4 are the published points.
    for params, table in ((GGX, GGX_SMITH), ({}, BECKMANN_V_CAVITY)):
        # The default's work budget leaves V-cavity tables short of f32's 1e-5 at grazing μ
        # (README, "Lookup tables"): the default table must own up to its deviation, and one
        # asked for 1e-5 (which V-cavity's kink keeps from converging everywhere even then)
        # must meet the published values.
        default = client.lut("albedo", "cook_torrance", params, size=[5, 5], texel="node")
        lut = client.lut(
            "albedo",
            "cook_torrance",
            params,
            size=[5, 5],
            texel="node",
            accuracy={"tolerance": 1e-5},
        )
        assert lut.shape == (5, 5, 1) and lut.transfer == "npy"
        for r, want in table.items():
            row = lut.values[int(r * 4), :, 0]
            np.testing.assert_allclose(row[[4, 3, 2, 1]], want, atol=TABLE_TOLERANCE)
            # Published to 4 digits: within half a unit of the last one, plus the estimate.
            got = default.values[int(r * 4), [4, 3, 2, 1], 0]
            assert np.all(np.abs(got - want) <= default.max_error + 5e-5), (r, got, want)


def test_dfg_scale_plus_bias_is_the_albedo(client: Client) -> None:
    # With the Fresnel factor split as F0·(1 − Fc) + Fc, scale A + bias B is E(μ) at F = 1.
    lut = client.lut("dfg", "cook_torrance", GGX, size=[5, 5], texel="node")
    assert lut.shape == (5, 5, 2) and lut.channels == ["scale", "bias"]
    total = lut.values.sum(axis=-1)
    for r, want in GGX_SMITH.items():
        np.testing.assert_allclose(total[int(r * 4), [4, 3, 2, 1]], want, atol=TABLE_TOLERANCE)
    # The estimate is loose (README: 1.15e-3 at the default rule against a true 5e-6).
    assert 0 < lut.max_error < 5e-3 and lut.timing.eval_ms is not None


def test_albedo_average_matches_the_published_values(client: Client) -> None:
    lut = client.lut("albedo_average", "cook_torrance", GGX, size=5, texel="node")
    assert lut.shape == (5,)
    np.testing.assert_allclose(lut.values[1:], GGX_SMITH_AVERAGE, atol=TABLE_TOLERANCE)


def test_lut_json_and_npy_agree_and_json_has_row_values(client: Client) -> None:
    kwargs = dict(size=[8, 4], roughness={"mapping": "perceptual"}, dtype="float16")
    a = client.lut("dfg", "cook_torrance", GGX, transfer="npy", **kwargs)
    b = client.lut("dfg", "cook_torrance", GGX, transfer="json", **kwargs)
    assert a.values.dtype == b.values.dtype == np.float16
    np.testing.assert_array_equal(a.values, b.values)
    # Perceptual mapping at texel centres: p = ((j + ½)/H)², listed per row in JSON only.
    np.testing.assert_allclose(
        b.metadata["axes"][1]["values"], ((np.arange(4) + 0.5) / 4) ** 2, rtol=1e-12
    )
    assert a.metadata["axes"][1]["mapping"] == "perceptual"
