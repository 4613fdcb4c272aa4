#!/usr/bin/env python3
"""The service's fitter against scipy.optimize.least_squares (issue 11): Cook-Torrance
(default options) fitted to pseudo-measurements in the MERL layout (published SGD fits,
crates/brdf/data), the same subsample, weights and starts for both (exported by the service's
`fit` example), E2 on every valid bin. Runs are interleaved (service, scipy, service) on the
same machine; the service's time is the better of its two runs, as is scipy's of its one
(scipy takes seconds, so one run). Writes bench/results/fit_vs_scipy.md.

Usage: python3 bench/fit_vs_scipy.py [--samples N] [--materials a,b,...] [--out FILE]
Needs: cargo, numpy, scipy.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIT = os.path.join(ROOT, "target", "release", "examples", "fit")


def rust(material, samples, export=None):
    cmd = [FIT, "--published", material, "--source", "bagher_sgd", "--models", "cook_torrance"]
    if samples:
        cmd += ["--samples", str(samples)]
    if export:
        cmd += ["--export", export]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out)["fits"][0]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=None)
    ap.add_argument(
        "--materials",
        default="gold-metallic-paint2,alum-bronze,gray-plastic",
    )
    ap.add_argument("--out", default=os.path.join("bench", "results", "fit_vs_scipy.md"))
    args = ap.parse_args()
    subprocess.run(
        ["cargo", "build", "--release", "-p", "brdf", "--example", "fit"], check=True, cwd=ROOT
    )
    rows = []
    for m in args.materials.split(","):
        with tempfile.TemporaryDirectory() as d:
            first = rust(m, args.samples, export=d)
            peer = json.loads(
                subprocess.run(
                    [sys.executable, os.path.join(ROOT, "bench", "scipy_fit.py"), d],
                    check=True, capture_output=True, text=True,
                ).stdout
            )
            check = json.load(open(os.path.join(d, "check.json")))
        second = rust(m, args.samples)
        ours_ms = min(first["time_ms"], second["time_ms"])
        # The same model on both sides: the E2 of the first start on the subsample agrees.
        agree = abs(peer["check_e2_of_start"] - check["e2_sample_start0"]) <= 1e-9 * check["e2_sample_start0"]
        rows.append((m, first, peer, ours_ms, agree))
        print(m, first["errors"]["e2"], peer["e2"], ours_ms, peer["time_ms"], agree, file=sys.stderr)
    lines = [
        "# Fitter against scipy.optimize.least_squares",
        "",
        "Regenerate: `python3 bench/fit_vs_scipy.py` (" + ("samples " + str(args.samples) if args.samples else "default samples") + ").",
        "Cook-Torrance (beckmann, v_cavity, dielectric) fitted to the published SGD fit of each",
        "material, evaluated in the MERL layout as a pseudo-measurement (not the MERL measurement).",
        "Same subsample, weights and starting points; E2 on every valid bin. Time: fit plus the",
        "final E2, wall clock; the service uses both cores (rayon), scipy/numpy one. The machine is",
        "shared with other jobs, so only the ratio, measured in the same run, means something.",
        "",
        "| material | samples | E2 service | E2 scipy | ratio | time service (ms) | time scipy (ms) | speed-up | same model |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for m, ours, peer, ms, agree in rows:
        lines.append(
            f"| {m} | {peer['samples']} | {ours['errors']['e2']:.6f} | {peer['e2']:.6f} | "
            f"{ours['errors']['e2'] / peer['e2']:.4f} | {ms:.0f} | {peer['time_ms']:.0f} | "
            f"{peer['time_ms'] / ms:.1f}x | {'yes' if agree else 'NO'} |"
        )
    out = os.path.join(ROOT, args.out)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    with open(out, "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
