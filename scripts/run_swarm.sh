#!/usr/bin/env bash
# Run a mission: every process of it on this machine. `scripts/run_swarm.sh --help` for options.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
# -P: the project's packages come from .venv, never from a folder of the caller's directory
exec python -P -m scripts.launch "$@"
