#!/usr/bin/env python3
"""LUT speed and accuracy against the generator renderers use (issue 13), in one run.

Times the NumPy Karis generator (bench/karis_dfg.py: 1024 Hammersley GGX samples per texel)
and the service's default 128 x 128 f16 DFG table of every LUT model (through the core, the
`lut_table` example: compute time only, no process start or I/O), in interleaved rounds, and
reports medians. Errors are measured against a fine rule (256 x 128 nodes, f32) on every 16th
row of the table: the service's values after rounding to the requested dtype, and the
generator's in float64. Then the same for a fine tolerance (1e-5, the f32 default). Writes
bench/results/lut_speed.md.

Usage: python3 bench/lut_speed.py [--rounds 3] [--no-build]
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
TRUTH_ROWS = list(range(4, SIZE, 16))
TRUTH_RULE = "256x128"
FINE_TOLERANCE = 1e-5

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


def run_table(request, rounds=1, out=None, env=None, dtype="<f4"):
    args = [BIN, json.dumps(request), str(rounds)] + ([out] if out else [])
    p = subprocess.run(args, capture_output=True, text=True, check=True,
                       env=dict(os.environ, **(env or {})))
    lines = [json.loads(x) for x in p.stdout.splitlines() if x.strip()]
    values = None
    if out:
        values = np.fromfile(out, dtype=dtype)
    return lines, values


def truth_rows(request):
    """The fine-rule values of TRUTH_ROWS, shape (len, W, C), from one-row tiles."""
    rows = []
    for j in TRUTH_ROWS:
        req = dict(request, dtype="f32", rows={"start": j, "stop": j + 1})
        # In f64 (`lut_table` writes the truth unrounded): values of `low_microfacet` reach
        # the hundreds, where an f32 step (1.5e-5) exceeds the fine tolerance.
        _, v = run_table(req, 1, "/tmp/lut_truth.f64", env={"LUT_TRUTH_RULE": TRUTH_RULE},
                         dtype="<f8")
        rows.append(v.reshape(SIZE, -1))
    return np.array(rows, dtype=np.float64)


def stored(values, dtype):
    v = values.reshape(SIZE, SIZE, -1)
    if dtype == "f16":
        v = v.astype(np.float16)
    return v.astype(np.float64)[TRUTH_ROWS]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--no-build", action="store_true")
    ap.add_argument("--only", help="substring of the table names to run (the pipeline table always runs)")
    ap.add_argument("--skip", help="substring of the table names to leave out")
    ap.add_argument("--out", default=os.path.join(ROOT, "bench", "results", "lut_speed.md"))
    a = ap.parse_args()
    ap_skip = a.skip
    global CASES
    if ap_skip:
        CASES = [c for c in CASES if ap_skip not in c[0]]
    if a.only:
        CASES = [CASES[0]] + [c for c in CASES[1:] if a.only in c[0]]
    if not a.no_build:
        subprocess.run(
            ["cargo", "build", "--release", "-p", "brdf", "--example", "lut_table"],
            cwd=ROOT,
            check=True,
        )
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load = os.getloadavg()

    # Speed. The pipeline table: interleaved rounds (the generator, then the table). Every
    # other table: one run right after a run of the generator (each pair interleaved), since a
    # default bagher_sgd table takes minutes on a shared machine.
    karis_times, times, last, pair = [], {n: [] for n, _ in CASES}, {}, {}
    karis_table = None
    for k, (name, req) in enumerate(CASES):
        for _ in range(a.rounds if k == 0 else 1):
            t0 = time.perf_counter()
            karis_table = karis_dfg.dfg(SIZE, SIZE, 1024)
            karis_times.append(time.perf_counter() - t0)
            pair[name] = karis_times[-1]
            lines, values = run_table(dict(req, dtype="f16"), 1, "/tmp/lut_default.f32")
            times[name].append(lines[-1]["seconds"])
            last[name] = (lines[-1], values)
    karis_med = statistics.median(karis_times[: a.rounds])

    # Accuracy of the default tables on the truth rows; the fine tolerance as one-row tiles of
    # the truth rows (its full-table time estimated as 128/len(TRUTH_ROWS) times theirs).
    rows = []
    karis_err = None
    for name, req in CASES:
        truth = truth_rows(req)
        info, values = last[name]
        err_stored = np.abs(stored(values, "f16") - truth).max()
        err_quad = np.abs(stored(values, "f32") - truth).max()
        if karis_err is None:
            karis_err = np.abs(karis_table[TRUTH_ROWS] - truth[:, :, :2]).max()
        fine_time, fine_max, fine_rules, fine_vals, fine_conv = 0.0, 0.0, [], [], True
        for j in TRUTH_ROWS:
            fine_req = dict(req, dtype="f32", accuracy={"tolerance": FINE_TOLERANCE},
                            rows={"start": j, "stop": j + 1})
            fl, fv = run_table(fine_req, 1, "/tmp/lut_fine.f32")
            fine_time += fl[-1]["seconds"]
            fine_max = max(fine_max, fl[-1]["max_error"])
            fine_rules.append(fl[-1]["rule"])
            fine_conv = fine_conv and fl[-1]["converged"]
            fine_vals.append(fv.reshape(SIZE, -1))
        fine_err = np.abs(np.array(fine_vals, dtype=np.float64) - truth).max()
        rows.append(
            dict(
                name=name,
                time=statistics.median(times[name]),
                karis_pair=pair[name],
                info=info,
                err_stored=err_stored,
                err_quad=err_quad,
                fine_time=fine_time * SIZE / len(TRUTH_ROWS),
                fine_info={"max_error": fine_max, "converged": fine_conv,
                           "rule": max(fine_rules, key=lambda r: int(r.split("x")[0]) * int(r.split("x")[1]))},
                fine_err=fine_err,
            )
        )

    out = []
    out.append("# LUT speed and accuracy against the NumPy Karis generator\n")
    out.append(f"- Run: {started}; load average at start: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; "
               f"{os.cpu_count()} logical cores, shared")
    out.append("- Command: `python3 bench/lut_speed.py " + " ".join(sys.argv[1:]) + "`")
    out.append("- Speed: the pipeline table, medians of interleaved rounds (the generator, then the "
               "table); every other table one run, right after its own run of the generator, and "
               "compared with that run. Service times are compute only (validation and rows, rayon "
               "on all cores), from the `lut_table` example; the generator is NumPy in this process.")
    out.append(f"- Errors: max |value - fine rule| over every 16th row ({len(TRUTH_ROWS)} rows x "
               f"{SIZE} columns x channels), fine rule = 256 x 128 nodes in f64. \"stored\" = after "
               "rounding to the table's dtype (f16 for the defaults); \"before rounding\" = the "
               "f32 values; the estimate is the table's own `max_error` (of the values before "
               "rounding). Default = no `accuracy` (f16: tolerance 2.4e-4, scaled by max(1, |value|)); "
               "fine = `{\"tolerance\": 1e-5}` (absolute), f32, as one-row tiles of the same rows.\n")
    g = rows[0]
    out.append("## The pipeline table (Filament/UE4 GGX DFG, 128 x 128, f16, default accuracy)\n")
    out.append("| | time (s, median) | worst error |")
    out.append("|---|---:|---:|")
    out.append(f"| NumPy Karis generator, 1024 samples/texel | {karis_med:.3f} | {karis_err:.2e} |")
    out.append(f"| service, default (tolerance 2.4e-4) | {g['time']:.3f} | {g['err_stored']:.2e} (stored f16) |")
    out.append(f"\nSpeed-up: **{karis_med / g['time']:.1f}x** (target: at least 10x); "
               f"error: {g['err_stored']:.2e} against the generator's {karis_err:.2e}.\n")
    out.append(f"## Every LUT model: default (f16, tolerance 2.4e-4) and fine (f32, tolerance {FINE_TOLERANCE:g})\n")
    out.append("| table | default time (s) | / generator time (its run just before) | evaluations per texel | precision | true error, stored f16 | before rounding | estimate | converged | largest texel rule | fine time (s, est. full table) | fine true error | fine estimate | fine converged | fine largest rule |")
    out.append("|---|---:|---:|---:|---|---:|---:|---:|---|---|---:|---:|---:|---|---|")
    for r in rows:
        out.append(
            f"| {r['name']} | {r['time']:.3f} | {r['time'] / r['karis_pair']:.2f} | "
            f"{r['info']['evaluations'] / (SIZE * SIZE):,.0f} | {r['info']['precision']} | {r['err_stored']:.2e} | "
            f"{r['err_quad']:.2e} | {r['info']['max_error']:.2e} | {r['info']['converged']} | {r['info']['rule']} | "
            f"{r['fine_time']:.3f} | {r['fine_err']:.2e} | {r['fine_info']['max_error']:.2e} | "
            f"{r['fine_info']['converged']} | {r['fine_info']['rule']} |"
        )
    out.append(f"\nTarget: every default table within 2x of the generator's time ({karis_med:.3f} s).")
    out.append(f"\nAll generator times (s): {', '.join(f'{t:.3f}' for t in karis_times)}")
    for name, _ in CASES:
        out.append(f"\n{name} times (s): {', '.join(f'{t:.3f}' for t in times[name])}")
    text = "\n".join(out) + "\n"
    os.makedirs(os.path.join(ROOT, "bench", "results"), exist_ok=True)
    with open(a.out, "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
