#!/usr/bin/env python3
"""The scipy peer of the service's fitter: Cook-Torrance (Beckmann D, V-cavity G, exact
dielectric Fresnel from f0; `cook_torrance` with its default options) fitted by
`scipy.optimize.least_squares` to the same bins, weights and starts the service used.

Input: a directory written by `cargo run --release -p brdf --example fit -- ... --export DIR`
(`sample_*.npy`: the optimiser's subsample; `all_*.npy`: every valid measurement; directions as
the models receive them, values in 1/sr, weights, cos(theta_i); `starts.json`: the service's
starting points, lobe width set and linear amplitudes solved).

The residuals are the service's E2 residuals (docs/api.md, cosine inside the log):
r = sqrt(w / (3 sum w)) * (ln(1 + f_model cos) - ln(1 + f cos)), so that ||r||^2 = E2^2.
Bounds are the documented ranges, given to least_squares (trust-region reflective). The best
start is kept; E2 is then computed on every valid measurement. Prints one JSON line.
"""
import json
import sys
import time

import numpy as np
from scipy.optimize import least_squares

sys.path.insert(0, __import__('os').path.dirname(__file__))
import numpy_cook_torrance as numpy_ct  # noqa: E402


def cook_torrance(x, wi, wo):
    """f per channel [n, 3]; x = kd[3], ks[3], roughness, f0[3]; the formula of
    numpy_cook_torrance.py (the project's NumPy transcription of docs/models/cook_torrance.md)."""
    out = np.empty((wi.shape[0], 3))
    vi, vo = (wi[:, 0], wi[:, 1], wi[:, 2]), (wo[:, 0], wo[:, 1], wo[:, 2])
    for ch in range(3):
        out[:, ch] = numpy_ct.cook_torrance(
            vi, vo, True, kd=x[ch], ks=x[3 + ch], roughness=x[6], f0=x[7 + ch]
        )
    return out


def load(d, name):
    return [np.load(f"{d}/{name}_{k}.npy") for k in ("wi", "wo", "f", "w", "cos")]


def e2(x, data):
    wi, wo, f, w, cos = data
    fm = cook_torrance(x, wi, wo)
    diff = np.log1p(fm * cos[:, None]) - np.log1p(f * cos[:, None])
    return float(np.sqrt((w[:, None] * diff**2).sum() / (3.0 * w.sum())))


def main():
    d = sys.argv[1]
    sample = load(d, "sample")
    wi, wo, f, w, cos = sample
    scale = np.sqrt(w / (3.0 * w.sum()))[:, None]
    target = np.log1p(f * cos[:, None])

    def residuals(x):
        fm = cook_torrance(x, wi, wo)
        return (scale * (np.log1p(fm * cos[:, None]) - target)).ravel()

    lo = np.array([0, 0, 0, 0, 0, 0, 1e-4, 0, 0, 0], dtype=float)
    hi = np.array([1, 1, 1, 4, 4, 4, 2.0, 1, 1, 1], dtype=float)
    starts = json.load(open(f"{d}/starts.json"))
    t0 = time.perf_counter()
    best = None
    nfev = 0
    for s in starts:
        rgb = lambda v: v if isinstance(v, list) else [v] * 3
        x0 = np.array(rgb(s["kd"]) + rgb(s["ks"]) + [s["roughness"]] + rgb(s["f0"]), dtype=float)
        x0 = np.clip(x0, lo, hi)
        res = least_squares(residuals, x0, bounds=(lo, hi), method="trf", x_scale="jac")
        nfev += res.nfev
        if best is None or res.cost < best.cost:
            best = res
    fit_s = time.perf_counter() - t0
    everything = load(d, "all")
    e2_all = e2(best.x, everything)
    total_s = time.perf_counter() - t0
    x = best.x
    print(json.dumps({
        "model": "cook_torrance",
        "params": {"kd": list(x[0:3]), "ks": list(x[3:6]), "roughness": x[6], "f0": list(x[7:10])},
        "e2": e2_all,
        "e2_sample": float(np.sqrt(2.0 * best.cost)),
        "nfev": int(nfev),
        "starts": len(starts),
        "fit_ms": fit_s * 1e3,
        "time_ms": total_s * 1e3,
        "samples": int(wi.shape[0]),
        "check_e2_of_start": e2(np.clip(np.array(
            (starts[0]["kd"] if isinstance(starts[0]["kd"], list) else [starts[0]["kd"]] * 3)
            + (starts[0]["ks"] if isinstance(starts[0]["ks"], list) else [starts[0]["ks"]] * 3)
            + [starts[0]["roughness"]]
            + (starts[0]["f0"] if isinstance(starts[0]["f0"], list) else [starts[0]["f0"]] * 3),
            dtype=float), lo, hi), sample),
    }))


if __name__ == "__main__":
    main()
