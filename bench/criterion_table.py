#!/usr/bin/env python3
"""Condenses the criterion results of `cargo bench -p brdf --bench eval` (read from
target/criterion/<group>/.../new/{benchmark,estimates}.json) into a markdown table on stdout:
median time per iteration, ns per (wi, wo) pair and pairs per second, one row per benchmark,
grouped as the bench defines them. `bench/results/criterion.md` is this output.

Usage: python3 bench/criterion_table.py [--target DIR] [--title TEXT]
"""
import argparse
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GROUPS = ["one_core", "components", "merl_all_cores", "merl_one_thread"]


def fmt_time(ns):
    for unit, scale in (("s", 1e9), ("ms", 1e6), ("µs", 1e3)):
        if ns >= scale:
            return f"{ns / scale:.4g} {unit}"
    return f"{ns:.4g} ns"


def load(target):
    rows = []
    base = os.path.join(target, "criterion")
    for dirpath, _dirs, files in os.walk(base):
        if os.path.basename(dirpath) != "new" or "benchmark.json" not in files:
            continue
        with open(os.path.join(dirpath, "benchmark.json")) as f:
            bench = json.load(f)
        with open(os.path.join(dirpath, "estimates.json")) as f:
            est = json.load(f)
        elements = (bench.get("throughput") or {}).get("Elements")
        rows.append({
            "group": bench["group_id"],
            "id": bench["full_id"],
            "median_ns": est["median"]["point_estimate"],
            "elements": elements,
        })
    order = {g: i for i, g in enumerate(GROUPS)}
    rows.sort(key=lambda r: (order.get(r["group"], len(GROUPS)), r["id"]))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--target", default=os.path.join(ROOT, "target"))
    ap.add_argument("--title", default="Criterion run (`cargo bench -p brdf --bench eval`)")
    args = ap.parse_args()
    rows = load(args.target)
    if not rows:
        sys.exit(f"no criterion results under {args.target}/criterion; run `cargo bench -p brdf --bench eval` first")
    print(f"# {args.title}\n")
    print("Median time per iteration (criterion's estimate); one element is one (wi, wo) pair with "
          "all three channels. `one_core` and `components` iterate over 65,536 pairs passed in the "
          "driver's chunks, `merl_*` over the 1,458,000 MERL pairs through `brdf::evaluate_into`.\n")
    group = None
    for r in rows:
        if r["group"] != group:
            group = r["group"]
            print(f"\n## `{group}`\n")
            print("| benchmark | median time | ns per pair | M pairs/s |")
            print("|---|---:|---:|---:|")
        name = r["id"][len(group) + 1:] if r["id"].startswith(group + "/") else r["id"]
        if r["elements"]:
            per = r["median_ns"] / r["elements"]
            print(f"| {name} | {fmt_time(r['median_ns'])} | {per:.2f} | {1e3 / per:.1f} |")
        else:
            print(f"| {name} | {fmt_time(r['median_ns'])} | | |")


if __name__ == "__main__":
    main()
