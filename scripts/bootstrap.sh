#!/usr/bin/env bash
# Sourced by the entry scripts: make sure .venv exists and holds the project (with EXTRAS), then
# put it first on PATH. Reinstalls only when pyproject.toml changed since the last install. The
# editable install makes every package of the project (scripts/ too) importable from anywhere.
# It says what it installs, step by step, on standard error, with pip's own output (its progress
# bars on a terminal); standard output stays the entry script's. SAR_VENV: another folder than
# .venv; PYTHON: the interpreter that makes it (python3, 3.11 or newer).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${SAR_VENV:-$ROOT/.venv}"
EXTRAS="${EXTRAS:-}"
PYTHON="${PYTHON:-python3}"

bootstrap_say() { echo "bootstrap: $*" >&2; }

# The names of the packages pyproject.toml lists in array $1 (dependencies, or an extra's).
bootstrap_requirements() {
    awk -v key="$1" '
        $0 ~ "^" key " = \\[" { inside = 1; next }
        inside && /^\]/ { exit }
        inside && match($0, /"[A-Za-z0-9_.-]+/) {
            printf "%s%s", sep, substr($0, RSTART + 1, RLENGTH - 1); sep = ", "
        }' "$ROOT/pyproject.toml"
}

# pip, its output on standard error (progress bars only on a terminal), a verbose log kept.
bootstrap_pip() {
    local bar=off
    [ -t 2 ] && bar=on
    "$VENV/bin/python" -m pip "$@" --progress-bar "$bar" --log "$VENV/install.log" >&2
}

hash="$(sha1sum "$ROOT/pyproject.toml" | cut -c1-12)"
stamp="$VENV/.installed-$hash${EXTRAS:+-$EXTRAS}"
# an install with extras also satisfies a plain one
if [ ! -f "$stamp" ] && ! { [ -z "$EXTRAS" ] && compgen -G "$VENV/.installed-$hash*" >/dev/null; }; then
    started=$SECONDS
    steps=2 step=0
    [ -x "$VENV/bin/python" ] || steps=3
    if [ ! -x "$VENV/bin/python" ]; then
        if ! "$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
            bootstrap_say "$PYTHON is not Python 3.11 or newer" \
                "($("$PYTHON" --version 2>&1 || echo 'not found')); set PYTHON to one," \
                "e.g. PYTHON=python3.11 $0"
            exit 1
        fi
        bootstrap_say "first run: setting up $VENV (once: a minute or two, with downloads)"
        step=$((step + 1))
        bootstrap_say "[$step/$steps] creating the virtual environment" \
            "($("$PYTHON" --version 2>&1))"
        "$PYTHON" -m venv "$VENV"
    else
        bootstrap_say "pyproject.toml changed since the last install: installing into $VENV again"
    fi
    step=$((step + 1))
    bootstrap_say "[$step/$steps] upgrading pip"
    rm -f "$VENV/install.log"
    bootstrap_failed() {
        bootstrap_say "installation failed: pip's output is above, its verbose log in" \
            "$VENV/install.log"
        exit 1
    }
    bootstrap_pip install --upgrade pip || bootstrap_failed
    step=$((step + 1))
    what="the project (editable) and its dependencies: $(bootstrap_requirements dependencies)"
    for extra in ${EXTRAS//,/ }; do
        what="$what; [$extra]: $(bootstrap_requirements "$extra")"
    done
    bootstrap_say "[$step/$steps] installing $what"
    bootstrap_pip install -e "$ROOT${EXTRAS:+[$EXTRAS]}" || bootstrap_failed
    touch "$stamp"
    bootstrap_say "done in $((SECONDS - started)) s (pip's log: $VENV/install.log)"
fi
export PATH="$VENV/bin:$PATH"
