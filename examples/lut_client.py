#!/usr/bin/env python3
"""Fetch lookup tables and albedos from a running reflectance server and check them.

Usage: python3 examples/lut_client.py [--url http://127.0.0.1:8080]

Asks /v1/lut for a small GGX DFG table as .npy (and as OpenEXR), /v1/albedo for Lambert's
albedo as JSON, and checks shapes, metadata and the physics: 0 <= A, B and A + B <= 1 (F = 1
albedo of an energy-conserving lobe), Lambert's albedo equal to its parameter. Exits 1 on any
mismatch.
"""

import argparse
import io
import json
import os

import numpy as np
import requests


def post(url, path, body, accept):
    r = requests.post(f"{url}{path}", json=body, headers={"Accept": accept}, timeout=120)
    if r.status_code != 200:
        raise SystemExit(f"{path}: HTTP {r.status_code}: {r.text}")
    assert "eval;dur=" in r.headers["Server-Timing"], r.headers
    return r


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default=os.environ.get("REFLECTANCE_URL", "http://127.0.0.1:8080"))
    url = parser.parse_args().url.rstrip("/")

    dfg = {"kind": "dfg", "model": "cook_torrance",
           "params": {"distribution": "ggx", "geometry": "smith"},
           "size": [16, 8], "roughness": {"mapping": "perceptual"}}
    r = post(url, "/v1/lut", dfg, "application/x-npy")
    lut = np.load(io.BytesIO(r.content), allow_pickle=False)
    assert lut.shape == (8, 16, 2) and lut.dtype == np.float32, (lut.shape, lut.dtype)
    meta = json.loads(r.headers["X-Lut-Metadata"])
    assert meta["channels"] == ["scale", "bias"], meta
    assert meta["axes"][1]["mapping"] == "perceptual", meta
    a, b = lut[..., 0], lut[..., 1]
    assert (a >= 0).all() and (b >= 0).all(), lut
    assert (a + b <= 1 + 1e-3).all(), (a + b).max()

    r = post(url, "/v1/lut?format=exr", dict(dfg, dtype="f16"), "*/*")
    assert r.headers["Content-Type"] == "image/x-exr", r.headers
    assert r.content[:4] == b"\x76\x2f\x31\x01", r.content[:4]

    albedo = {"model": "lambert", "params": {"albedo": [0.2, 0.4, 0.6]},
              "theta_o": {"start": 0, "stop": 1.5, "count": 4}}
    v = post(url, "/v1/albedo", albedo, "application/json").json()
    e = np.array(v["values"]).reshape(v["shape"])
    assert np.allclose(e, [0.2, 0.4, 0.6], atol=1e-6), e
    assert v["max_error"] < 1e-6, v["max_error"]
    print(f"lut_client: DFG {lut.shape}, max error {meta['max_error']:.2e}; Lambert albedo ok")


if __name__ == "__main__":
    main()
