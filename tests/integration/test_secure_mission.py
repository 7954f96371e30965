"""The secure layout end to end (``scripts/run_swarm.sh --secure``): a router over mutual TLS
with the mission's access control list, every process its client with a certificate of its
own. Rogue clients (``tests.integration.rogue``, a process of their own) try to join it, and
with agent d1's valid certificate try every forgery: none is delivered to any process, the
mission completes, the router logs the refusals. (A
certificate of the mission's authority for no identity of it: ``tests/unit/scripts/
test_secure.py``.)"""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from common.keys import Keys
from coordinator.recording import read_recording
from tests.integration.missions import cells_scanned, finish, launch, sent_per_key, wait_for
from tests.integration.rogue import forgeries

pytestmark = pytest.mark.slow

TINY = ("--drones", "2", "--set", "forest.width_m=9", "--set", "forest.height_m=9",
        "--set", "forest.trees=15")
# long enough (49 cells) for the rogues' attempts (about 15 s of wall time) to fall within it
SECURED = ("--drones", "2", "--set", "forest.width_m=21", "--set", "forest.height_m=21",
           "--set", "forest.trees=90")


def test_rogues_reach_nobody_and_the_secured_mission_completes(repo_root, tmp_path, mission
                                                               ) -> None:
    run_dir = tmp_path / "run"
    proc = launch(repo_root, "--secure", "--no-dashboard", "--no-figures", *SECURED,
                  "--mission", mission, "--run-dir", str(run_dir))
    keys = Keys(mission)
    try:
        wait_for(lambda: cells_scanned(run_dir / "coordinator.log") >= 1, 180,
                 "the scan to get going")
        attempt = subprocess.run([sys.executable, "-m", "tests.integration.rogue",
                                  str(run_dir), mission, str(tmp_path)], capture_output=True,
                                 text=True, timeout=180, cwd=repo_root)
        assert attempt.returncode == 0, attempt.stderr[-3000:]
        assert proc.poll() is None, "the mission ended before the rogues were done"
        refused = json.loads(attempt.stdout.splitlines()[-1])
        done = finish(proc, 300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert set(refused) == {"no certificate", "another CA", "expired"}, refused
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads((run_dir / "report.json").read_text())
    assert report["outcome"] == "complete" and report["layout"]["layout"] == "secure"
    assert report["coverage"]["area_fraction"] >= 0.99
    assert not any(report["bus"]["dropped"][p] for p in report["bus"]["dropped"])  # none came
    coord = json.loads((run_dir / "coordinator_results.json").read_text())
    assert coord["degradation"]["invalid_presence"] == 0 and coord["degradation"]["losses"] == []
    # the recorder reads every key of the mission: it got exactly what the processes sent
    assert read_recording(run_dir / "recording.mcap").counts() == sent_per_key(report)
    refusals = (run_dir / "router.log").read_text()
    assert "invalid peer certificate: UnknownIssuer" in refusals  # another CA
    assert "invalid peer certificate: certificate expired" in refusals
    assert " is authorized to " not in refusals  # the grants, Zenoh's flood at that level, left out
    for key_expr, _ in forgeries(keys):
        assert re.search(rf"CertCommonName\(d1\)\S* is unauthorized to Put \(ingress\) on "
                         rf"{re.escape(key_expr)}\b", refusals), key_expr
    assert (run_dir / "pki").stat().st_mode & 0o777 == 0o700
    assert all(p.stat().st_mode & 0o777 == 0o600 for p in (run_dir / "pki").glob("*.key"))
    assert "PRIVATE KEY" not in "".join(p.read_text(errors="replace")
                                        for p in run_dir.glob("*.log"))
