#!/usr/bin/env bash
# Speed figures of this machine (codec, plant step, hop latency, real-time factors).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
exec "$root/.venv/bin/ebus" bench "$@"
