#!/usr/bin/env python3
"""Every row of a default 128 x 128 f16 LUT against a fine rule (issue 13's error bars).

For each table of `lut_speed.py` (`CASES`): the service's values before rounding (the
`lut_table` example) against the same table at `lut_speed.py`'s truth rule (256 x 128, f64,
`LUT_TRUTH_RULE`), row by row: whether each row's own estimate (`row_errors`) is at least its
true error and at most 10x it (where the true error exceeds 1e-9), and the spread of
estimate / true. The test suite checks 8-row tables and
`lut_speed.py` every 16th row; this checks all 128 rows, in half a minute to two minutes per
table on two cores.

    python3 bench/lut_rows_honest.py [substring of a table name ...]

Needs `cargo build --release -p brdf --example lut_table`. Exits 1 if a row's estimate is
below its true error or more than 10x it.
"""

import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from lut_speed import CASES, TRUTH_RULE, run_table  # noqa: E402


def check(name, request, tmp):
    request = dict(request, dtype="f16")
    lines, v = run_table(request, 1, os.path.join(tmp, "values.f32"))
    info = lines[0]
    _, t = run_table(request, 1, os.path.join(tmp, "truth.f64"),
                     env={"LUT_TRUTH_RULE": TRUTH_RULE}, dtype="<f8")
    rows = len(info["row_errors"])
    v = v.astype(np.float64).reshape(rows, -1)
    t = t.reshape(rows, -1)
    err = np.abs(v - t).max(axis=1)
    est = np.array(info["row_errors"])
    below = [j for j in range(rows) if est[j] < err[j]]
    loose = [j for j in range(rows) if err[j] > 1e-9 and est[j] > 10 * err[j]]
    shown = err > 1e-9
    ratio = est[shown] / err[shown]
    print(f"{name}: {rows} rows, worst true error {err.max():.3e}, table estimate "
          f"{info['max_error']:.3e}, estimate/true per row {ratio.min():.2f}-{ratio.max():.2f}, "
          f"rows below their true error: {len(below)}, over 10x it: {len(loose)}")
    for j in (below + loose)[:10]:
        print(f"    row {j} (parameter {info['row_params'][j]:.4g}, rule {info['row_rules'][j]}): "
              f"estimate {est[j]:.3e}, true {err[j]:.3e}")
    return not below and not loose


def main():
    wanted = sys.argv[1:]
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        for name, request in CASES:
            if not wanted or any(w in name for w in wanted):
                ok &= check(name, request, tmp)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
