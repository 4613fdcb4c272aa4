#!/usr/bin/env bash
# THE test command: formatting, lints, every Rust test, the release build, and the live
# release server checked by the Python client, the healthcheck and Schemathesis; the
# Dockerfile is linted with hadolint. Any failure fails the run.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
step() { printf '\n==> %s (%ss)\n' "$*" "$(($(date +%s) - start))"; }

# The Python tools (requirements-dev.txt: Schemathesis, hadolint, requests, NumPy) live in a
# virtual environment of their own under target/, made on first use, so that this command is
# all the set-up a fresh machine needs.
venv="${CARGO_TARGET_DIR:-target}/venv"
step "Python tools into $venv"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r requirements-dev.txt
export PATH="$(cd "$venv/bin" && pwd):$PATH"

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy (all targets, -D warnings)"
cargo clippy --workspace --all-targets --locked -- -D warnings

step "cargo test --workspace"
cargo test --workspace --locked

step "hadolint Dockerfile"
hadolint Dockerfile

# The same build the Dockerfile runs.
bin="${CARGO_TARGET_DIR:-target}/release/reflectance"

step "cargo build --release --locked"
cargo build --release --locked

step "openapi/openapi.json is current with the model registry"
"$bin" openapi --check

step "start the release server"
workdir=$(mktemp -d)
addr_file="$workdir/addr"
# Lower work limits keep Schemathesis' largest generated tables quick.
REFLECTANCE_MAX_EVALUATIONS=100000 REFLECTANCE_MAX_TABLE_WORK=100000000 REFLECTANCE_DEADLINE_MS=10000 \
    REFLECTANCE_LOG_FORMAT=json \
    "$bin" --addr 127.0.0.1:0 --addr-file "$addr_file" \
    >"$workdir/server.log" 2>&1 &
server_pid=$!
cleanup() {
    if kill -0 "$server_pid" 2>/dev/null; then
        kill -TERM "$server_pid" 2>/dev/null || true
        wait "$server_pid" 2>/dev/null || true
    fi
}
trap cleanup EXIT
for _ in $(seq 1 100); do
    [ -s "$addr_file" ] && break
    sleep 0.1
done
[ -s "$addr_file" ] || { cat "$workdir/server.log"; echo "server did not start"; exit 1; }
addr=$(cat "$addr_file")
url="http://$addr"
echo "server at $url (pid $server_pid)"

step "smoke: reflectance healthcheck (the container's HEALTHCHECK)"
"$bin" healthcheck --addr "$addr"

step "examples/client.py"
python3 examples/client.py --url "$url"

step "examples/lut_client.py"
python3 examples/lut_client.py --url "$url"

step "the Python client's tests and the Node.js example"
scripts/client_tests.sh "$url"

step "schemathesis (all checks, fixed seed)"
schemathesis --config-file schemathesis.toml run "$url/openapi.json" \
    --url "$url" --checks all --seed 20261214 --max-examples 40 --workers 1 --request-timeout 20

step "stop the server (SIGTERM, expect a clean drain)"
kill -TERM "$server_pid"
status=0
wait "$server_pid" || status=$?
trap - EXIT
if [ "$status" -ne 0 ]; then
    tail -20 "$workdir/server.log"
    echo "server exited with $status"
    exit 1
fi
grep -q '"drained; exiting"' "$workdir/server.log" || { echo "no drain line in the log"; exit 1; }
rm -rf "$workdir"

step "all checks passed"
