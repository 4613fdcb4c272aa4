#!/usr/bin/env python3
"""The survey's comparison (issue 11), reproduced on the data available: the published SGD
(Bagher et al. 2012) and Low et al. 2012 fits of the materials the survey names, evaluated in
the MERL layout as pseudo-measurements, and every other model fitted to them by the service
(E2, default samples and seed). With `--merl-dir DIR` (files MATERIAL.binary) the same
command fits every model to the real MERL measurements instead.

These are published fits, not the MERL measurements: a model that is exact for the source
reaches E2 = 0, and the table ranks how well each model imitates each published fit.

Usage: python3 bench/fit_survey.py [--merl-dir DIR] [--materials a,b] [--samples N]
Writes bench/results/fit_survey.md.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIT = os.path.join(ROOT, "target", "release", "examples", "fit")
MATERIALS = [
    "gray-plastic",
    "gold-metallic-paint2",
    "gold-metallic-paint3",
    "alum-bronze",
    "hematite",
    "violet-acrylic",
    "specular-violet-phenolic",
]
SOURCES = ["bagher_sgd", "low_smooth", "low_microfacet"]


def run(args):
    out = subprocess.run([FIT] + args, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--merl-dir")
    ap.add_argument("--materials", default=",".join(MATERIALS))
    ap.add_argument("--samples")
    args = ap.parse_args()
    subprocess.run(["cargo", "build", "--release", "-p", "brdf", "--example", "fit"], check=True, cwd=ROOT)
    extra = ["--samples", args.samples] if args.samples else []
    rows = []  # (material, source, answer)
    for m in args.materials.split(","):
        if args.merl_dir:
            jobs = [("MERL measurement", ["--merl", os.path.join(args.merl_dir, m + ".binary")])]
        else:
            jobs = [(s, ["--published", m, "--source", s, "--exclude-source"]) for s in SOURCES]
        for source, a in jobs:
            answer = run(a + ["--models", "all"] + extra)
            rows.append((m, source, answer))
            best = answer["fits"][0]
            print(f"{m} {source}: best {best['model']} e2 {best['errors']['e2']:.5f}", file=sys.stderr)
    models = sorted({f["model"] for _, _, a in rows for f in a["fits"]}, key=lambda n: n)
    lines = [
        "# Fitting every model to the survey's materials",
        "",
        "Regenerate: `python3 bench/fit_survey.py`"
        + (" --merl-dir " + args.merl_dir if args.merl_dir else "")
        + ". E2 (Löw 2012 as BBM implements it, cosine inside the log; MERL bin weights) on every",
        "valid bin; default samples and seed.",
        "",
    ]
    if not args.merl_dir:
        lines += [
            "**These are published fits, not the MERL measurements.** Each row takes a published fit",
            "(SGD: Bagher et al. 2012; Löw smooth and microfacet: Löw et al. 2012; `crates/brdf/data/`)",
            "as a pseudo-measurement in the MERL layout and fits every other model to it, so it ranks",
            "how well each model imitates that published fit. With real MERL files,",
            "`python3 bench/fit_survey.py --merl-dir DIR` gives the real comparison.",
            "",
        ]
    lines += ["| material | source | " + " | ".join(models) + " | best |",
              "|---|---|" + "---|" * len(models) + "---|"]
    for m, source, a in rows:
        e2 = {f["model"]: f["errors"]["e2"] for f in a["fits"]}
        best = a["fits"][0]["model"]
        cells = [f"**{e2[n]:.4f}**" if n == best else (f"{e2[n]:.4f}" if n in e2 else "(source)") for n in models]
        lines.append(f"| {m} | {source} | " + " | ".join(cells) + f" | {best} |")
    cost = {n: [f["cost_ns"]["fast"] or f["cost_ns"]["reference"] for _, _, a in rows for f in a["fits"] if f["model"] == n] for n in models}
    ref = {n: [f["cost_ns"]["reference"] for _, _, a in rows for f in a["fits"] if f["model"] == n] for n in models}
    tms = {n: [f["time_ms"] for _, _, a in rows for f in a["fits"] if f["model"] == n] for n in models}
    lines += [
        "",
        "Cost of each model with its fitted parameters (ns per evaluation, one thread, median over",
        "the rows; measured on a shared machine) and the median fit time:",
        "",
        "| | " + " | ".join(models) + " |",
        "|---|" + "---|" * len(models),
        "| cost_ns.fast | " + " | ".join(f"{statistics.median(cost[n]):.1f}" for n in models) + " |",
        "| cost_ns.reference | " + " | ".join(f"{statistics.median(ref[n]):.1f}" for n in models) + " |",
        "| fit time (ms) | " + " | ".join(f"{statistics.median(tms[n]):.0f}" for n in models) + " |",
    ]
    os.makedirs(os.path.join(ROOT, "bench", "results"), exist_ok=True)
    with open(os.path.join(ROOT, "bench", "results", "fit_survey.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
