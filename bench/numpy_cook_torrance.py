#!/usr/bin/env python3
"""Vectorised NumPy cook_torrance on the full MERL layout: the comparison point of the
end-to-end benchmark (issue 4).

Defaults of docs/models/cook_torrance.md: Beckmann D, V-cavity G, exact dielectric Fresnel with
eta from f0, kd = 0, ks = 1, roughness = 0.3, f0 = 0.04. The MERL layout and sampling
follow docs/formats.md §1: 90 x 90 x 180 bins sampled at the bin's lower edge
(theta_h = (i/90)^2 pi/2, theta_d = j/90 pi/2, phi_d = k/180 pi, phi_h = 0), invalid when
wi_z or wo_z < 1e-12 (value 0), then the cosine floor z <- max(z, 1e-6) of
docs/models/README.md §3. Output: float64 array (90, 90, 180, 3), channels last, in 1/sr.

Usage:
  python3 bench/numpy_cook_torrance.py                 # time it (median of 3)
  python3 bench/numpy_cook_torrance.py --npy ANSWER.npy  # also compare with the service
  python3 bench/numpy_cook_torrance.py --url http://127.0.0.1:8080  # fetch and compare
"""

import argparse
import io
import json
import sys
import time
import urllib.request

import numpy as np

N_H, N_D, N_P = 90, 90, 180
COS_MIN = 1e-6
INVALID_Z = 1e-12


def merl_directions():
    """(wi, wo) as arrays of shape (3, 90, 90, 180), and the mask of valid bins."""
    i_h, i_d, i_p = np.meshgrid(
        np.arange(N_H, dtype=np.float64),
        np.arange(N_D, dtype=np.float64),
        np.arange(N_P, dtype=np.float64),
        indexing="ij",
    )
    t = i_h / 90.0
    theta_h = t * t * (np.pi / 2)
    theta_d = i_d / 90.0 * (np.pi / 2)
    phi_d = i_p / 180.0 * np.pi
    st, ct = np.sin(theta_d), np.cos(theta_d)
    dx, dy, dz = st * np.cos(phi_d), st * np.sin(phi_d), ct
    # Rodrigues rotation about +y by theta_h, term by term:
    # v cos + a (a.v)(1 - cos) + (a x v) sin with a = y, a x v = (v_z, 0, -v_x).
    s, c = np.sin(theta_h), np.cos(theta_h)
    wix = dx * c + dz * s
    wiy = dy * c + dy * (1.0 - c)
    wiz = dz * c - dx * s
    # h = (sin theta_h, 0, cos theta_h); wo = 2 (wi.h) h - wi.
    proj = 2.0 * (wix * s + wiz * c)
    wox, woy, woz = proj * s - wix, -wiy, proj * c - wiz
    valid = (wiz >= INVALID_Z) & (woz >= INVALID_Z)
    return (wix, wiy, wiz), (wox, woy, woz), valid


def cook_torrance(wi, wo, valid, kd=0.0, ks=1.0, roughness=0.3, f0=0.04):
    """f per bin (one channel: the defaults are grey), 0 in invalid bins."""
    wix, wiy, wiz = wi
    wox, woy, woz = wo
    wiz = np.maximum(wiz, COS_MIN)
    woz = np.maximum(woz, COS_MIN)
    hx, hy, hz = wix + wox, wiy + woy, wiz + woz
    tan2 = (hx * hx + hy * hy) / (hz * hz)
    norm = np.sqrt(hx * hx + hy * hy + hz * hz)
    ux, uy, uz = hx / norm, hy / norm, hz / norm
    c = 0.5 * ((wix * ux + wiy * uy + wiz * uz) + (wox * ux + woy * uy + woz * uz))
    # Beckmann D from tan^2 theta_h; 0 when the exponent is below -745.
    inv_r2 = 1.0 / (roughness * roughness)
    e = tan2 * inv_r2
    one_t = 1.0 + tan2
    with np.errstate(over="ignore", invalid="ignore"):
        d = np.where(e > 745.0, 0.0, np.exp(-e) * one_t * one_t * inv_r2 / np.pi)
    # V-cavity G = min(1, 2 h_z min(cos i, cos o) / c).
    g = np.minimum(1.0, 2.0 * uz * np.minimum(wiz, woz) / c)
    # Exact dielectric Fresnel, eta^2 - 1 from sqrt(f0).
    if f0 <= 0.0:
        fr = np.zeros_like(c)
    elif f0 >= 1.0:
        fr = np.ones_like(c)
    else:
        sq = np.sqrt(f0)
        eta2m1 = 4.0 * sq / ((1.0 - sq) ** 2)
        gg = np.sqrt(eta2m1 + c * c)
        gpc = gg + c
        gmc = eta2m1 / gpc
        a = gmc / gpc
        b = (c * gpc - 1.0) / (c * gmc + 1.0)
        fr = 0.5 * a * a * (1.0 + b * b)
    spec = ks * fr * d * g / (4.0 * wiz * woz)
    f = kd / np.pi + spec
    return np.where(valid, f, 0.0)


def run():
    wi, wo, valid = merl_directions()
    f = cook_torrance(wi, wo, valid)
    return np.repeat(f[..., None], 3, axis=-1)


def timed(repeats=3):
    """Median seconds of the whole computation (grid and evaluation), and the table."""
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = run()
        times.append(time.perf_counter() - start)
    times.sort()
    return times[len(times) // 2], times, out


def fetch_npy(url, precision="reference", dtype=None, timeout=120):
    """The service's MERL table for cook_torrance defaults, as a NumPy array."""
    body = {
        "model": "cook_torrance",
        "params": {},
        "directions": {"merl": {}},
        "precision": precision,
    }
    if dtype:
        body["dtype"] = dtype
    req = urllib.request.Request(
        url.rstrip("/") + "/v1/evaluate",
        data=json.dumps(body).encode(),
        headers={"Content-Type": "application/json", "Accept": "application/x-npy"},
        method="POST",
    )
    with urllib.request.urlopen(req, timeout=timeout) as resp:
        return np.load(io.BytesIO(resp.read()))


def compare(ours, theirs):
    """Max and median relative error of `theirs` against `ours` where ours > 1e-30, and the
    largest absolute value where ours is 0."""
    theirs = np.asarray(theirs, dtype=np.float64)
    if theirs.shape != ours.shape:
        raise ValueError(f"shape {theirs.shape}, expected {ours.shape}")
    mask = ours > 1e-30
    rel = np.abs(theirs[mask] - ours[mask]) / ours[mask]
    zero_abs = float(np.max(np.abs(theirs[~mask]))) if (~mask).any() else 0.0
    worst = np.unravel_index(np.argmax(np.where(mask, np.abs(theirs - ours) / np.where(mask, ours, 1.0), 0.0)), ours.shape)
    return float(rel.max()), float(np.median(rel)), int(mask.sum()), zero_abs, worst


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--npy", help="a .npy answer of the service to compare with")
    ap.add_argument("--url", help="base URL of a running service to fetch the answer from")
    ap.add_argument("--precision", default="reference", choices=["reference", "fast"])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    med, times, ours = timed(args.repeats)
    print(f"numpy {np.__version__}: cook_torrance defaults on the MERL layout "
          f"({N_H * N_D * N_P} pairs x 3): median {med * 1e3:.1f} ms "
          f"(runs: {', '.join(f'{t * 1e3:.1f}' for t in times)} ms)")
    theirs = None
    if args.npy:
        theirs = np.load(args.npy)
    elif args.url:
        theirs = fetch_npy(args.url, args.precision, dtype="f8" if args.precision == "reference" else None)
    if theirs is not None:
        mx, md, n, zabs, worst = compare(ours, theirs)
        print(f"service ({theirs.dtype}) against numpy: max rel. error {mx:.3e}, median {md:.3e} "
              f"over {n} values > 1e-30 (worst at bin {tuple(int(x) for x in worst)}); "
              f"max |value| where numpy gives 0: {zabs:.3e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
