#!/usr/bin/env bash
# End-to-end benchmark (issue 4): installs what it needs if missing (wrk from Debian, NumPy
# from PyPI), builds the release server, then runs bench/e2e.py (arguments are passed on).
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v wrk >/dev/null; then
  (apt-get install -y wrk || (apt-get update && apt-get install -y wrk)) >/dev/null
fi
if ! python3 -c 'import numpy' 2>/dev/null; then
  python3 -m pip install --quiet numpy
fi
cargo build --release -p reflectance
exec python3 bench/e2e.py --no-build "$@"
