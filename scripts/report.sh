#!/usr/bin/env bash
# Figures and a comparison table from recordings:  scripts/report.sh F.mcap... --out DIR
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
exec "$root/.venv/bin/ebus" report "$@"
