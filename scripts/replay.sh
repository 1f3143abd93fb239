#!/usr/bin/env bash
# Replay a recording onto its topics:  scripts/replay.sh F.mcap [--rate R] [--loop] [--clock] ...
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
exec "$root/.venv/bin/ebus" replay "$@"
