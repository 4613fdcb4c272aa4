"""Live tests of Client.fit against POST /v1/fit.

The data are made from known parameters (closed forms, the NumPy cook_torrance reference of
this directory, or a MERL file written by merl_reference), so each fit must give them back.
The MERL test sends a 35 MB body: the server's body limit for /v1/fit must admit it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import merl_reference
from cook_torrance_reference import cook_torrance, direction
from reflectance_client import Client, ReflectanceError, isotropic_grid

ALBEDO = [0.2, 0.4, 0.6]


def test_lambert_inline_gives_its_albedo_back(client: Client) -> None:
    rng = np.random.default_rng(0)
    theta_i, theta_o = rng.uniform(0, 1.4, 6), rng.uniform(0, 1.4, 6)
    wi, wo = direction(theta_i, np.zeros(6)), direction(theta_o, rng.uniform(0, 6.28, 6))
    values = np.broadcast_to(np.array(ALBEDO) / math.pi, (6, 3))  # closed form
    result = client.fit(["lambert"], values=values, wi=wi, wo=wo, transfer="json", samples="all")
    best = result.best()
    assert best["model"] == "lambert" and result.data["valid"] == 6
    np.testing.assert_allclose(best["params"]["albedo"], ALBEDO, rtol=1e-4)
    assert best["errors"]["e2"] < 1e-6 and set(best["errors"]) == {"e2", "e1", "rel_rms"}


def test_cook_torrance_from_an_npy_table(client: Client) -> None:
    theta = np.linspace(0.05, 1.4, 12)
    phi_d = np.linspace(0.0, math.pi, 8)
    ti, to, pd = np.meshgrid(theta, theta, phi_d, indexing="ij")
    truth = {
        "kd": 0.05,
        "ks": 1.0,
        "roughness": 0.2,
        "f0": 0.04,
        "distribution": "ggx",
        "geometry": "smith",
        "fresnel": "dielectric",
    }
    values = cook_torrance(
        direction(ti.ravel(), 0 * ti.ravel()), direction(to.ravel(), pd.ravel()), **truth
    ).reshape(12, 12, 8, 3)
    fixed = {"distribution": "ggx", "geometry": "smith", "fresnel": "dielectric"}
    result = client.fit(
        [{"model": "cook_torrance", "fixed": fixed}],
        values=values,
        directions=isotropic_grid(theta, theta, phi_d),
        samples="all",
        transfer="npy",
    )
    best = result.best()
    assert best["model"] == "cook_torrance" and result.data["measurements"] == 12 * 12 * 8
    assert best["params"]["roughness"] == pytest.approx(0.2, rel=1e-2)
    assert best["errors"]["e2"] < 1e-3


def test_cook_torrance_from_a_merl_file(client: Client) -> None:
    # The file is written in NumPy (merl_reference, from shared/formats.md §1) with values of
    # the NumPy cook_torrance reference, not by the server.
    wi, wo, valid = merl_reference.directions()
    truth = {
        "kd": [0.05, 0.1, 0.2],
        "ks": 1.0,
        "roughness": 0.2,
        "f0": 0.04,
        "distribution": "ggx",
        "geometry": "smith",
        "fresnel": "dielectric",
    }
    merl = merl_reference.binary(cook_torrance(wi, wo, **truth), valid)
    assert len(merl) == 34_992_012
    fixed = {"distribution": "ggx", "geometry": "smith", "fresnel": "dielectric"}
    result = client.fit(
        ["lambert", {"model": "cook_torrance", "fixed": fixed}],
        merl=merl,
        samples=20000,
        seed=0,
        tolerance=0.05,
    )
    assert result.data["measurements"] == 1_458_000 and result.data["valid"] == 1_111_430
    assert result.data["used"] == 20000
    assert result.fits[0]["model"] == "cook_torrance"
    e2 = [f["errors"]["e2"] for f in result.fits]
    assert e2 == sorted(e2)  # best first
    fitted = result.best()["params"]
    assert fitted["roughness"] == pytest.approx(0.2, rel=2e-2)
    np.testing.assert_allclose(fitted["kd"], truth["kd"], rtol=5e-2)
    assert set(result.pareto) <= {"lambert", "cook_torrance"} and result.pareto
    assert result.recommendation is not None and result.recommendation["error"] <= 0.05


def test_a_bad_fit_request_names_its_field(client: Client) -> None:
    wi = [[0.0, 0.0, 1.0]]
    with pytest.raises(ReflectanceError) as caught:
        client.fit(["no_such_model"], values=[[0.1, 0.1, 0.1]], wi=wi, wo=wi)
    assert caught.value.status == 422 and caught.value.pointers == ["/models/0"]


def test_a_measured_material_is_evaluated_and_integrated(client: Client) -> None:
    # A Lambertian material written in NumPy (merl_reference): f = ρ/π in every valid bin
    # (closed form), so its albedo is ρ at every view angle, up to the horizon bins the file
    # leaves unmeasured; the answer says how much weight those were.
    wi, wo, valid = merl_reference.directions()
    material = merl_reference.binary(
        np.broadcast_to(np.array(ALBEDO) / math.pi, (len(valid), 3)), valid
    )
    table = client.evaluate(
        "measured", wi=[[0.0, 0.0, 1.0]], wo=[[0.6, 0.0, 0.8]], material=material, dtype="float64"
    )
    np.testing.assert_allclose(table.values[0], np.array(ALBEDO) / math.pi, rtol=1e-12)
    albedo = client.albedo("measured", theta_o=[0.1, 0.8], material=material, transfer="json")
    shares = np.asarray(albedo.metadata["unmeasured_share"])
    assert shares.shape == (2,) and np.all((shares >= 0) & (shares < 1e-5))
    # (the values arrive as float32, the client's default element type)
    np.testing.assert_allclose(albedo.values, np.outer(1.0 - shares, ALBEDO), rtol=1e-7, atol=0.0)
