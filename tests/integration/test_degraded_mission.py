"""End to end, a mission that ends complete after losing a scout says it was degraded: the
report's verdict and degradation, the launcher's record and warning, the summary."""

from __future__ import annotations

import json

import pytest

pytestmark = pytest.mark.slow


def test_a_scout_killed_mid_mission_makes_the_complete_mission_degraded(
        scout_killed_run) -> None:
    tmp_path, proc = scout_killed_run  # d2 SIGKILLed a few cells in (tests/integration/conftest)
    err = proc.stderr
    assert proc.returncode == 0, err[-3000:]  # complete is complete ...
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["outcome"] == "complete"
    assert report["verdict"].startswith("complete, degraded: ")  # ... but it says so
    assert "launcher: warning: mission complete, degraded: " in err
    events = json.loads((tmp_path / "launcher.json").read_text())["events"]
    assert [(e["process"], e["what"]) for e in events if e["what"] == "died"] == [
        ("agent-d2", "died")]
    assert "killed" in report["bus"]["missing"]["agent_d2"]
    assert any(r.startswith("the launcher: agent-d2 died: exit status -9 (killed)")
               for r in report["degraded"])
    (loss,) = [x for x in report["degradation"]["losses"] if x["drone"] == "d2"]
    assert loss["role"] == "scout" and loss["rejoined_at_s"] is None
    assert sum(loss["resplit"].values()) >= loss["cells_left"] > 0  # d1 holds them now
    assert any(r.startswith("scout d2 lost at ") and "re-split, the scouts then holding d1 "
               in r for r in report["degraded"])
    summary = (tmp_path / "summary.md").read_text()
    assert "## Degradation" in summary and "scout d2 lost at " in summary
