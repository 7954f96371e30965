"""What the figures read from a run directory (see the README's run directory table)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from common.config import PlanningConfig
from scripts.analysis.figures.plotting import Box
from scripts.analysis.mission_log import recorded_log


@dataclass(frozen=True)
class RunFiles:
    """What the figures need from a run directory (see the README's run directory table)."""

    states: np.ndarray  # (ny, nx) Cell values of the final shared map
    resolution_m: float
    truth: dict[str, Any]  # ground_truth.json
    mission: dict[str, Any]  # coordinator_results.json "mission" ({} for a goto run)
    tracks: dict[str, np.ndarray]  # per drone id rows t, x, y, z
    history: dict[str, np.ndarray]  # coverage_history.npz ({} if the run has none)
    free_area_m2: float | None  # free ground of the whole area (coverage.npz)
    # coverage cell (col, row) -> the drone that scanned it, from the recording (None: no
    # recording to tell)
    scanned_by: dict[tuple[int, int], str] | None = None

    @property
    def bounds(self) -> Box:
        """The area (0, 0, width, height) [m; world]."""
        return (0.0, 0.0, float(self.truth["width_m"]), float(self.truth["height_m"]))


def _npz(path: Path) -> dict[str, np.ndarray]:
    if not path.exists():
        return {}
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def load_run(run_dir: Path) -> RunFiles:
    """Read the map, ground truth, mission record, trajectories and coverage of ``run_dir``,
    and who scanned each cell as its recording tells (``MissionLog.scanned_by``)."""
    run_dir = Path(run_dir)
    saved = _npz(run_dir / "map.npz")
    ny, nx = (int(v) for v in saved["shape"])
    coord_path = run_dir / "coordinator_results.json"
    coord = json.loads(coord_path.read_text()) if coord_path.exists() else {}
    cover = _npz(run_dir / "coverage.npz")
    free = (float(cover["free"].sum()) * float(cover["resolution"]) ** 2 if cover else None)
    return RunFiles(states=saved["states"].reshape(ny, nx), resolution_m=float(saved["resolution"]),
                    truth=json.loads((run_dir / "ground_truth.json").read_text()),
                    mission=coord.get("mission", {}),
                    tracks=_npz(run_dir / "trajectories.npz"),
                    history=_npz(run_dir / "coverage_history.npz"), free_area_m2=free,
                    scanned_by=log.scanned_by() if (log := recorded_log(run_dir)) else None)


def served(report: dict[str, Any], run: RunFiles) -> list[dict[str, Any]]:
    """The report's persons a rescue drone reached (a delivery time and a track)."""
    return [p for p in report.get("persons", [])
            if p.get("delivered_at_s") is not None and p.get("dispatched_at_s") is not None
            and len(run.tracks.get(p.get("rescuer"), ()))]


def inflation(run: RunFiles) -> float:
    """The run's inflation [m] (the mission record's; the default for a goto run)."""
    return float(run.mission.get("inflation_m", PlanningConfig().inflation_m))
