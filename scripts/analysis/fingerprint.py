"""What must be the same in two runs of one configuration and seed, as digests to compare.

``recording_digests(run_dir)`` gives, per key of the recording (the mission's name taken out),
how many messages it carried and a SHA-256 of their payloads in order; payloads hold every
message's own frame and sim-time stamp, so equal digests mean the same messages with the same
stamps in the same order per key. Keys that follow the wall clock (heartbeats, the snapshot
queryable: ``scripts.analysis.determinism.wall_clock_key``) are left out. ``report_digest``
hashes ``report.json`` without its ``timing`` section, the mission's name taken out likewise.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from common.keys import ROOT
from coordinator.recording import read_recording
from scripts.analysis.determinism import wall_clock_key

RECORDING = "recording.mcap"
REPORT = "report.json"


def _unnamed(text: str, mission: str) -> str:
    return text.replace(f"{ROOT}/{mission}/", f"{ROOT}/<mission>/")


def recording_digests(run_dir: Path, mission: str) -> dict[str, tuple[int, str]]:
    """Per key (``sar/<mission>/...``): (messages, SHA-256 of their payloads in order)."""
    hashes: dict[str, Any] = {}
    counts: dict[str, int] = {}
    for m in read_recording(run_dir / RECORDING).messages:
        if wall_clock_key(m.key):
            continue
        key = _unnamed(m.key, mission)
        hashes.setdefault(key, hashlib.sha256()).update(
            len(m.payload).to_bytes(4, "little") + m.payload)
        counts[key] = counts.get(key, 0) + 1
    return {k: (counts[k], hashes[k].hexdigest()) for k in sorted(hashes)}


def report_digest(report: Mapping[str, Any], mission: str) -> str:
    """SHA-256 of ``report`` without ``timing`` (keys sorted, the mission's name taken out)."""
    rest = {k: v for k, v in report.items() if k != "timing"}
    return hashlib.sha256(_unnamed(json.dumps(rest, sort_keys=True), mission).encode()).hexdigest()


def run_digests(run_dir: Path, mission: str) -> tuple[str, dict[str, tuple[int, str]]]:
    """(report digest, recording digests) of the run in ``run_dir`` of mission ``mission``."""
    report = json.loads((run_dir / REPORT).read_text())
    return report_digest(report, mission), recording_digests(run_dir, mission)


def differences(a: Mapping[str, tuple[int, str]], b: Mapping[str, tuple[int, str]]) -> list[str]:
    """The keys whose messages differ between two recordings' digests, with their counts."""
    return [f"{k}: {a.get(k, (0, ''))[0]} vs {b.get(k, (0, ''))[0]} messages"
            for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
