"""``filtered_output``: lines written to a file descriptor (as Zenoh's Rust log writes them, to
fd 1) are kept or dropped by the predicate, in order, and the descriptor is whole again after
the block. In a process of its own, since the block rewires the process's descriptors."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest


@pytest.mark.parametrize("fd", [1, 2])
def test_lines_written_to_the_descriptor_are_kept_or_dropped_and_it_comes_back(fd: int) -> None:
    stream = "sys.stdout" if fd == 1 else "sys.stderr"
    script = textwrap.dedent(f"""
        import os, sys
        from common.output_filter import filtered_output
        with filtered_output({fd}, lambda line: b"grant" not in line):
            os.write({fd}, b"refusal 1\\nA grant\\n")
            print("from python", file={stream})
            os.write({fd}, b"grant again\\nrefusal 2 with no newline")
        os.write({fd}, b"\\nafter: a grant too\\n")
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=60)
    assert done.returncode == 0, done.stderr
    out = done.stdout if fd == 1 else done.stderr
    assert out.decode().splitlines() == [
        "refusal 1", "from python", "refusal 2 with no newline", "after: a grant too"]


def test_zenohs_own_log_goes_through_the_filter() -> None:
    """Zenoh's Rust log (to standard output, not standard error) is filtered too."""
    script = textwrap.dedent("""
        import zenoh
        from common.output_filter import filtered_output
        with filtered_output(1, lambda line: b"zenoh::api::session" not in line):
            zenoh.init_log_from_env_or("zenoh::api::session=info,zenoh::net::runtime=info")
            with zenoh.open(zenoh.Config()):
                pass
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=60,
                          env={k: v for k, v in os.environ.items() if k != "RUST_LOG"})
    assert done.returncode == 0, done.stderr
    assert b"zenoh::net::runtime" in done.stdout  # Zenoh logged, and to fd 1
    assert b"zenoh::api::session" not in done.stdout + done.stderr
