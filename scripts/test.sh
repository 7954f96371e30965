#!/usr/bin/env bash
# Lint (ruff), type-check (mypy, strict on common/) and run the test suite in the project's own
# virtual environment (created and filled if missing).
# Extra arguments go to pytest, e.g. `scripts/test.sh -k codec -x`.
set -euo pipefail
EXTRAS=test source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
cd "$ROOT"
ruff check .
mypy --strict common
mypy world agents coordinator scripts/analysis scripts/view3d scripts/secure
# two workers: the missions one at a time on one, every other module on either (tests/conftest.py)
exec python -m pytest -n 2 --dist loadgroup --no-loadscope-reorder --durations=25 "$@"
