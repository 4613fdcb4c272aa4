#!/usr/bin/env bash
# The Python client's tests (pytest, against the live server at URL, plus stub-server tests),
# its type check (mypy --strict), and the Node.js example, against a running server:
#
#   scripts/client_tests.sh http://127.0.0.1:8080
#
# Creates the virtual environment target/venv on first use and installs the client package
# (from ./clients/python, rebuilt every run so that the installed copy is what gets tested)
# and the pinned test tools of clients/python/requirements-test.txt into it.
set -euo pipefail
cd "$(dirname "$0")/.."
url="${1:?usage: scripts/client_tests.sh URL}"
venv="${CARGO_TARGET_DIR:-target}/venv"
step() { printf '\n==> %s\n' "$*"; }

if [ ! -x "$venv/bin/python" ]; then
    step "create $venv"
    python3 -m venv "$venv"
fi
step "pip install ./clients/python and the test tools into $venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
    -r clients/python/requirements-test.txt ./clients/python
# pip builds the local package in its tree; keep the worktree clean.
rm -rf clients/python/build clients/python/src/*.egg-info

step "mypy --strict (the reflectance_client package)"
"$venv/bin/python" -m mypy --strict --cache-dir target/mypy-cache clients/python/src/reflectance_client

step "pytest clients/python/tests against $url"
# The /v1/fit tests are clients/python/tests/test_fit_live.py.
REFLECTANCE_URL="$url" "$venv/bin/python" -m pytest -q -p no:cacheprovider clients/python/tests

step "examples/node_client.mjs against $url"
node examples/node_client.mjs --url "$url"
