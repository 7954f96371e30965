#!/usr/bin/env bash
# Replay a run's recording onto the bus: `scripts/replay.sh RUN_DIR [--speed F]`; --help for more.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
# -P: the project's packages come from .venv, never from a folder of the caller's directory
exec python -P -m scripts.replay "$@"
