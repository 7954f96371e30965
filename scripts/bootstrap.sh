#!/usr/bin/env bash
# Sourced by the entry scripts: make sure .venv exists and holds the project (with EXTRAS), then
# put it first on PATH. Reinstalls only when pyproject.toml changed since the last install. The
# editable install makes every package of the project (scripts/ too) importable from anywhere.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
EXTRAS="${EXTRAS:-}"
PYTHON="${PYTHON:-python3}"
if [ ! -x "$VENV/bin/python" ]; then
    echo "bootstrap: creating $VENV" >&2
    "$PYTHON" -m venv "$VENV"
fi
hash="$(sha1sum "$ROOT/pyproject.toml" | cut -c1-12)"
stamp="$VENV/.installed-$hash${EXTRAS:+-$EXTRAS}"
# an install with extras also satisfies a plain one
if [ ! -f "$stamp" ] && ! { [ -z "$EXTRAS" ] && compgen -G "$VENV/.installed-$hash*" >/dev/null; }; then
    echo "bootstrap: installing the project${EXTRAS:+ with [$EXTRAS]} into $VENV" >&2
    log="$VENV/install.log"
    if ! { "$VENV/bin/python" -m pip install --upgrade pip &&
           "$VENV/bin/python" -m pip install -e "$ROOT${EXTRAS:+[$EXTRAS]}"; } >"$log" 2>&1; then
        tail -n 30 "$log" >&2
        echo "bootstrap: installation failed; the whole log is in $log" >&2
        exit 1
    fi
    touch "$stamp"
fi
export PATH="$VENV/bin:$PATH"
