#!/usr/bin/env python3
"""Peak memory of the server for large /v1/evaluate answers, whole against streamed.

Starts target/release/reflectance once per setting and round (built whole: --stream-bytes at
its maximum, which is the behaviour before streaming; streamed: the default threshold),
asks one large table, and reads the server's peak resident set (VmHWM in /proc/PID/status)
after the answer. Three clients: one that reads at once, one that never reads (for 3 s,
then hangs up), and a table over the default memory budget (8,000,000 pairs, with
--max-evaluations raised). Settings are interleaved within each round; the median of the
rounds is reported. Linux only (reads /proc).

    python3 bench/stream_memory.py [--rounds 3] [--out bench/results/stream_memory.md]
"""

import argparse
import json
import os
import socket
import statistics
import subprocess
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BINARY = os.path.join(ROOT, "target", "release", "reflectance")
NO_STREAM = str(2**64 - 1)


def grid(n_ti):
    """n_ti · 2 · 25 · 40 pairs of cook_torrance's default grid."""
    return {"model": "cook_torrance", "directions": {"grid": {
        "theta_i": {"start": 0.0, "stop": 1.5, "count": n_ti},
        "phi_i": {"values": [0.0, 1.0]},
        "theta_o": {"start": 0.0, "stop": 1.6, "count": 25},
        "phi_o": {"start": 0.0, "stop": 6.2, "count": 40}}}}


def start(flags):
    addr_file = tempfile.mktemp(suffix=".addr")
    proc = subprocess.Popen(
        [BINARY, "--addr", "127.0.0.1:0", "--addr-file", addr_file] + flags,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        env=dict(os.environ, RUST_LOG="warn"))
    for _ in range(500):
        if os.path.exists(addr_file):
            host, port = open(addr_file).read().strip().rsplit(":", 1)
            os.unlink(addr_file)
            return proc, (host, int(port))
        time.sleep(0.02)
    proc.kill()
    raise SystemExit("the server did not start")


def hwm_mb(proc):
    for line in open(f"/proc/{proc.pid}/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    raise SystemExit("no VmHWM")


def send(addr, body, fmt):
    data = json.dumps(body).encode()
    s = socket.create_connection(addr)
    s.sendall(f"POST /v1/evaluate?format={fmt} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n"
              f"Content-Type: application/json\r\nContent-Length: {len(data)}\r\n\r\n".encode()
              + data)
    return s


def read_all(s):
    """(status, streamed, bytes received, seconds)."""
    t0 = time.perf_counter()
    got, head = 0, b""
    while True:
        chunk = s.recv(1 << 20)
        if not chunk:
            break
        if len(head) < 4096:
            head += chunk[:4096]
        got += len(chunk)
    s.close()
    text = head.decode("latin-1").lower()
    return int(text.split()[1]), "x-streamed: true" in text, got, time.perf_counter() - t0


def one(flags, case):
    proc, addr = start(flags)
    try:
        base = hwm_mb(proc)
        if case == "reads":
            status, streamed, got, secs = read_all(send(addr, grid(1000), "json"))
        elif case == "never reads":
            s = send(addr, grid(1000), "json")
            time.sleep(3)
            status, streamed, got, secs = None, None, None, None
            s.close()
            time.sleep(0.5)
        else:
            status, streamed, got, secs = read_all(send(addr, grid(4000), "json"))
        return base, hwm_mb(proc), status, streamed, got, secs
    finally:
        proc.terminate()
        proc.wait(10)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out")
    args = ap.parse_args()
    settings = {"whole (before)": ["--stream-bytes", NO_STREAM], "streamed": []}
    cases = [("reads", "2,000,000 pairs, JSON, client reads"),
             ("never reads", "2,000,000 pairs, JSON, client never reads (3 s)"),
             ("big", "8,000,000 pairs, JSON (--max-evaluations 8000000)")]
    results = {}
    for r in range(args.rounds):
        for case, _ in cases:
            for name, flags in settings.items():
                extra = ["--max-evaluations", "8000000"] if case == "big" else []
                res = one(flags + extra, case)
                results.setdefault((case, name), []).append(res)
                print(r, case, name, res, flush=True)
    lines = ["| answer | server | peak RSS (VmHWM), MB | at start, MB | status | bytes | seconds |",
             "|---|---|---|---|---|---|---|"]
    for case, title in cases:
        for name in settings:
            rs = results[(case, name)]
            med = lambda i: statistics.median(x[i] for x in rs)
            status = rs[0][2]
            status = "-" if status is None else f"{status}" + (" streamed" if rs[0][3] else "")
            got = "-" if rs[0][4] is None else f"{rs[0][4]:,}"
            secs = "-" if rs[0][5] is None else f"{med(5):.2f}"
            lines.append(f"| {title} | {name} | {med(1):.0f} | {med(0):.0f} | {status} | {got} | {secs} |")
    table = "\n".join(lines)
    print(table)
    if args.out:
        with open(args.out, "w") as f:
            f.write("# Peak server memory: whole against streamed /v1/evaluate answers\n\n"
                    f"`python3 bench/stream_memory.py --rounds {args.rounds}`, release build, "
                    "median of the rounds, settings interleaved. \"whole (before)\" is "
                    "`--stream-bytes 18446744073709551615` (every answer built whole, as before "
                    "streaming); \"streamed\" the default 32 MiB threshold. Bytes are what the "
                    "client received: the head, the body and, streamed, the chunk framing (for "
                    "the 422, the problem).\n\n" + table + "\n")


if __name__ == "__main__":
    main()
