#!/usr/bin/env python3
"""End-to-end benchmark of the release server (issue 4), printed as Markdown.

1. The full MERL layout (1,458,000 pairs x 3) as `.npy` for every model of `GET /v1/models`
   (defaults) in both precisions: client wall time per request (median of N after one
   warm-up), and the `Server-Timing` eval / encode split.
2. One-pair `POST /v1/evaluate` throughput and p50 / p99 latency with wrk at 32 connections
   (bounded: 10 s by default), and the count of non-2xx answers and socket errors.
3. The vectorised NumPy cook_torrance (`numpy_cook_torrance.py`) on the same grid, timed in
   the same run, and its values against the service's answer.

The server is started here on 127.0.0.1 and stopped at the end. Traffic goes to loopback only.

    python3 bench/e2e.py [--binary target/release/reflectance] [--port 18471] [--no-build]
"""

import argparse
import http.client
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
MERL_PAIRS = 90 * 90 * 180


def request(port, method, path, body=None, headers=None, timeout=300):
    """(status, headers dict (lower-case names), body bytes, seconds to the last byte)."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout)
    data = json.dumps(body).encode() if body is not None else None
    hdrs = {"Content-Type": "application/json"} if data else {}
    hdrs.update(headers or {})
    start = time.perf_counter()
    conn.request(method, path, body=data, headers=hdrs)
    resp = conn.getresponse()
    payload = resp.read()
    elapsed = time.perf_counter() - start
    out = (resp.status, {k.lower(): v for k, v in resp.getheaders()}, payload, elapsed)
    conn.close()
    return out


def server_timing(value):
    """{'eval': ms, 'encode': ms, ...} from a W3C Server-Timing header."""
    out = {}
    for part in (value or "").split(","):
        m = re.match(r"\s*([A-Za-z0-9_.-]+)\s*(?:;(.*))?$", part)
        if not m:
            continue
        dur = re.search(r"dur=([0-9.eE+-]+)", m.group(2) or "")
        if dur:
            out[m.group(1)] = float(dur.group(1))
    return out


def start_server(binary, port, log):
    proc = subprocess.Popen(
        [binary, "--addr", f"127.0.0.1:{port}"], stdout=log, stderr=subprocess.STDOUT
    )
    deadline = time.time() + 60
    while time.time() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"server exited with {proc.returncode}; see {log.name}")
        try:
            status, _, _, _ = request(port, "GET", "/healthz", timeout=2)
            if status == 200:
                return proc
        except OSError:
            pass
        time.sleep(0.2)
    proc.terminate()
    raise RuntimeError("server did not answer /healthz within 60 s")


def merl_body(model, precision, dtype=None):
    body = {"model": model, "params": {}, "directions": {"merl": {}}, "precision": precision}
    if dtype:
        body["dtype"] = dtype
    return body


def median(xs):
    return statistics.median(xs) if xs else float("nan")


def bench_merl(port, models, repeats):
    rows = []
    for model in models:
        for precision in ("reference", "fast"):
            body = merl_body(model, precision)
            hdr = {"Accept": "application/x-npy"}
            status, headers, payload, _ = request(port, "POST", "/v1/evaluate", body, hdr)
            if status != 200:
                detail = payload[:200].decode(errors="replace").replace("|", "/").replace("\n", " ")
                rows.append((model, precision, None, f"HTTP {status}: {detail}"))
                continue
            totals, evals, encodes = [], [], []
            size = len(payload)
            for _ in range(repeats):
                status, headers, payload, secs = request(port, "POST", "/v1/evaluate", body, hdr)
                if status != 200:
                    break
                st = server_timing(headers.get("server-timing"))
                totals.append(secs * 1e3)
                if "eval" in st:
                    evals.append(st["eval"])
                if "encode" in st:
                    encodes.append(st["encode"])
            rows.append((model, precision, (median(totals), median(evals), median(encodes), size), None))
    return rows


# A level-2 long bracket: the JSON body itself contains "]]".
# No `response` callback: wrk counts non-2xx answers itself, and a Lua call per response
# would take client CPU from the server on this 2-core machine.
WRK_LUA = """wrk.method = "POST"
wrk.body = [==[{body}]==]
wrk.headers["Content-Type"] = "application/json"
"""


def parse_duration_ms(text):
    m = re.match(r"([0-9.]+)(us|ms|s|m)$", text)
    if not m:
        return float("nan")
    scale = {"us": 1e-3, "ms": 1.0, "s": 1e3, "m": 6e4}[m.group(2)]
    return float(m.group(1)) * scale


def bench_wrk(port, model, connections, duration, threads):
    if not shutil.which("wrk"):
        return None, "wrk not installed (apt-get install -y wrk)"
    body = {
        "model": model,
        "params": {},
        "directions": {"pairs": {"wi": [[0.5, 0.0, 0.8660254037844386]],
                                 "wo": [[-0.6123724356957945, 0.3535533905932738, 0.7071067811865476]]}},
    }
    # Check the request once before loading the server with it.
    status, _, payload, _ = request(port, "POST", "/v1/evaluate", body)
    if status != 200:
        return None, f"one-pair request answered {status}: {payload[:200]!r}"
    with tempfile.NamedTemporaryFile("w", suffix=".lua", delete=False) as f:
        f.write(WRK_LUA.format(body=json.dumps(body)))
        script = f.name
    try:
        run = subprocess.run(
            ["wrk", f"-t{threads}", f"-c{connections}", f"-d{duration}s", "--latency",
             "-s", script, f"http://127.0.0.1:{port}/v1/evaluate"],
            capture_output=True, text=True, timeout=duration + 60,
        )
    finally:
        os.unlink(script)
    out = run.stdout
    if ".lua:" in run.stderr:
        return None, f"wrk script error: {run.stderr.strip()[:300]}"
    res = {"raw": out, "stderr": sorted(set(run.stderr.strip().splitlines()))[:3]}
    m = re.search(r"Requests/sec:\s*([0-9.]+)", out)
    res["rps"] = float(m.group(1)) if m else float("nan")
    for pct in ("50", "75", "90", "99"):
        m = re.search(rf"^\s*{pct}(?:\.0+)?%\s+(\S+)", out, re.M)
        res[f"p{pct}"] = parse_duration_ms(m.group(1)) if m else float("nan")
    m = re.search(r"(\d+) requests in", out)
    res["requests"] = int(m.group(1)) if m else 0
    m = re.search(r"Non-2xx or 3xx responses:\s*(\d+)", out)
    res["non2xx"] = int(m.group(1)) if m else 0
    m = re.search(r"Socket errors: connect (\d+), read (\d+), write (\d+), timeout (\d+)", out)
    res["socket_errors"] = sum(int(x) for x in m.groups()) if m else 0
    return res, None


def machine():
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return cpu, os.cpu_count(), load


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--binary", default=os.path.join(ROOT, "target", "release", "reflectance"))
    ap.add_argument("--port", type=int, default=18471)
    ap.add_argument("--no-build", action="store_true", help="do not run cargo build --release")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--connections", type=int, default=32)
    ap.add_argument("--duration", type=int, default=10, help="wrk duration in seconds")
    ap.add_argument("--wrk-threads", type=int, default=2)
    ap.add_argument("--models", help="comma-separated subset (default: every model of /v1/models)")
    args = ap.parse_args()

    if not args.no_build:
        subprocess.run(["cargo", "build", "--release", "-p", "reflectance"], cwd=ROOT, check=True)
    cpu, cores, load = machine()
    print("# End-to-end benchmark\n")
    print(f"- Machine: {cpu}, {cores} logical cores; load average before the run "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print(f"- Run: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(f"- Command: `{' '.join(['python3', 'bench/e2e.py'] + sys.argv[1:])}` "
          f"(or `bash bench/e2e.sh`); server `{os.path.relpath(args.binary, ROOT)} --addr 127.0.0.1:{args.port}`, "
          f"load generator on the same machine\n")

    log = open(os.path.join(tempfile.gettempdir(), f"reflectance-e2e-{args.port}.log"), "w")
    proc = start_server(args.binary, args.port, log)
    try:
        status, _, payload, _ = request(args.port, "GET", "/v1/models")
        models = [m["name"] for m in json.loads(payload)["models"]] if status == 200 else []
        if args.models:
            models = [m for m in args.models.split(",") if m]

        # 1. MERL tables.
        rows = bench_merl(args.port, models, args.repeats)
        print(f"## MERL layout as `.npy` (1,458,000 pairs × 3, `<f4`, defaults), median of {args.repeats}\n")
        print("| model | precision | total ms (client) | eval ms | encode ms | HTTP + rest ms | eval share | M pairs/s end to end | bytes |")
        print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
        merl_ms = {}
        for model, precision, res, err in rows:
            if res is None:
                print(f"| {model} | {precision} | {err} | | | | | | |")
                continue
            total, ev, enc, size = res
            merl_ms[(model, precision)] = (total, ev, enc)
            rest = total - (ev if ev == ev else 0) - (enc if enc == enc else 0)
            print(f"| {model} | {precision} | {total:.1f} | {ev:.1f} | {enc:.1f} | {rest:.1f} | "
                  f"{ev / total * 100:.0f} % | {MERL_PAIRS / total / 1e3:.1f} | {size} |")
        print()

        # 2. One-pair throughput.
        one_model = "cook_torrance" if "cook_torrance" in models else (models[0] if models else "lambert")
        res, err = bench_wrk(args.port, one_model, args.connections, args.duration, args.wrk_threads)
        print(f"## One-pair `evaluate` (`{one_model}`, defaults, JSON), wrk {args.wrk_threads} threads, "
              f"{args.connections} connections, {args.duration} s\n")
        if res is None:
            print(f"not measured: {err}\n")
        else:
            print("| requests/s | p50 ms | p75 ms | p90 ms | p99 ms | requests | non-2xx | socket errors |")
            print("|---:|---:|---:|---:|---:|---:|---:|---:|")
            print(f"| {res['rps']:.0f} | {res['p50']:.3f} | {res['p75']:.3f} | {res['p90']:.3f} | "
                  f"{res['p99']:.3f} | {res['requests']} | {res['non2xx']} | {res['socket_errors']} |\n")
            for line in res["stderr"]:
                print(f"- wrk: {line}")
            if res["stderr"]:
                print()

        # 3. NumPy on the same grid.
        print("## NumPy cook_torrance on the same grid\n")
        try:
            sys.path.insert(0, HERE)
            import numpy as np  # noqa: F401
            import numpy_cook_torrance as ref

            np_med, np_times, ours = ref.timed(args.repeats)
            url = f"http://127.0.0.1:{args.port}"
            print(f"NumPy {np.__version__}, f64, grid and evaluation: median {np_med * 1e3:.1f} ms "
                  f"(runs {', '.join(f'{t * 1e3:.0f}' for t in np_times)} ms).\n")
            print("| service answer | max rel. error vs NumPy | median | values > 1e-30 | service ms | NumPy / service | HTTP + encode share |")
            print("|---|---:|---:|---:|---:|---:|---:|")
            for precision, dtype in (("reference", "float64"), ("reference", None), ("fast", None)):
                try:
                    theirs = ref.fetch_npy(url, precision, dtype)
                    mx, md, n, _, _ = ref.compare(ours, theirs)
                except Exception as e:  # a dtype the server does not offer, a 4xx, ...
                    print(f"| {precision} {dtype or 'f4'} | failed: {e} | | | | | |")
                    continue
                t = merl_ms.get(("cook_torrance", precision))
                if t and dtype is None:
                    total, ev, _ = t
                    print(f"| {precision} {theirs.dtype} | {mx:.3e} | {md:.3e} | {n} | {total:.1f} | "
                          f"{np_med * 1e3 / total:.1f}× | {(total - ev) / total * 100:.0f} % |")
                else:
                    print(f"| {precision} {theirs.dtype} | {mx:.3e} | {md:.3e} | {n} | — | — | — |")
            print()
        except ImportError as e:
            print(f"not measured: {e} (python3 -m pip install numpy)\n")
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()
    print("Timings are from a shared 2-core machine; compare ratios measured in the same run.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
