#!/usr/bin/env python3
"""The MERL-layout table against Mitsuba 3's LLVM backend (issue 12): the same GGX lobe on
the same 1,458,000 direction pairs, timed in interleaved rounds, values checked against ours.

Ours: `POST /v1/evaluate` of `cook_torrance` (distribution ggx, geometry smith_separable,
f0 = 1 so that F = 1, kd = 0, ks = 1, roughness 0.3), `precision: fast`, `.npy`; the time is
the `Server-Timing` `eval` figure (evaluation into the answer buffer, no HTTP, no encoding).

Mitsuba: `roughconductor` with `distribution: ggx`, `alpha: 0.3` and `material: none` (a
perfect mirror, F = 1), variant `llvm_ad_rgb`. `bsdf.eval(ctx, si, wo)` on one vectorised
`SurfaceInteraction3f` holding every pair; the inputs are staged once and `dr.eval`-ed, the
first call (JIT compilation) is a warm-up and is not timed; each timed call traces, launches
and waits for the kernel (`dr.eval` + `dr.sync_thread`). Mitsuba's eval includes the
foreshortening cos θ of its `wo`, so its values are divided by it before the comparison.

The MERL pairs are generated here in NumPy from the bin lower edges of `docs/formats.md` §1
(an independent implementation of the layout), and the service's table is checked against
Mitsuba's on every valid bin: the two evaluate the same function.

Needs Mitsuba 3 in the Python running this (`pip install mitsuba`, into a venv) and, on
Debian 12, LLVM 19 (`apt-get install -y libllvm19`; `DRJIT_LIBLLVM_PATH` is set to
/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 unless already set).

    /tmp/mvenv/bin/python bench/mitsuba_eval.py [--rounds 9] [--url http://127.0.0.1:8080]
        [--out bench/results/mitsuba_eval.md]

Without `--url`, `target/release/reflectance` is started on a free loopback port and stopped
at the end.
"""

import argparse
import http.client
import io
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.parse

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")

ALPHA = 0.3
PAUSE_S = 0.3
REQUEST = {
    "model": "cook_torrance",
    "params": {
        "distribution": "ggx",
        "geometry": "smith_separable",
        "roughness": ALPHA,
        "f0": 1,
        "kd": 0,
        "ks": 1,
    },
    "directions": {"merl": {}},
    "precision": "fast",
}


def merl_pairs():
    """(wi, wo, valid), each pair from its bin's lower edge (docs/formats.md §1), φd fastest."""
    i = np.arange(90, dtype=np.float64)
    theta_h = (i / 90.0) ** 2 * (np.pi / 2)
    theta_d = np.arange(90, dtype=np.float64) / 90.0 * (np.pi / 2)
    phi_d = np.arange(180, dtype=np.float64) / 180.0 * np.pi
    th, td, pd = np.meshgrid(theta_h, theta_d, phi_d, indexing="ij")
    th, td, pd = th.ravel(), td.ravel(), pd.ravel()
    # d from (θd, φd), rotated by θh about y gives wi; wo is wi mirrored about h = (sin θh, 0, cos θh).
    d = np.stack([np.sin(td) * np.cos(pd), np.sin(td) * np.sin(pd), np.cos(td)], axis=1)
    s, c = np.sin(th), np.cos(th)
    wi = np.stack([d[:, 0] * c + d[:, 2] * s, d[:, 1], d[:, 2] * c - d[:, 0] * s], axis=1)
    h = np.stack([s, np.zeros_like(s), c], axis=1)
    wo = 2.0 * np.sum(wi * h, axis=1, keepdims=True) * h - wi
    valid = (wi[:, 2] >= 1e-12) & (wo[:, 2] >= 1e-12)
    return wi, wo, valid


def request(port, body, headers):
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=300)
    conn.request("POST", "/v1/evaluate", body=body, headers=headers)
    resp = conn.getresponse()
    payload = resp.read()
    out = resp.status, {k.lower(): v for k, v in resp.getheaders()}, payload
    conn.close()
    return out


def server_eval_ms(headers):
    for part in headers.get("server-timing", "").split(","):
        name, _, rest = part.strip().partition(";")
        if name == "eval":
            return float(rest.split("dur=")[1])
    raise RuntimeError(f"no eval figure in Server-Timing: {headers.get('server-timing')!r}")


def start_server(binary):
    addr_file = tempfile.NamedTemporaryFile(delete=False).name
    os.unlink(addr_file)
    log = open(os.path.join(tempfile.gettempdir(), "mitsuba_eval_server.log"), "w")
    proc = subprocess.Popen(
        [binary, "--addr", "127.0.0.1:0", "--addr-file", addr_file],
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    deadline = time.time() + 60
    while time.time() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"server exited with {proc.returncode}; see {log.name}")
        if os.path.exists(addr_file):
            port = int(open(addr_file).read().rsplit(":", 1)[1])
            os.unlink(addr_file)
            return proc, port
        time.sleep(0.1)
    proc.terminate()
    raise RuntimeError("server did not write its address within 60 s")


def model_ratios(port, headers, case_body, rounds):
    """Every model's fast MERL table (its defaults) against the case above, interleaved."""
    if rounds <= 0:
        return []
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    conn.request("GET", "/v1/models")
    names = [m["name"] for m in json.loads(conn.getresponse().read())["models"]]
    conn.close()
    times = {name: [] for name in ["case"] + names}
    for _ in range(rounds):
        for name in ["case"] + names:
            if name == "case":
                body = case_body
            else:
                body = json.dumps({"model": name, "directions": {"merl": {}}, "precision": "fast"}).encode()
            status, hdrs, payload = request(port, body, headers)
            if status != 200:
                raise RuntimeError(f"{name}: {status} {payload[:200]!r}")
            times[name].append(server_eval_ms(hdrs))
            time.sleep(PAUSE_S)
    case = statistics.median(times["case"])
    out = [
        f"## Every model's `fast` MERL table against the case above ({rounds} interleaved rounds, medians of the eval figure, defaults)",
        "",
        "| model | eval ms | × the case above |",
        "|---|---|---|",
        f"| cook_torrance ggx / smith_separable / F = 1 (the case) | {case:.1f} | 1.00 |",
    ]
    for name in names:
        m = statistics.median(times[name])
        out.append(f"| {name} | {m:.1f} | {m / case:.2f} |")
    worst = max(names, key=lambda n: statistics.median(times[n]))
    out += ["", f"Slowest: {worst}, {statistics.median(times[worst]) / case:.2f}× (target ≤ 4).", ""]
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--url", help="a running server (default: start target/release/reflectance)")
    ap.add_argument("--binary", default=os.path.join(ROOT, "target", "release", "reflectance"))
    ap.add_argument("--out", default=os.path.join(HERE, "results", "mitsuba_eval.md"))
    ap.add_argument("--model-rounds", type=int, default=3,
                    help="rounds of every model's fast MERL table (defaults) against the case above; 0 skips")
    args = ap.parse_args()

    import drjit as dr
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")

    proc = None
    if args.url:
        port = urllib.parse.urlparse(args.url).port or 80
    else:
        proc, port = start_server(args.binary)
    try:
        body = json.dumps(REQUEST).encode()
        headers = {"Content-Type": "application/json", "Accept": "application/x-npy"}

        wi, wo, valid = merl_pairs()
        n = wi.shape[0]
        bsdf = mi.load_dict(
            {"type": "roughconductor", "distribution": "ggx", "alpha": ALPHA, "material": "none"}
        )
        ctx = mi.BSDFContext()
        si = dr.zeros(mi.SurfaceInteraction3f, n)
        si.wi = mi.Vector3f(*[wi[:, k].astype(np.float32) for k in range(3)])
        mwo = mi.Vector3f(*[wo[:, k].astype(np.float32) for k in range(3)])
        dr.eval(si, mwo)
        dr.sync_thread()

        def mitsuba_eval():
            value = bsdf.eval(ctx, si, mwo)
            dr.eval(value)
            dr.sync_thread()
            return value

        warm = mitsuba_eval()  # JIT compilation, not timed
        ours_ms, theirs_ms = [], []
        for _ in range(args.rounds):
            t0 = time.perf_counter()
            mitsuba_eval()
            theirs_ms.append((time.perf_counter() - t0) * 1e3)
            # Dr.Jit's workers spin a while after a kernel; let them sleep before our request
            # (and our pool before the next round), so neither run shares the cores.
            time.sleep(PAUSE_S)
            status, hdrs, payload = request(port, body, headers)
            time.sleep(PAUSE_S)
            if status != 200:
                raise RuntimeError(f"service answered {status}: {payload[:300]!r}")
            ours_ms.append(server_eval_ms(hdrs))

        table = np.load(io.BytesIO(payload)).reshape(n, 3).astype(np.float64)
        theirs = np.asarray(warm.x, dtype=np.float64) / wo[:, 2].astype(np.float32)
        ref = theirs[valid]
        ours = table[valid, 0]
        mask = ref > 1e-30
        rel = np.abs(ours[mask] - ref[mask]) / ref[mask]
        worst = int(np.argmax(rel))
        # The cosine floor (z raised to 1e-6) is ours alone; away from it the two must agree.
        away = (np.minimum(wi[valid, 2], wo[valid, 2]) > 1e-4)[mask]
        rel_away = rel[away]
        invalid_zero = bool(np.all(table[~valid] == 0.0))

        med_ours, med_theirs = statistics.median(ours_ms), statistics.median(theirs_ms)
        lines = [
            "# MERL-layout evaluation against Mitsuba 3 (issue 12)",
            "",
            f"`python bench/mitsuba_eval.py --rounds {args.rounds}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
            f"{os.cpu_count()} cores shared with other jobs, Mitsuba {mi.__version__} (`llvm_ad_rgb`), "
            f"Dr.Jit {dr.__version__}, NumPy {np.__version__}, Python {platform.python_version()}.",
            "",
            f"{n:,} pairs of the MERL layout (bin lower edges), GGX α = {ALPHA}, separable Smith G, F = 1. "
            "Ours: `cook_torrance` `fast` `.npy`, the `Server-Timing` eval figure. Mitsuba: "
            "`roughconductor` (`material: none`), `bsdf.eval` on staged inputs, warm (JIT excluded), "
            "trace + launch + wait. Interleaved rounds, one of each per round.",
            "",
            "| | median ms | min ms | rounds (ms) |",
            "|---|---|---|---|",
            f"| reflectance eval | {med_ours:.2f} | {min(ours_ms):.2f} | {', '.join(f'{v:.1f}' for v in ours_ms)} |",
            f"| Mitsuba 3 eval | {med_theirs:.2f} | {min(theirs_ms):.2f} | {', '.join(f'{v:.1f}' for v in theirs_ms)} |",
            "",
            f"Ratio ours / Mitsuba (medians): **{med_ours / med_theirs:.2f}** (target ≤ 1).",
            "",
            "Same work: on the valid bins where Mitsuba's value exceeds 1e-30 "
            f"({int(mask.sum()):,} bins), the max relative difference of our red channel from Mitsuba's "
            f"value / cos θo is {rel.max():.2e} (median {np.median(rel):.1e}; worst at wi_z = "
            f"{wi[valid][mask][worst, 2]:.3g}, wo_z = {wo[valid][mask][worst, 2]:.3g}); "
            f"{rel_away.max():.2e} where both cosines exceed 1e-4 (our cosine floor of 1e-6 is not "
            f"Mitsuba's). Invalid bins are 0 in our table: {invalid_zero}.",
            "",
        ]
        lines += model_ratios(port, headers, body, args.model_rounds)
        text = "\n".join(lines)
        print(text)
        with open(args.out, "w") as f:
            f.write(text)
    finally:
        if proc is not None:
            proc.terminate()
            proc.wait(timeout=10)


if __name__ == "__main__":
    sys.exit(main())
