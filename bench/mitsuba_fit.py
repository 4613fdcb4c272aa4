#!/usr/bin/env python3
"""Fitting what an external renderer made (issue 11): Mitsuba 3's `roughconductor` lobes,
evaluated on the MERL layout through its Python API, written as MERL `.binary` files and
fitted by the service's `cook_torrance` with the matching options; the fitted α must come
back within 2 % of the α Mitsuba was given.

Mitsuba: `roughconductor`, `distribution` ggx or beckmann, `alpha` = α, `material: none`
(F = 1), variant `llvm_ad_rgb` (float32), `sample_visible` irrelevant to `eval`. Its `eval`
includes the cosine of `wo`, so the values are divided by it; its shadowing is the separable
Smith G1(wi) G1(wo). The service fits `cook_torrance` with `distribution` as Mitsuba's,
`geometry: smith_separable`, `fresnel: schlick` with `f0 = 1` (F = 1) and `kd = 0` fixed,
`roughness` (α: GGX α or Beckmann RMS slope, both as Mitsuba defines them) and `ks` free, on
its default subsample and the E2 metric.

The MERL pairs (bin lower edges, `docs/formats.md` §1) come from `mitsuba_eval.merl_pairs`, a
NumPy implementation of the layout independent of the service's; bins whose sample directions
lie at or below the horizon are written as −1 (unmeasured), as the MERL files mark them.

Needs Mitsuba 3 in the Python that runs this (`pip install mitsuba numpy`, e.g. in a venv) and,
on Debian 12, LLVM 19 (`apt-get install -y libllvm19`; `DRJIT_LIBLLVM_PATH` defaults to
/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1):

    /tmp/mvenv/bin/python bench/mitsuba_fit.py [--url http://127.0.0.1:8080]
        [--alphas 0.05,0.1,0.3,0.6] [--out bench/results/mitsuba_fit.md]

Without `--url`, `target/release/reflectance` is started on a free loopback port.
"""

import argparse
import http.client
import json
import os
import platform
import struct
import sys
import time
import urllib.parse

import numpy as np

from mitsuba_eval import merl_pairs, start_server  # the same layout and server start

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")

# The channel scales of the MERL format (docs/formats.md §1): the file holds value / scale.
MERL_SCALE = (1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0)
BOUNDARY = "mitsuba-fit-7f3a"
TOLERANCE = 0.02


def merl_file(values, valid):
    """A MERL .binary from one channel's values (the same in r, g, b), −1 where not valid."""
    out = [struct.pack("<3i", 90, 90, 180)]
    for scale in MERL_SCALE:
        ch = np.where(valid, values / scale, -1.0).astype("<f8")
        out.append(ch.tobytes())
    return b"".join(out)


def multipart(request, data):
    head = (
        f"--{BOUNDARY}\r\nContent-Disposition: form-data; name=\"request\"\r\n"
        "Content-Type: application/json\r\n\r\n"
    ).encode() + json.dumps(request).encode() + b"\r\n"
    part = (
        f"--{BOUNDARY}\r\nContent-Disposition: form-data; name=\"data\"\r\n"
        "Content-Type: application/octet-stream\r\n\r\n"
    ).encode() + data + b"\r\n"
    return head + part + f"--{BOUNDARY}--\r\n".encode()


def fit(port, request, data):
    body = multipart(request, data)
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=600)
    conn.request(
        "POST",
        "/v1/fit",
        body=body,
        headers={"Content-Type": f"multipart/form-data; boundary={BOUNDARY}"},
    )
    resp = conn.getresponse()
    payload = resp.read()
    conn.close()
    if resp.status != 200:
        raise RuntimeError(f"/v1/fit answered {resp.status}: {payload[:500]!r}")
    return json.loads(payload)


def scalar(v):
    return v if isinstance(v, (int, float)) else v[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--url", help="a running server (default: start target/release/reflectance)")
    ap.add_argument("--binary", default=os.path.join(ROOT, "target", "release", "reflectance"))
    ap.add_argument("--alphas", default="0.05,0.1,0.3,0.6")
    ap.add_argument("--distributions", default="ggx,beckmann")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "mitsuba_fit.md"))
    args = ap.parse_args()

    import drjit as dr
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    alphas = [float(a) for a in args.alphas.split(",")]
    dists = args.distributions.split(",")

    proc = None
    if args.url:
        port = urllib.parse.urlparse(args.url).port or 80
    else:
        proc, port = start_server(args.binary)
    rows, worst = [], 0.0
    try:
        wi, wo, valid = merl_pairs()
        n = wi.shape[0]
        ctx = mi.BSDFContext()
        si = dr.zeros(mi.SurfaceInteraction3f, n)
        si.wi = mi.Vector3f(*[wi[:, k].astype(np.float32) for k in range(3)])
        mwo = mi.Vector3f(*[wo[:, k].astype(np.float32) for k in range(3)])
        for dist in dists:
            for alpha in alphas:
                bsdf = mi.load_dict(
                    {"type": "roughconductor", "distribution": dist, "alpha": alpha,
                     "material": "none"}
                )
                value = bsdf.eval(ctx, si, mwo)
                dr.eval(value)
                cos_o = np.maximum(wo[:, 2], 1e-12)
                f = np.asarray(value.x, dtype=np.float64) / cos_o
                f = np.where(valid & np.isfinite(f), f, 0.0)
                request = {
                    "data": {"format": "merl"},
                    "models": [{
                        "model": "cook_torrance",
                        "fixed": {"distribution": dist, "geometry": "smith_separable",
                                  "fresnel": "schlick", "f0": 1, "kd": 0},
                    }],
                }
                t0 = time.perf_counter()
                answer = fit(port, request, merl_file(f, valid))
                seconds = time.perf_counter() - t0
                best = answer["fits"][0]
                got = scalar(best["params"]["roughness"])
                ks = scalar(best["params"]["ks"])
                rel = abs(got / alpha - 1.0)
                worst = max(worst, rel)
                rows.append(
                    f"| {dist} | {alpha:g} | {got:.7g} | {rel * 100:.2e} % | {ks:.6g} | "
                    f"{best['errors']['e2']:.3g} | {seconds:.1f} | {'yes' if rel <= TOLERANCE else '**no**'} |"
                )
                print(rows[-1], flush=True)
    finally:
        if proc is not None:
            proc.terminate()
    lines = [
        "# Recovering Mitsuba 3's roughness by fitting (issue 11)",
        "",
        f"`python bench/mitsuba_fit.py`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
        f"Mitsuba {mi.__version__} (`llvm_ad_rgb`), NumPy {np.__version__}, Python {platform.python_version()}.",
        "",
        "Mitsuba's `roughconductor` (F = 1) on the MERL layout, divided by cos θo, written as a MERL "
        "file (bins below the horizon unmeasured), fitted by `cook_torrance` (same distribution, "
        "`smith_separable`, F = 1, kd = 0; roughness and ks free; E2 on the default subsample).",
        "",
        "| distribution | α given | α fitted | error | ks fitted | E2 | fit time (s, HTTP) | within 2 % |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
        *rows,
        "",
        f"Worst relative error of α: **{worst * 100:.2e} %** (target ≤ {TOLERANCE * 100:g} %).",
        "",
    ]
    text = "\n".join(lines)
    with open(args.out, "w") as fh:
        fh.write(text)
    print(text)
    return 0 if worst <= TOLERANCE else 1


if __name__ == "__main__":
    sys.exit(main())
