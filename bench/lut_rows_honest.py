#!/usr/bin/env python3
"""Every row of a default 128 x 128 f16 LUT against a fine rule (issue 13's error bars).

For each table: the service's values before rounding (the `lut_table` example) against the
same table at a 256 x 128 rule in f64 (`LUT_TRUTH_RULE`), row by row: whether each row's own
estimate (`row_errors`) is at least its true error, and the spread of estimate / true. The
test suite checks 8-row tables; `lut_speed.py` checks every 16th row. This checks all 128,
at about half a minute per table on two cores.

    python3 bench/lut_rows_honest.py [substring of a table name ...]

Needs `cargo build --release -p brdf --example lut_table`. Exits 1 if a row's estimate is
below its true error.
"""

import json
import os
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "examples", "lut_table")
TABLES = [
    ("cook_torrance ggx smith perceptual", {"kind": "dfg", "model": "cook_torrance",
     "params": {"distribution": "ggx", "geometry": "smith"}, "roughness": {"mapping": "perceptual"}}),
    ("cook_torrance (beckmann, v_cavity)", {"kind": "dfg", "model": "cook_torrance"}),
    ("bagher_sgd (fitted G1)", {"kind": "dfg", "model": "bagher_sgd"}),
    ("bagher_sgd (smith)", {"kind": "dfg", "model": "bagher_sgd", "params": {"shadowing": "smith"}}),
    ("low_microfacet", {"kind": "dfg", "model": "low_microfacet"}),
    ("guo_retro", {"kind": "dfg", "model": "guo_retro"}),
]


def check(name, request, tmp):
    request = dict(request, dtype="f16")
    values, truth = os.path.join(tmp, "values.f32"), os.path.join(tmp, "truth.f64")
    out = subprocess.run([BIN, json.dumps(request), "1", values], capture_output=True,
                         text=True, check=True).stdout
    info = json.loads(out.splitlines()[0])
    subprocess.run([BIN, json.dumps(request), "1", truth], capture_output=True, check=True,
                   env=dict(os.environ, LUT_TRUTH_RULE="256x128"))
    rows = len(info["row_errors"])
    v = np.fromfile(values, dtype="<f4").astype(np.float64).reshape(rows, -1)
    t = np.fromfile(truth, dtype="<f8").reshape(rows, -1)
    err = np.abs(v - t).max(axis=1)
    est = np.array(info["row_errors"])
    below = [j for j in range(rows) if est[j] < err[j]]
    shown = err > 1e-9
    ratio = est[shown] / err[shown]
    print(f"{name}: {rows} rows, worst true error {err.max():.3e}, table estimate "
          f"{info['max_error']:.3e}, estimate/true per row {ratio.min():.2f}-{ratio.max():.2f}, "
          f"rows below their true error: {len(below)}")
    for j in below[:10]:
        print(f"    row {j}: estimate {est[j]:.3e}, true {err[j]:.3e}")
    return not below


def main():
    wanted = sys.argv[1:]
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        for name, request in TABLES:
            if not wanted or any(w in name for w in wanted):
                ok &= check(name, request, tmp)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
