#!/usr/bin/env python3
"""The split-sum DFG table as renderers generate it: 1024 Hammersley samples of the GGX
distribution per texel (B. Karis, "Real Shading in Unreal Engine 4", SIGGRAPH 2013 course;
the same integrand as Filament's cmgen DFG with height-correlated Smith visibility), in NumPy.
The comparison point of bench/lut_speed.py (issue 13).

Texel (i, j) of a W x H table: mu = (i + 1/2)/W, perceptual roughness r = (j + 1/2)/H,
alpha = r^2 (floored at 1e-4 like the service's `roughness` minimum). For each sample
(u1, u2) = (k/N, radical inverse of k in base 2), the half vector is
phi = 2 pi u1, cos^2 theta_h = (1 - u2)/(1 + (alpha^2 - 1) u2); the light L = 2 (V.H) H - V;
with NoL > 0 the sample weighs G_vis = 4 Vis(NoV, NoL) NoL (VoH / NoH), Vis the
height-correlated Smith visibility 0.5/(NoV sqrt(NoL^2 (1 - a^2) + a^2) + NoL sqrt(NoV^2
(1 - a^2) + a^2)), and A += (1 - Fc) G_vis, B += Fc G_vis with Fc = (1 - VoH)^5. A and B are
the means over the N samples. Output: float64 array (H, W, 2), channels [A, B] (the service's
`scale_bias` layout), row 0 = smallest roughness.

Usage: python3 bench/karis_dfg.py [--size 128] [--samples 1024] [--out dfg.npy]
"""

import argparse
import time

import numpy as np


def hammersley(n):
    """(u1, u2) of the n-point Hammersley set: k/n and the base-2 radical inverse of k."""
    k = np.arange(n, dtype=np.uint32)
    bits = k.copy()
    bits = ((bits << 16) | (bits >> 16)) & 0xFFFFFFFF
    bits = ((bits & 0x55555555) << 1) | ((bits & 0xAAAAAAAA) >> 1)
    bits = ((bits & 0x33333333) << 2) | ((bits & 0xCCCCCCCC) >> 2)
    bits = ((bits & 0x0F0F0F0F) << 4) | ((bits & 0xF0F0F0F0) >> 4)
    bits = ((bits & 0x00FF00FF) << 8) | ((bits & 0xFF00FF00) >> 8)
    return k / n, bits.astype(np.float64) * 2.0**-32


def dfg(width=128, height=128, samples=1024):
    u1, u2 = hammersley(samples)
    phi = 2.0 * np.pi * u1
    cos_phi, sin_phi = np.cos(phi), np.sin(phi)
    mu = (np.arange(width) + 0.5) / width
    nov = mu[:, None]  # (W, 1) against samples (1, N)
    vx = np.sqrt(1.0 - nov * nov)
    vz = nov
    out = np.empty((height, width, 2))
    for j in range(height):
        r = (j + 0.5) / height
        alpha = max(r * r, 1e-4)
        a2 = alpha * alpha
        cos2 = (1.0 - u2) / (1.0 + (a2 - 1.0) * u2)
        cos_h = np.sqrt(cos2)
        sin_h = np.sqrt(1.0 - cos2)
        hx = (sin_h * cos_phi)[None, :]
        hz = cos_h[None, :]
        voh = vx * hx + vz * hz
        noh = hz
        nol = 2.0 * voh * noh - vz
        ok = (nol > 0.0) & (voh > 0.0)
        nol_c = np.where(ok, nol, 0.0)
        vis = 0.5 / (
            nov * np.sqrt(nol_c * nol_c * (1.0 - a2) + a2)
            + nol_c * np.sqrt(nov * nov * (1.0 - a2) + a2)
        )
        g_vis = np.where(ok, 4.0 * vis * nol_c * voh / noh, 0.0)
        fc = (1.0 - voh) ** 5
        out[j, :, 0] = ((1.0 - fc) * g_vis).mean(axis=1)
        out[j, :, 1] = (fc * g_vis).mean(axis=1)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--samples", type=int, default=1024)
    ap.add_argument("--out")
    a = ap.parse_args()
    t0 = time.perf_counter()
    table = dfg(a.size, a.size, a.samples)
    dt = time.perf_counter() - t0
    print(f"{a.size}x{a.size} DFG, {a.samples} samples per texel: {dt:.3f} s")
    if a.out:
        np.save(a.out, table)


if __name__ == "__main__":
    main()
