"""Figures of one mission run: the paper's Fig. 1 (the final occupancy map with every drone's
flown path, the trunks as detected against the ground truth, the coverage cells).

    .venv/bin/python scripts/plot_run.py RUN_DIR [--out FILE.png]

Needs matplotlib (the ``bench`` extra). Reads only files of the run directory.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle

COLOURS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def fig1(run_dir: Path, out: Path) -> Path:
    """The occupancy map, trunks (true outlines), cells and each drone's flown path."""
    saved = np.load(run_dir / "map.npz")
    ny, nx = (int(v) for v in saved["shape"])
    res = float(saved["resolution"])
    states = saved["states"].reshape(ny, nx)
    truth = json.loads((run_dir / "ground_truth.json").read_text())
    coord = json.loads((run_dir / "coordinator_results.json").read_text())
    mission = coord.get("mission", {})
    fig, ax = plt.subplots(figsize=(8, 8))
    shade = np.choose(states, [0.85, 1.0, 0.0])  # unknown grey, free white, occupied black
    ax.imshow(shade, origin="lower", extent=(0, nx * res, 0, ny * res), cmap="gray",
              vmin=0, vmax=1, interpolation="nearest")
    for x, y, r in truth["trees"]:
        ax.add_patch(Circle((x, y), r, fill=False, ec="tab:green", lw=0.6))
    for x, y in truth["persons"]:
        ax.plot(x, y, marker="*", ms=14, color="gold", mec="k")
    cell = mission.get("cell_m")
    if cell:
        for v in np.arange(0, nx * res + 1e-9, cell):
            ax.axvline(v, color="tab:blue", lw=0.3, alpha=0.5)
        for v in np.arange(0, ny * res + 1e-9, cell):
            ax.axhline(v, color="tab:blue", lw=0.3, alpha=0.5)
    tracks = np.load(run_dir / "trajectories.npz")
    for k, drone in enumerate(sorted(tracks.files)):
        t = tracks[drone]
        colour = COLOURS[k % len(COLOURS)]
        ax.plot(t[:, 1], t[:, 2], lw=1.2, color=colour, label=drone)
        for tour in mission.get("drones", {}).get(drone, {}).get("tours", [])[:1]:
            c = (np.asarray(tour, float) + 0.5) * cell
            if len(c):
                ax.plot(c[:, 0], c[:, 1], "o", ms=2.5, color=colour, alpha=0.6)
    ax.set_xlim(0, nx * res)
    ax.set_ylim(0, ny * res)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (world, east)")
    ax.set_ylabel("y [m] (world, north)")
    title = f"Shared map and flown paths ({mission.get('allocator', 'goto')})"
    if mission.get("coverage_time_s"):
        title += f", coverage in {mission['coverage_time_s']:.1f} s sim"
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--out", type=Path, default=None, help="default: RUN_DIR/fig1_map.png")
    args = parser.parse_args(argv)
    if not (args.run_dir / "map.npz").exists():
        print(f"plot_run: error: {args.run_dir} holds no map.npz (not a run directory?)",
              file=sys.stderr)
        return 2
    print(fig1(args.run_dir, args.out or args.run_dir / "fig1_map.png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
