#!/usr/bin/env bash
# Start the node graph as separate processes, one per ECU (like a HIL bench):
#   scripts/start_graph.sh SCENARIO [--strategy S] [--mode realtime|lockstep]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
exec "$root/.venv/bin/ebus" launch "$@"
