#!/usr/bin/env bash
# Replay a run's recording onto the bus: `scripts/replay.sh RUN_DIR [--speed F]`; --help for more.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
exec python "$ROOT/scripts/replay.py" "$@"
