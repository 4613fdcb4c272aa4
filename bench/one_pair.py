#!/usr/bin/env python3
"""One-pair `POST /v1/evaluate` throughput against a bare axum handler (issue 12).

The request is the README's example (lambert, one pair, JSON answer). The comparison is
`examples/bare_axum.rs`: the same route, the JSON body parsed into a `serde_json::Value`, a
fixed answer of the same size as ours, nothing else. Both servers run on this machine at the
same time (idle while the other is measured); wrk (32 connections, 2 threads, `--latency`)
loads them in interleaved rounds of `--duration` seconds, the first server alternating per
round. The service logs its request lines to a file, as a deployment would. Each round also
records the server's process CPU per request (utime + stime from /proc ÷ requests served),
which other jobs on a shared machine disturb less than requests per second.

    python3 bench/one_pair.py [--rounds 4] [--duration 5] [--no-build]
        [--out bench/results/one_pair.md]

Needs wrk (`apt-get install -y wrk`). Builds `cargo build --release --bin reflectance
--example bare_axum` first unless `--no-build`.
"""

import argparse
import http.client
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

# The README's example request of `POST /v1/evaluate`.
BODY = {
    "model": "lambert",
    "params": {"albedo": [0.2, 0.4, 0.6]},
    "directions": {"pairs": {"wi": [[0, 0, 1]], "wo": [[0.6, 0, 0.8]]}},
    "components": ["diffuse"],
    "cosine_weighted": False,
    "precision": "reference",
    "dtype": "float64",
}

# A level-2 long bracket, so the body may hold "]]"; no per-response Lua callback (it would
# take client CPU from the servers on a 2-core machine).
WRK_LUA = """wrk.method = "POST"
wrk.body = [==[{body}]==]
wrk.headers["Content-Type"] = "application/json"
"""


def post(port, body):
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    conn.request("POST", "/v1/evaluate", body=body, headers={"Content-Type": "application/json"})
    resp = conn.getresponse()
    payload = resp.read()
    conn.close()
    return resp.status, payload


def wait_ready(port, proc, name):
    deadline = time.time() + 60
    while time.time() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"{name} exited with {proc.returncode}")
        try:
            post(port, b"{}")
            return
        except OSError:
            time.sleep(0.1)
    raise RuntimeError(f"{name} did not answer within 60 s")


def parse_ms(text):
    m = re.match(r"([0-9.]+)(us|ms|s|m)$", text)
    scale = {"us": 1e-3, "ms": 1.0, "s": 1e3, "m": 6e4}
    return float(m.group(1)) * scale[m.group(2)] if m else float("nan")


def cpu_seconds(pid):
    """utime + stime of a process so far (Linux), in seconds."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def wrk(port, script, duration, connections, threads, pid):
    cpu_before = cpu_seconds(pid)
    run = subprocess.run(
        ["wrk", f"-t{threads}", f"-c{connections}", f"-d{duration}s", "--latency", "-s", script,
         f"http://127.0.0.1:{port}/v1/evaluate"],
        capture_output=True, text=True, timeout=duration + 60,
    )
    cpu = cpu_seconds(pid) - cpu_before
    out = run.stdout
    served = re.search(r"^\s*(\d+) requests in", out, re.M)
    rps = re.search(r"Requests/sec:\s*([0-9.]+)", out)
    p50 = re.search(r"^\s*50(?:\.0+)?%\s+(\S+)", out, re.M)
    p99 = re.search(r"^\s*99(?:\.0+)?%\s+(\S+)", out, re.M)
    non2xx = re.search(r"Non-2xx or 3xx responses:\s*(\d+)", out)
    errors = re.search(r"Socket errors: connect (\d+), read (\d+), write (\d+), timeout (\d+)", out)
    return {
        "rps": float(rps.group(1)) if rps else float("nan"),
        "p50": parse_ms(p50.group(1)) if p50 else float("nan"),
        "p99": parse_ms(p99.group(1)) if p99 else float("nan"),
        # Process CPU per request: less sensitive than req/s to other jobs on the machine.
        "cpu_us": cpu / int(served.group(1)) * 1e6 if served else float("nan"),
        "bad": (int(non2xx.group(1)) if non2xx else 0)
        + (sum(int(x) for x in errors.groups()) if errors else 0),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--duration", type=int, default=5)
    ap.add_argument("--connections", type=int, default=32)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--port", type=int, default=18491, help="ours; the bare server takes port + 1")
    ap.add_argument("--no-build", action="store_true")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "one_pair.md"))
    args = ap.parse_args()

    if not args.no_build:
        subprocess.run(["cargo", "build", "--release", "--bin", "reflectance", "--example", "bare_axum"],
                       cwd=ROOT, check=True)
    ours_bin = os.path.join(ROOT, "target", "release", "reflectance")
    bare_bin = os.path.join(ROOT, "target", "release", "examples", "bare_axum")
    body = json.dumps(BODY).encode()
    log = open(os.path.join(tempfile.gettempdir(), "one_pair_server.log"), "w")
    ours = subprocess.Popen([ours_bin, "--addr", f"127.0.0.1:{args.port}"], stdout=log,
                            stderr=subprocess.STDOUT)
    bare = None
    try:
        wait_ready(args.port, ours, "reflectance")
        status, answer = post(args.port, body)
        if status != 200:
            raise RuntimeError(f"the example request answered {status}: {answer[:300]!r}")
        bare = subprocess.Popen([bare_bin, "--addr", f"127.0.0.1:{args.port + 1}",
                                 "--body-bytes", str(len(answer))],
                                stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        wait_ready(args.port + 1, bare, "bare_axum")
        status, bare_answer = post(args.port + 1, body)
        if status != 200 or len(bare_answer) != len(answer):
            raise RuntimeError(f"bare server: {status}, {len(bare_answer)} bytes against {len(answer)}")
        with tempfile.NamedTemporaryFile("w", suffix=".lua", delete=False) as f:
            f.write(WRK_LUA.format(body=body.decode()))
            script = f.name
        servers = {"reflectance": args.port, "bare axum": args.port + 1}
        pids = {"reflectance": ours.pid, "bare axum": bare.pid}
        results = {name: [] for name in servers}
        # A short warm-up of each (connection set-up, allocator, caches), not counted.
        for name, port in servers.items():
            wrk(port, script, 1, args.connections, args.threads, pids[name])
        for r in range(args.rounds):
            order = list(servers) if r % 2 == 0 else list(reversed(servers))
            for name in order:
                res = wrk(servers[name], script, args.duration, args.connections, args.threads,
                          pids[name])
                results[name].append(res)
                print(f"round {r + 1} {name}: {res['rps']:.0f} req/s, p50 {res['p50']:.2f} ms, "
                      f"p99 {res['p99']:.2f} ms, CPU {res['cpu_us']:.1f} µs/request, bad {res['bad']}",
                      flush=True)
        os.unlink(script)
    finally:
        for p in (ours, bare):
            if p is not None:
                p.terminate()
                p.wait(timeout=10)

    med = {n: statistics.median(x["rps"] for x in v) for n, v in results.items()}
    cpu = {n: statistics.median(x["cpu_us"] for x in v) for n, v in results.items()}
    ratios = [o["rps"] / b["rps"] for o, b in zip(results["reflectance"], results["bare axum"])]
    load = os.getloadavg()
    lines = [
        "# One-pair `POST /v1/evaluate` against a bare axum handler (issue 12)",
        "",
        f"`python3 bench/one_pair.py --rounds {args.rounds} --duration {args.duration}`, "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} cores shared "
        f"with other jobs (load average before the summary {load[0]:.1f}). wrk {args.threads} threads, "
        f"{args.connections} connections, {args.duration} s per round, interleaved (first server "
        "alternating). The README's example request (lambert, one pair, JSON answer, "
        f"{len(answer)} bytes); the bare server (`examples/bare_axum.rs`) parses the body into a "
        "`serde_json::Value` and answers a fixed JSON body of the same size.",
        "",
        "| round | reflectance req/s | p50 ms | p99 ms | CPU µs/req | bare axum req/s | p50 ms | p99 ms | CPU µs/req | ratio |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r, (o, b) in enumerate(zip(results["reflectance"], results["bare axum"])):
        lines.append(f"| {r + 1} | {o['rps']:.0f} | {o['p50']:.2f} | {o['p99']:.2f} | {o['cpu_us']:.1f} | "
                     f"{b['rps']:.0f} | {b['p50']:.2f} | {b['p99']:.2f} | {b['cpu_us']:.1f} | "
                     f"{o['rps'] / b['rps']:.2f} |")
    worst_p99 = max(x["p99"] for x in results["reflectance"])
    bad = sum(x["bad"] for v in results.values() for x in v)
    lines += [
        "",
        f"Median req/s: reflectance {med['reflectance']:.0f}, bare axum {med['bare axum']:.0f}; "
        f"**ratio {med['reflectance'] / med['bare axum']:.2f}** (median of the per-round ratios "
        f"{statistics.median(ratios):.2f}; target ≥ 0.75). Worst p99 of ours: {worst_p99:.2f} ms "
        f"(target < 10 ms). Non-2xx answers and socket errors: {bad}. Process CPU per request "
        f"(utime + stime over the round ÷ requests served; medians): reflectance {cpu['reflectance']:.1f} µs, "
        f"bare axum {cpu['bare axum']:.1f} µs, the bare one's share {cpu['bare axum'] / cpu['reflectance']:.2f}.",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    with open(args.out, "w") as f:
        f.write(text)


if __name__ == "__main__":
    sys.exit(main())
