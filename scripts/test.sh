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

# Chromium for the browser test of the R13 report (tests/studies/test_r13_report.py, through
# playwright: its own browser download is not reachable from here), from Debian's registry when
# it is missing and apt-get can install it (CI runs as root on a fresh machine). Otherwise that
# test is skipped and says why. apt's output goes to a log, its tail shown on failure.
if ! command -v chromium >/dev/null; then
  if command -v apt-get >/dev/null && [[ $(id -u) -eq 0 ]]; then
    alog="$root/.venv/.ebus-chromium.log"
    echo "test: installing chromium (apt-get, log: $alog)" >&2
    if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; } >"$alog" 2>&1; then
      tail -5 "$alog" >&2
      echo "test: apt-get install chromium failed; the browser test of the R13 report will be skipped" >&2
    fi
  else
    echo "test: chromium not found and apt-get not usable (not root?); the browser test of the R13 report will be skipped" >&2
  fi
fi

# The compiled kernels (the plant's cycle, ebus_plant.compiled; the steps of the BCU, the MCU and
# the VCU; the CAN layer, ebus_msgs_py.can_kernel): compiled once here (the BCU's about a minute
# in a fresh checkout, the others seconds; then loaded from numba's cache) rather than by each
# worker.
.venv/bin/python -c "
from ebus_bcu import bcu
from ebus_mcu import mcu
from ebus_plant import compiled
from ebus_vcu import vcu
from ebus_msgs_py import can_kernel
if compiled.available():  # one interpreter for all (each start imports numba: about a second)
    print(f'test: the compiled plant cycle ready in {compiled.warm():.1f} s')
    print(f'test: the compiled BCU step ready in {bcu.warm():.1f} s')
    print(f'test: the compiled MCU step ready in {mcu.warm():.1f} s')
    print(f'test: the compiled VCU step ready in {vcu.warm():.1f} s')
    print(f'test: the compiled CAN layer ready in {can_kernel.warm():.1f} s')
"
.venv/bin/ruff check .
.venv/bin/ruff format --check .
# The suite on every core (pytest-xdist: one test file per worker at a time, so module fixtures
# are computed once; the longest files first, tests/conftest.py LONGEST_FIRST), then the few
# tests whose subject is wall-clock timing, alone (marker "serial": another worker's load would
# be part of what they measure). EBUS_TEST_JOBS sets the number of workers (default: cores).
jobs=${EBUS_TEST_JOBS:-$(nproc)}
status=0
.venv/bin/python -m pytest -n "$jobs" --dist loadfile --no-loadscope-reorder -m "not slow and not serial" "$@" || status=$?
serial=0
.venv/bin/python -m pytest -m "serial and not slow" "$@" || serial=$?
[[ $serial -eq 5 ]] && serial=0 # 5: no serial test among the ones selected
[[ $status -eq 5 ]] && status=0
if [[ $status -ne 0 || $serial -ne 0 ]]; then
  echo "test: failed (parallel part exit $status, serial part exit $serial)" >&2
  exit 1
fi
