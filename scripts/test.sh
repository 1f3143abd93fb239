#!/usr/bin/env bash
# Lint and run the test suite (sets itself up from nothing). Extra arguments go to pytest.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
cd "$root"

# Foxglove's own MCAP decoder (../shared/tools/foxglove-decode, npm packages) for the test that
# checks Foxglove shows our recordings; installed once into .venv/. Without node it is skipped.
fox_src="$root/../shared/tools/foxglove-decode"
fox_dst="$root/.venv/foxglove-decode"
if [[ -z "${EBUS_FOXGLOVE_DECODE:-}" && -d "$fox_src" ]] && command -v npm >/dev/null; then
  if [[ ! -d "$fox_dst/node_modules" ]]; then
    rm -rf "$fox_dst" && mkdir -p "$fox_dst" && cp -r "$fox_src"/. "$fox_dst"/ && chmod -R u+w "$fox_dst"
    (cd "$fox_dst" && npm install --no-audit --no-fund --loglevel=error >/dev/null 2>&1) \
      || { echo "test: npm install of foxglove-decode failed; its test will be skipped" >&2; rm -rf "$fox_dst/node_modules"; }
  fi
  [[ -d "$fox_dst/node_modules" ]] && export EBUS_FOXGLOVE_DECODE="$fox_dst"
fi

.venv/bin/ruff check .
.venv/bin/ruff format --check .
exec .venv/bin/python -m pytest "$@"
