#!/usr/bin/env bash
# Lint and run the test suite (sets itself up from nothing). Extra arguments go to pytest.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
cd "$root"

# Foxglove's own npm libraries (tests/foxglove: the MCAP decode check and the live-server client)
# for the tests that show Foxglove reads our recordings and our live server; installed from its
# lockfile when it changed. Without node and npm those tests are skipped and say why.
fox="$root/tests/foxglove"
if command -v npm >/dev/null && command -v node >/dev/null; then
  if [[ ! -f "$fox/node_modules/.package-lock.json" || "$fox/package-lock.json" -nt "$fox/node_modules/.package-lock.json" ]]; then
    (cd "$fox" && npm ci --no-audit --no-fund --loglevel=error >/dev/null) \
      || { echo "test: npm ci in tests/foxglove failed; the Foxglove tests will be skipped" >&2; rm -rf "$fox/node_modules"; }
  fi
else
  echo "test: node/npm not found; the Foxglove tests (tests/foxglove) will be skipped" >&2
fi

.venv/bin/ruff check .
.venv/bin/ruff format --check .
exec .venv/bin/python -m pytest "$@"
