"""A run's recording as the 3D view's topics in an MCAP file that Foxglove opens.

The run's ``recording.mcap`` (raw msgpack, replayable) is read once, in recorded order, into
the same ``Scene`` and ``Publisher`` the live view uses, with an MCAP writer as the only sink.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import foxglove
import numpy as np

from coordinator.recorder import RECORDING
from coordinator.recording import read_recording
from scripts.analysis.mission_log import mission_config
from scripts.view3d.publish import Publisher
from scripts.view3d.scene import Scene
from scripts.view3d.sources import recorded

FOXGLOVE_MCAP = "foxglove.mcap"


def true_trees(run_dir: Path) -> np.ndarray | None:
    """Rows (x, y, radius) [m; world] of the run's trunks (``ground_truth.json``), if kept."""
    path = run_dir / "ground_truth.json"
    if not path.exists():
        return None
    return np.asarray(json.loads(path.read_text())["trees"], float).reshape(-1, 3)


def export(run_dir: Path, out: Path | None = None) -> tuple[Path, Counter[str]]:
    """Write ``out`` (default ``run_dir/foxglove.mcap``) from ``run_dir``'s recording; the
    path and the messages written per topic."""
    run_dir = Path(run_dir)
    out = out or run_dir / FOXGLOVE_MCAP
    recording = read_recording(run_dir / RECORDING)
    cfg = mission_config(recording)
    context = foxglove.Context()
    writer = foxglove.open_mcap(str(out), allow_overwrite=True, context=context)
    try:
        scene = Scene(cfg)
        publisher = Publisher(scene, context, true_trees(run_dir))
        for msg in recorded(recording, cfg):
            scene.on_message(msg)
            publisher.emit()
    finally:
        writer.close()
    return out, publisher.counts
