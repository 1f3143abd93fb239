#!/usr/bin/env bash
# The long checks (pytest -m slow): full-plant adhesion utilisation per strategy and surface,
# --processes equivalence on longer runs, the R13 set. Not part of scripts/test.sh (CI budget).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
cd "$root"
exec .venv/bin/python -m pytest -m slow "$@"
