"""/v1/evaluate through the client: shapes, closed forms, transfers, dtypes, timing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reflectance_client import Client, axis, grid, isotropic_grid, rusinkiewicz

ALBEDO = np.array([0.2, 0.4, 0.6])


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_lambert_pairs_from_numpy_arrays_equal_albedo_over_pi(client: Client) -> None:
    rng = np.random.default_rng(1)
    wi, wo = _unit(rng, 300), _unit(rng, 300)  # about three quarters have a direction below
    table = client.evaluate("lambert", {"albedo": ALBEDO.tolist()}, wi=wi, wo=wo, dtype="float64")
    assert table.transfer == "npy"
    assert table.shape == (300, 3) and table.values.dtype == np.float64
    above = (wi[:, 2] > 0) & (wo[:, 2] > 0)
    # Closed form: f = albedo/π above the horizon, 0 at or below it.
    want = np.where(above[:, None], ALBEDO / math.pi, 0.0)
    np.testing.assert_allclose(table.values, want, rtol=1e-15, atol=0)
    assert 0 < above.sum() < 300


def test_cosine_weighted_multiplies_by_cos_theta_i(client: Client) -> None:
    theta_i = np.linspace(0.0, 1.5, 7)
    table = client.evaluate(
        "lambert",
        {"albedo": 0.7},
        cosine_weighted=True,
        dtype="float64",
        directions=isotropic_grid(theta_i, [0.3], [0.0, 2.0]),
    )
    assert table.shape == (7, 1, 2, 3)
    assert table.metadata["cosine_weighted"] is True
    want = 0.7 / math.pi * np.cos(theta_i)
    np.testing.assert_allclose(
        table.values, np.broadcast_to(want[:, None, None, None], (7, 1, 2, 3)), rtol=1e-14
    )


@pytest.mark.parametrize(
    "directions, shape",
    [
        (grid(axis(0, 1, 3), [0.0, 1.0], axis(0, 1.2, 4), [0.5]), (3, 2, 4, 1, 3)),
        (isotropic_grid(axis(0, 1.5, 5), axis(0, 1.5, 6), axis(0, math.pi, 7)), (5, 6, 7, 3)),
    ],
)
def test_named_grids_have_the_documented_shape(
    client: Client, directions: dict, shape: tuple
) -> None:
    table = client.evaluate("lambert", {"albedo": ALBEDO.tolist()}, directions=directions)
    assert table.shape == shape
    assert table.metadata["shape"] == list(shape)
    assert table.metadata["directions"] == next(iter(directions))
    # Every polar angle of these grids is below 90°: albedo/π everywhere (rounded to f32).
    np.testing.assert_allclose(table.values, np.broadcast_to(ALBEDO / math.pi, shape), rtol=1e-7)


def test_rusinkiewicz_grid_shape_and_horizon(client: Client) -> None:
    theta_h, theta_d, phi_d = np.linspace(0, 1.5, 4), np.linspace(0, 1.5, 3), np.array([0.0, 1.0])
    table = client.evaluate(
        "lambert",
        {"albedo": ALBEDO.tolist()},
        directions=rusinkiewicz(axis(0, 1.5, 4), axis(0, 1.5, 3), phi_d),
    )
    assert table.shape == (4, 3, 2, 3)
    # With φh = 0 the two directions are the difference vector (θd, ±φd) tilted by θh about y;
    # their heights are cos θh cos θd ∓ sin θh sin θd cos φd (which sign is which does not
    # matter: a pair is above the horizon when both are).
    th, td, pd = np.meshgrid(theta_h, theta_d, phi_d, indexing="ij")
    z1 = np.cos(th) * np.cos(td) - np.sin(th) * np.sin(td) * np.cos(pd)
    z2 = np.cos(th) * np.cos(td) + np.sin(th) * np.sin(td) * np.cos(pd)
    above = (z1 > 1e-9) & (z2 > 1e-9)
    assert 0 < above.sum() < above.size
    want = np.where(above[..., None], ALBEDO / math.pi, 0.0)
    np.testing.assert_allclose(table.values, want, rtol=1e-7, atol=0)


def test_json_and_npy_transfers_give_the_same_array(client: Client) -> None:
    rng = np.random.default_rng(3)
    wi, wo = _unit(rng, 50), _unit(rng, 50)
    wi[:, 2], wo[:, 2] = np.abs(wi[:, 2]), np.abs(wo[:, 2])
    params = {"roughness": 0.4, "kd": 0.1}
    for dtype in ("float32", "float64", "float16"):
        a = client.evaluate("cook_torrance", params, wi=wi, wo=wo, dtype=dtype, transfer="npy")
        b = client.evaluate("cook_torrance", params, wi=wi, wo=wo, dtype=dtype, transfer="json")
        assert (a.transfer, b.transfer) == ("npy", "json")
        assert a.values.dtype == b.values.dtype == np.dtype(dtype)
        np.testing.assert_array_equal(a.values, b.values)
        for key in ("model", "precision", "components", "channels", "reciprocal", "shape", "dtype"):
            assert a.metadata[key] == b.metadata[key], key


def test_default_dtype_is_float32_whatever_the_transfer(client: Client) -> None:
    for transfer in ("auto", "npy", "json"):
        t = client.evaluate("lambert", wi=[[0, 0, 1]], wo=[[0, 0, 1]], transfer=transfer)
        assert t.values.dtype == np.float32
        # The default albedo is 0.5 (GET /v1/models/lambert); 0.5/π rounded to f32.
        assert t.values[0, 0] == np.float32(0.5 / math.pi)


def test_server_timing_is_parsed(client: Client) -> None:
    for transfer in ("npy", "json"):
        t = client.evaluate("lambert", wi=[[0, 0, 1]], wo=[[0, 0, 1]], transfer=transfer)
        assert set(t.timing) >= {"eval", "encode"}
        assert t.timing.eval_ms is not None and t.timing.eval_ms >= 0
        assert t.timing.encode_ms is not None and t.timing.encode_ms >= 0
        assert "eval;dur=" in t.headers["server-timing"]


def test_components_select_terms(client: Client) -> None:
    wi, wo = [[0.0, 0.0, 1.0]], [[0.6, 0.0, 0.8]]
    diffuse = client.evaluate(
        "cook_torrance", {"kd": 0.3}, wi=wi, wo=wo, components=["diffuse"], dtype="float64"
    )
    assert diffuse.metadata["components"] == ["diffuse"]
    np.testing.assert_allclose(diffuse.values, 0.3 / math.pi, rtol=1e-15)


def test_models_and_model(client: Client) -> None:
    names = [m["name"] for m in client.models()]
    assert {"lambert", "cook_torrance", "ward"} <= set(names)
    ct = client.model("cook_torrance")
    params = {p["name"]: p for p in ct["parameters"]}
    assert params["roughness"]["default"] == 0.3 and params["roughness"]["max"] == 2
    assert params["distribution"]["values"] == ["beckmann", "ggx"]
    assert client.version()["api"] == "v1"
    assert "/v1/evaluate" in client.openapi()["paths"]
