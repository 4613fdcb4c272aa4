#!/usr/bin/env python3
"""Issue 10's connection flood, too slow for the test command: N connections
(default 19,900: this client needs a descriptor per connection too, under the same 20,000 limit) that never finish their request heads, then /healthz and a one-pair /v1/evaluate on new
connections, timed. Starts the release binary with its defaults (`--max-connections 4096`),
or uses --url.

    python3 bench/slow_connections.py [--bin target/release/reflectance] [--connections 20000]
"""
import argparse, json, os, resource, socket, subprocess, tempfile, time, urllib.request

p = argparse.ArgumentParser()
p.add_argument("--bin", default="target/release/reflectance")
p.add_argument("--connections", type=int, default=19900)
a = p.parse_args()

soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))
addr_file = os.path.join(tempfile.mkdtemp(), "addr")
server = subprocess.Popen([a.bin, "--addr", "127.0.0.1:0", "--addr-file", addr_file],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
try:
    for _ in range(200):
        if os.path.exists(addr_file) and open(addr_file).read().strip():
            break
        time.sleep(0.05)
    host, port = open(addr_file).read().strip().rsplit(":", 1)
    url = f"http://{host}:{port}"
    slow = []
    t0 = time.time()
    for i in range(a.connections):
        try:
            s = socket.create_connection((host, int(port)), timeout=5)
            s.sendall(b"GET /healthz HTTP/1.1\r\nX-Slow: ")
            slow.append(s)
        except OSError as e:
            print(f"connection {i}: {e}")
            break
    print(f"{len(slow)} slow connections opened in {time.time() - t0:.1f} s")
    time.sleep(1)

    def timed(req):
        t = time.time()
        with urllib.request.urlopen(req, timeout=10) as r:
            r.read()
            return r.status, (time.time() - t) * 1e3

    for k in range(3):
        st, ms = timed(url + "/healthz")
        body = json.dumps({"model": "lambert", "directions": {"pairs": {"wi": [[0, 0, 1]], "wo": [[0, 0, 1]]}}}).encode()
        req = urllib.request.Request(url + "/v1/evaluate", data=body, headers={"Content-Type": "application/json"})
        st2, ms2 = timed(req)
        print(f"round {k}: /healthz {st} in {ms:.1f} ms; /v1/evaluate {st2} in {ms2:.1f} ms")
    with urllib.request.urlopen(url + "/metrics", timeout=10) as r:
        for line in r.read().decode().splitlines():
            if line.startswith("reflectance_connections"):
                print(line)
finally:
    server.terminate()
    server.wait(timeout=60)
