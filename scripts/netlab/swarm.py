"""A mission flown across laboratory hosts (``scripts.netlab.netns``) as a person would on
real machines: the certificates made once (``python -m scripts.secure``), one launcher per host
(``run_swarm.sh --only ROLES --pki DIR``), the hosts' run directories gathered
(``python -m scripts.gather_runs``); optionally every link to the router delayed
(``scripts.netlab.relay``). For tests/integration/test_hosts.py and scripts/bench_hosts.py."""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from scripts.netlab.netns import Host

PORT = 7447  # the router's (the relay's, with a delay)
# what each host runs, the command a person types there: ``run_swarm.sh --only ROLES``
ONLY = ("router,world", "coordinator,recorder", "agents")


def fly(repo_root: Path, machines: list[Host], tmp_path: Path, mission_flags: list[str],
        during: Callable[[Path], None] | None = None, delay_ms: float | None = None,
        timeout_s: float = 300.0) -> dict[str, Any]:
    """The mission of ``mission_flags`` (the same on every host) across ``machines``, one
    launcher per host, each into a run directory ``tmp_path/host<i>``, gathered into
    ``tmp_path/run``;
    ``during`` runs on a thread meanwhile, given the coordinator's run directory. With
    ``delay_ms`` the other hosts reach the router through a relay that delays each way by
    that much (``scripts.netlab.relay``). Its report, with ``launchers_wall_s``."""
    py = [sys.executable, "-P", "-m"]
    pki = tmp_path / "pki"
    subprocess.run([*py, "scripts.secure", "--router", f"{machines[0].address}:{PORT}",
                    "--out", str(pki), *mission_flags], cwd=repo_root, check=True,
                   capture_output=True, timeout=60)
    with contextlib.ExitStack() as stack:
        if delay_ms is not None:
            stack.enter_context(delayed(repo_root, machines[0], pki, delay_ms))
        return _fly(repo_root, machines, tmp_path, mission_flags, pki, during,
                    timeout_s)


@contextlib.contextmanager
def delayed(repo_root: Path, router_host: Host, pki: Path, delay_ms: float) -> Iterator[None]:
    """The router moved to ``PORT + 1`` (the world, on its host, goes there directly) and a
    relay on ``PORT`` that holds every segment ``delay_ms`` each way."""
    direct = f"tls/{router_host.address}:{PORT + 1}"
    for name, section in (("router", "listen"), ("world", "connect")):
        path = pki / f"{name}.json5"
        config = json.loads(path.read_text())
        config[section]["endpoints"] = [direct]
        path.write_text(json.dumps(config, indent=1))
    relay = subprocess.Popen(router_host.command([
        sys.executable, "-P", "-m", "scripts.netlab.relay", "--listen",
        f"{router_host.address}:{PORT}", "--to", f"{router_host.address}:{PORT + 1}",
        "--delay-ms", str(delay_ms)]), cwd=repo_root, stdout=subprocess.PIPE, text=True)
    try:
        if relay.stdout is None or not relay.stdout.readline().startswith("relay:"):
            raise RuntimeError("the relay did not start")
        yield
    finally:
        relay.terminate()
        relay.wait(10)


def _fly(repo_root: Path, machines: list[Host], tmp_path: Path, mission_flags: list[str],
         pki: Path, during: Callable[[Path], None] | None, timeout_s: float) -> dict[str, Any]:
    py = [sys.executable, "-P", "-m"]
    parts = [tmp_path / f"host{i}" for i in range(len(ONLY))]
    procs = [subprocess.Popen(machine.command([
        *py, "scripts.launch", "--only", only, "--pki", str(pki), "--run-dir", str(part),
        *mission_flags, "--no-dashboard", "--no-figures"]), cwd=repo_root,
        stdout=(tmp_path / f"launcher{i}.out").open("w"), stderr=subprocess.STDOUT)
        for i, (machine, only, part) in enumerate(zip(machines, ONLY, parts, strict=True))]
    meanwhile = (threading.Thread(target=during, args=(parts[1],), daemon=True)
                 if during else None)
    t0 = time.monotonic()
    try:
        if meanwhile is not None:
            meanwhile.start()
        deadline = time.monotonic() + timeout_s
        codes = [proc.wait(max(0.0, deadline - time.monotonic())) for proc in procs]
        wall_s = time.monotonic() - t0
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        if meanwhile is not None:
            meanwhile.join()
    if codes != [0] * len(procs):
        raise RuntimeError(f"a host's launcher failed: {codes}; see {tmp_path}/launcher*.out")
    gathered = subprocess.run([*py, "scripts.gather_runs", str(tmp_path / "run"),
                               *map(str, parts), "--no-figures"], cwd=repo_root,
                              capture_output=True, text=True, timeout=120)
    if gathered.returncode != 0:
        raise RuntimeError(f"gather_runs failed: {gathered.stderr}")
    report: dict[str, Any] = json.loads((tmp_path / "run" / "report.json").read_text())
    report["launchers_wall_s"] = round(wall_s, 2)  # from the launchers' start to their end
    return report
