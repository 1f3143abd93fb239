#!/usr/bin/env bash
# The main job. With no arguments: the default demo (the 50 km/h wet emergency stop with every
# strategy: MCAP recordings, metrics and a report in a fresh folder under runs/). With arguments:
# the `ebus` CLI itself, e.g. `scripts/run.sh run dry_asphalt_50_laden --strategy proposed`.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
if [[ $# -eq 0 ]]; then
  exec "$root/.venv/bin/ebus" demo
fi
exec "$root/.venv/bin/ebus" "$@"
