"""scripts/bootstrap.sh, the first run of every entry script: it says what it installs, step by
step, passes pip's output on, and is silent once installed. Run for real in bash, with a stub
interpreter standing in for Python and pip (no index, no minute of downloads)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

STUB = """#!/usr/bin/env bash
echo "$*" >> "$STUB_CALLS"
case "$1" in
  --version) echo "Python 3.11.99" ;;
  -c) exit 0 ;;
  -m)
    case "$2" in
      venv) mkdir -p "$3/bin" && cp "$0" "$3/bin/python" ;;
      pip) echo "Collecting stub-package (from $4)"; echo "Successfully installed stub-package"
           exit "${STUB_PIP_EXIT:-0}" ;;
    esac ;;
esac
"""


@pytest.fixture
def stub(tmp_path: Path) -> dict[str, str]:
    python = tmp_path / "python3-stub"
    python.write_text(STUB)
    python.chmod(0o755)
    return {**os.environ, "PYTHON": str(python), "SAR_VENV": str(tmp_path / "venv"),
            "STUB_CALLS": str(tmp_path / "calls")}


def bootstrap(repo_root: Path, env: dict[str, str], **extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-c", f"source {repo_root}/scripts/bootstrap.sh; echo ok"],
                          env={**env, **extra}, capture_output=True, text=True, timeout=60)


def test_the_first_run_says_what_it_installs_and_shows_pip_at_work(repo_root, stub) -> None:
    proc = bootstrap(repo_root, stub, EXTRAS="test")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "ok\n"  # standard output stays the entry script's
    err = proc.stderr
    steps = [line for line in err.splitlines() if line.startswith("bootstrap: [")]
    assert [s[:16] for s in steps] == ["bootstrap: [1/3]", "bootstrap: [2/3]",
                                       "bootstrap: [3/3]"]
    assert "creating the virtual environment (Python 3.11.99)" in steps[0]
    assert "upgrading pip" in steps[1]
    for package in ("eclipse-zenoh", "pybullet", "numpy", "[test]: pytest", "hypothesis"):
        assert package in steps[2], package
    assert err.count("Collecting stub-package") == 2  # pip's own lines, both calls
    assert "bootstrap: done in " in err.splitlines()[-1]
    calls = Path(stub["STUB_CALLS"]).read_text().splitlines()
    pips = [c for c in calls if c.startswith("-m pip install")]
    assert pips[0].startswith("-m pip install --upgrade pip --progress-bar off --log ")
    assert pips[1].startswith(f"-m pip install -e {repo_root}[test] --progress-bar off")

    again = bootstrap(repo_root, stub, EXTRAS="test")  # installed: silent, pip not called
    plain = bootstrap(repo_root, stub)  # an install with extras satisfies a plain one
    assert (again.returncode, again.stderr, plain.returncode, plain.stderr) == (0, "", 0, "")
    assert Path(stub["STUB_CALLS"]).read_text().splitlines() == calls


def test_a_failed_install_says_so_and_stops(repo_root, stub) -> None:
    proc = bootstrap(repo_root, stub, STUB_PIP_EXIT="1")
    assert proc.returncode == 1 and proc.stdout == ""
    assert "Collecting stub-package" in proc.stderr  # what pip said is there to read
    assert "bootstrap: installation failed: pip's output is above" in proc.stderr
    again = bootstrap(repo_root, stub)  # nothing was marked installed: it tries again
    assert "[1/2] upgrading pip" in again.stderr


def test_a_python_too_old_is_refused_naming_it(repo_root, stub, tmp_path) -> None:
    old = tmp_path / "python-old"
    old.write_text("#!/usr/bin/env bash\n"
                   'case "$1" in --version) echo "Python 3.8.10";; *) exit 1;; esac\n')
    old.chmod(0o755)
    proc = bootstrap(repo_root, stub, PYTHON=str(old))
    assert proc.returncode == 1
    assert "is not Python 3.11 or newer (Python 3.8.10)" in proc.stderr
    assert not (tmp_path / "venv").exists()
