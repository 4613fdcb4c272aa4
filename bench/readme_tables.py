#!/usr/bin/env python3
"""Condenses bench/results/tradeoff.md into the README's speed/accuracy table (stdout)."""
import sys

src = sys.argv[1] if len(sys.argv) > 1 else "bench/results/tradeoff.md"
rows = {}
for line in open(src, encoding="utf-8"):
    if not line.startswith("| ") or line.startswith(("| model", "|---")):
        continue
    c = [x.strip() for x in line.strip().strip("|").split("|")]
    if len(c) == 10:  # the models table: model, variant, precision, ns CPU, ns wall, M/s, max, median, n, non-finite
        rows.setdefault((c[0], c[1]), {})[c[2]] = c
print("| model | variant | reference ns/eval | fast ns/eval | fast M evals/s | fast max rel. error | fast median rel. error |")
print("|---|---|---:|---:|---:|---:|---:|")
for (model, variant), d in rows.items():
    r, f = d["reference"], d["fast"]
    print(f"| `{model}` | {variant} | {r[3]} | {f[3]} | {f[5]} | {f[6]} | {f[7]} |")
