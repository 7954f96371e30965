#!/usr/bin/env bash
# Run a mission: every process of it on this machine. `scripts/run_swarm.sh --help` for options.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
exec python "$ROOT/scripts/launch.py" "$@"
