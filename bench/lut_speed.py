#!/usr/bin/env python3
"""LUT speed and accuracy against the generator renderers use (issue 13), in one run.

Times the NumPy Karis generator (bench/karis_dfg.py: 1024 Hammersley GGX samples per texel)
and the service's default 128 x 128 f16 DFG table of every LUT model (through the core, the
`lut_table` example: compute time only, no process start or I/O), in interleaved rounds, and
reports medians. Errors are measured against a fine rule (256 x 128 nodes, f32) on every 8th
row of the table: the service's values after rounding to the requested dtype, and the
generator's in float64. Then the same for a fine tolerance (1e-6, f32). Writes
bench/results/lut_speed.md.

Usage: python3 bench/lut_speed.py [--rounds 5] [--no-build]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import karis_dfg  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "examples", "lut_table")
SIZE = 128
TRUTH_ROWS = list(range(4, SIZE, 8))
TRUTH_RULE = {"nodes": 256, "azimuthal_nodes": 128}
FINE_TOLERANCE = 1e-6

GGX = {
    "kind": "dfg",
    "model": "cook_torrance",
    "params": {"distribution": "ggx", "geometry": "smith"},
    "roughness": {"mapping": "perceptual"},
}
CASES = [
    ("cook_torrance ggx smith perceptual (pipeline table)", GGX),
    ("cook_torrance (beckmann, v_cavity)", {"kind": "dfg", "model": "cook_torrance"}),
    ("bagher_sgd (fitted G1)", {"kind": "dfg", "model": "bagher_sgd"}),
    (
        "bagher_sgd (smith)",
        {"kind": "dfg", "model": "bagher_sgd", "params": {"shadowing": "smith"}},
    ),
    ("low_microfacet", {"kind": "dfg", "model": "low_microfacet"}),
    ("guo_retro", {"kind": "dfg", "model": "guo_retro"}),
]


def run_table(request, rounds=1, out=None):
    args = [BIN, json.dumps(request), str(rounds)] + ([out] if out else [])
    p = subprocess.run(args, capture_output=True, text=True, check=True)
    lines = [json.loads(x) for x in p.stdout.splitlines() if x.strip()]
    values = None
    if out:
        values = np.fromfile(out, dtype="<f4")
    return lines, values


def truth_rows(request):
    """The fine-rule values of TRUTH_ROWS, shape (len, W, C), from one-row tiles."""
    rows = []
    for j in TRUTH_ROWS:
        req = dict(request, dtype="f32", accuracy=TRUTH_RULE, rows={"start": j, "stop": j + 1})
        _, v = run_table(req, 1, "/tmp/lut_truth.f32")
        rows.append(v.reshape(SIZE, -1))
    return np.array(rows, dtype=np.float64)


def stored(values, dtype):
    v = values.reshape(SIZE, SIZE, -1)
    if dtype == "f16":
        v = v.astype(np.float16)
    return v.astype(np.float64)[TRUTH_ROWS]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--no-build", action="store_true")
    a = ap.parse_args()
    if not a.no_build:
        subprocess.run(
            ["cargo", "build", "--release", "-p", "brdf", "--example", "lut_table"],
            cwd=ROOT,
            check=True,
        )
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load = os.getloadavg()

    # Speed: interleaved rounds, the generator first in each round.
    karis_times, times, last = [], {n: [] for n, _ in CASES}, {}
    karis_table = None
    for _ in range(a.rounds):
        t0 = time.perf_counter()
        karis_table = karis_dfg.dfg(SIZE, SIZE, 1024)
        karis_times.append(time.perf_counter() - t0)
        for name, req in CASES:
            lines, values = run_table(dict(req, dtype="f16"), 1, "/tmp/lut_default.f32")
            times[name].append(lines[-1]["seconds"])
            last[name] = (lines[-1], values)
    karis_med = statistics.median(karis_times)

    # Accuracy of the default tables, and the fine tolerance (one run each).
    rows = []
    karis_err = None
    for name, req in CASES:
        truth = truth_rows(req)
        info, values = last[name]
        err_stored = np.abs(stored(values, "f16") - truth).max()
        err_quad = np.abs(stored(values, "f32") - truth).max()
        if karis_err is None:
            karis_err = np.abs(karis_table[TRUTH_ROWS] - truth[:, :, :2]).max()
        fine_req = dict(req, dtype="f32", accuracy={"tolerance": FINE_TOLERANCE})
        fine_lines, fine_values = run_table(fine_req, 1, "/tmp/lut_fine.f32")
        fine_err = np.abs(stored(fine_values, "f32") - truth).max()
        rows.append(
            dict(
                name=name,
                time=statistics.median(times[name]),
                info=info,
                err_stored=err_stored,
                err_quad=err_quad,
                fine_time=fine_lines[-1]["seconds"],
                fine_info=fine_lines[-1],
                fine_err=fine_err,
            )
        )

    out = []
    out.append("# LUT speed and accuracy against the NumPy Karis generator\n")
    out.append(f"- Run: {started}; load average at start: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; "
               f"{os.cpu_count()} logical cores, shared")
    out.append(f"- Command: `python3 bench/lut_speed.py --rounds {a.rounds}`")
    out.append("- Speed: medians of interleaved rounds (each round: the generator, then every "
               "table once). Service times are compute only (validation and rows, rayon on all "
               "cores), from the `lut_table` example; the generator is NumPy in this process.")
    out.append(f"- Errors: max |value - fine rule| over every 8th row ({len(TRUTH_ROWS)} rows x "
               f"{SIZE} columns x channels), fine rule = 256 x 128 nodes. \"stored\" = after "
               "rounding to the table's dtype (f16 for the defaults); \"before rounding\" = the "
               "f32 values; the estimate is the table's own `max_error` (of the values before "
               "rounding).\n")
    g = rows[0]
    out.append("## The pipeline table (Filament/UE4 GGX DFG, 128 x 128, f16, default accuracy)\n")
    out.append("| | time (s, median) | worst error |")
    out.append("|---|---:|---:|")
    out.append(f"| NumPy Karis generator, 1024 samples/texel | {karis_med:.3f} | {karis_err:.2e} |")
    out.append(f"| service, default (tolerance 2.4e-4) | {g['time']:.3f} | {g['err_stored']:.2e} (stored f16) |")
    out.append(f"\nSpeed-up: **{karis_med / g['time']:.1f}x** (target: at least 10x); "
               f"error: {g['err_stored']:.2e} against the generator's {karis_err:.2e}.\n")
    out.append("## Every LUT model: default (f16, tolerance 2.4e-4) and fine (f32, tolerance 1e-6)\n")
    out.append("| table | default time (s) | / generator time | true error, stored f16 | before rounding | estimate | largest row rule | fine time (s) | fine true error | fine estimate | fine largest rule |")
    out.append("|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---|")
    for r in rows:
        out.append(
            f"| {r['name']} | {r['time']:.3f} | {r['time'] / karis_med:.2f} | {r['err_stored']:.2e} | "
            f"{r['err_quad']:.2e} | {r['info']['max_error']:.2e} | {r['info']['rule']} | "
            f"{r['fine_time']:.3f} | {r['fine_err']:.2e} | {r['fine_info']['max_error']:.2e} | "
            f"{r['fine_info']['rule']} |"
        )
    out.append(f"\nTarget: every default table within 2x of the generator's time ({karis_med:.3f} s).")
    out.append(f"\nAll generator times (s): {', '.join(f'{t:.3f}' for t in karis_times)}")
    for name, _ in CASES:
        out.append(f"\n{name} times (s): {', '.join(f'{t:.3f}' for t in times[name])}")
    text = "\n".join(out) + "\n"
    os.makedirs(os.path.join(ROOT, "bench", "results"), exist_ok=True)
    with open(os.path.join(ROOT, "bench", "results", "lut_speed.md"), "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
