#!/usr/bin/env python3
"""Fetch a BRDF table from a running reflectance server as .npy and check it.

Usage: python3 examples/client.py [--url http://127.0.0.1:8080]

Asks for a Lambertian table on an isotropic grid (some directions below the horizon),
loads it with numpy and compares it with the closed form albedo/pi (0 below the horizon),
plain and cosine weighted, in float32 and float64. Exits 1 on any mismatch.
"""

import argparse
import io
import math
import os
import sys

import numpy as np
import requests


def fetch(url, request, dtype=None):
    body = dict(request)
    if dtype:
        body["dtype"] = dtype
    r = requests.post(
        f"{url}/v1/evaluate",
        json=body,
        headers={"Accept": "application/x-npy"},
        timeout=60,
    )
    if r.status_code != 200:
        raise SystemExit(f"HTTP {r.status_code}: {r.text}")
    assert r.headers["Content-Type"] == "application/x-npy", r.headers
    assert "eval;dur=" in r.headers["Server-Timing"], r.headers
    return np.load(io.BytesIO(r.content), allow_pickle=False), r.headers


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default=os.environ.get("REFLECTANCE_URL", "http://127.0.0.1:8080"))
    url = parser.parse_args().url.rstrip("/")

    models = requests.get(f"{url}/v1/models", timeout=10).json()["models"]
    assert any(m["name"] == "lambert" for m in models), "lambert is served"

    albedo = np.array([0.2, 0.4, 0.6])
    theta_i = np.linspace(0.0, 2.0, 9)  # past pi/2: below the horizon
    theta_o = np.array([0.1, 0.8, 1.5])
    phi_d = np.array([0.0, 1.0, math.pi])
    request = {
        "model": "lambert",
        "params": {"albedo": albedo.tolist()},
        "directions": {
            "isotropic_grid": {
                "theta_i": {"start": 0.0, "stop": 2.0, "count": len(theta_i)},
                "theta_o": {"values": theta_o.tolist()},
                "phi_d": {"values": phi_d.tolist()},
            }
        },
    }

    failures = 0
    for cosine in (False, True):
        request["cosine_weighted"] = cosine
        ti = theta_i[:, None, None, None]
        above = (np.cos(ti) > 0) & (np.cos(theta_o)[None, :, None, None] > 0)
        weight = np.cos(ti) if cosine else 1.0
        want = np.where(above, albedo / math.pi * weight, 0.0)
        want = np.broadcast_to(want, (len(theta_i), len(theta_o), len(phi_d), 3))
        for dtype, npdtype, tol in ((None, np.float32, 1e-7), ("float64", np.float64, 1e-13)):
            table, headers = fetch(url, request, dtype)
            label = f"cosine_weighted={cosine} dtype={table.dtype}"
            if table.shape != want.shape:
                print(f"FAIL {label}: shape {table.shape} != {want.shape}")
                failures += 1
                continue
            if table.dtype != npdtype:
                print(f"FAIL {label}: dtype {table.dtype}")
                failures += 1
            err = np.max(np.abs(table.astype(np.float64) - want))
            if not np.allclose(table, want, rtol=tol, atol=1e-12):
                print(f"FAIL {label}: max abs error {err:.3g}")
                failures += 1
            else:
                print(f"ok   {label}: shape {table.shape}, max abs error {err:.3g}, "
                      f"Server-Timing {headers['Server-Timing']}")
    if failures:
        print(f"{failures} check(s) failed")
        return 1
    print("client: all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
