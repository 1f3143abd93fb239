#!/usr/bin/env bash
# Record a live graph to MCAP until Ctrl-C:  scripts/record.sh --out F.mcap [--topics ...]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
exec "$root/.venv/bin/ebus" record "$@"
