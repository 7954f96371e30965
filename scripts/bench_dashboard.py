"""Benchmark the dashboard: does it keep up with a 10-drone mission at 2 Hz or more?

    .venv/bin/python scripts/bench_dashboard.py [--drones 10] [--area 60] [--sim-seconds 60]
                                                [--rtf 2] [--frames 120] [--json OUT]

Synthetic but realistic traffic for ``--drones`` scouts and one rescue drone over an
``--area`` m square forest: drone states at 48 Hz each (a lawnmower sweep per scout, the rescue
drone flying to a person), agent statuses at 2 Hz each with an occasional replan, mission
status at 2 Hz, map updates at 5 Hz revealing the cells around every drone, and a few mission
and world events. The messages are built first; then

- ingest: ``DashboardState.on_message`` over the whole stream, the cost per message [µs] by
  type, and the share of one core it takes at ``--rtf`` sim s per wall s;
- render: ``render`` + ``Console.print`` of one frame into a recording 120 x 50 terminal
  console (colours on), at ``--frames`` points spread over the stream: median and p95 [ms];
- the highest redraw rate one core sustains with that ingest load, and whether it is >= 2 Hz.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from rich.console import Console

from common.config import MissionConfig, load_config
from common.grid import Cell
from common.messages import (
    AgentStatus,
    DroneState,
    MapUpdate,
    MissionEvent,
    MissionStatus,
    WorldEvent,
)
from coordinator.dashboard.state import DashboardState
from coordinator.dashboard.view import render

FRAME_HZ = 48
STATUS_HZ = 2
MAP_HZ = 5
SPEED_MPS = 2.0
LIDAR_M = 6.0
REVEAL_PER_DRONE = 150  # map cells whose state one update reports per drone
KEY = "sar/bench/any"


def scout_pose(i: int, n: int, area: float, t: float) -> tuple[tuple, tuple]:
    """Position and velocity [m, m/s; world] of scout ``i`` of ``n`` at sim ``t`` [s]: a
    lawnmower sweep of its stripe along y."""
    stripe = area / n
    leg = area - 2.0
    s = (SPEED_MPS * t) % (2 * leg)
    forward = s < leg
    y = 1.0 + (s if forward else 2 * leg - s)
    lap = math.floor(SPEED_MPS * t / leg)
    x = stripe * (i + 0.25 + 0.5 * (lap % 2))  # each leg one lane further, two lanes a stripe
    vy = SPEED_MPS if forward else -SPEED_MPS
    return (x, y, 3.0 + 0.5 * i), (0.0, vy, 0.0)


def rescue_pose(area: float, t: float, start_s: float) -> tuple[tuple, tuple]:
    goal = np.array([0.7 * area, 0.6 * area])
    home = np.array([1.0, 1.0])
    if t < start_s:
        return (1.0, 1.0, 0.0125), (0.0, 0.0, 0.0)
    span = float(np.linalg.norm(goal - home))
    gone = min(span, SPEED_MPS * (t - start_s))
    unit = (goal - home) / span
    p = home + unit * gone
    v = unit * SPEED_MPS if gone < span else np.zeros(2)
    return (float(p[0]), float(p[1]), 3.0), (float(v[0]), float(v[1]), 0.0)


def traffic(cfg: MissionConfig, sim_seconds: float, rtf: float, rng: np.random.Generator
            ) -> list[tuple[float, object]]:
    """(wall s, message) in arrival order for ``sim_seconds`` of the mission at ``rtf``."""
    area, n = cfg.forest.width_m, cfg.drones
    res = cfg.map.resolution_m
    nx = ny = math.ceil(area / res)
    truth = np.full((ny, nx), Cell.FREE, np.uint8)
    for cx, cy in rng.uniform(0, area, (int(area * area / 4.5), 2)):  # ~200 trunks per 900 m²
        r = rng.uniform(0.15, 0.35)
        j0, j1 = max(0, int((cy - r) / res)), min(ny, int((cy + r) / res) + 1)
        i0, i1 = max(0, int((cx - r) / res)), min(nx, int((cx + r) / res) + 1)
        truth[j0:j1, i0:i1] = Cell.OCCUPIED
    cells_side = math.ceil(area / cfg.coverage.cell_m)
    total = cells_side * cells_side
    unreachable = np.sort(rng.choice(total, 3, replace=False))
    order = np.setdiff1d(rng.permutation(total), unreachable)
    out: list[tuple[float, object]] = []
    seq, replans = 0, [0] * (n + 1)
    ids = list(cfg.all_drone_ids)
    frames = int(sim_seconds * FRAME_HZ)
    for frame in range(frames):
        t = frame / FRAME_HZ
        wall = t / rtf
        poses = [scout_pose(i, n, area, t) for i in range(n)]
        poses.append(rescue_pose(area, t, sim_seconds * 0.25))
        for d, (p, v) in zip(ids, poses):
            out.append((wall, DroneState("world", d, frame, t, p, (0.0, 0.0, 0.0, 1.0), v,
                                         (0.0, 0.0, 0.0), False)))
        if frame % (FRAME_HZ // STATUS_HZ) == 0:
            for k, d in enumerate(ids):
                if rng.random() < 0.05:
                    replans[k] += 1
                mode = "flying" if k < n or t >= sim_seconds * 0.25 else "idle"
                out.append((wall, AgentStatus(d, frame, t, mode, poses[k][0], False, "", 1,
                                              0, (), replans[k])))
            scanned = min(len(order), int(len(order) * 0.9 * t / sim_seconds))
            states = np.zeros(total, np.uint8)
            states[order[:scanned]] = 1
            gone = unreachable[: min(3, int(3 * t / sim_seconds) + 1)]
            states[gone] = 2
            per = [scanned // n] * n
            out.append((wall, MissionStatus("coordinator", t, "scanning", total, scanned,
                                            len(gone), "", states.tobytes(), tuple(ids[:n]),
                                            tuple(per), int(t > 15), int(t > 50))))
        if frame % (FRAME_HZ // MAP_HZ) == 0:
            picks = []
            for p, _ in poses:
                i = rng.integers(max(0, int((p[0] - LIDAR_M) / res)),
                                 min(nx, int((p[0] + LIDAR_M) / res)), REVEAL_PER_DRONE)
                j = rng.integers(max(0, int((p[1] - LIDAR_M) / res)),
                                 min(ny, int((p[1] + LIDAR_M) / res)), REVEAL_PER_DRONE)
                picks.append(j * nx + i)
            flat = np.unique(np.concatenate(picks))
            seq += 1
            out.append((wall, MapUpdate("coordinator", seq, t, flat.astype("<u4").tobytes(),
                                        truth.reshape(-1)[flat].tobytes())))
        if frame == int(15 * FRAME_HZ):
            out.append((wall, MissionEvent("coordinator", t, "person_found", "d2", 1,
                                           (0.7 * area, 0.6 * area, 0.0), "person 1")))
            out.append((wall, MissionEvent("coordinator", t, "rescue_dispatched", "r1", 1,
                                           (0.7 * area, 0.6 * area, 0.0), "r1 to person 1")))
        if frame % int(20 * FRAME_HZ) == int(10 * FRAME_HZ):
            out.append((wall, WorldEvent("world", frame, t, "collision", "d3", "hit trunk 7")))
    return out


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--drones", type=int, default=10, help="scouts (plus one rescuer)")
    parser.add_argument("--area", type=float, default=60.0, help="forest side [m]")
    parser.add_argument("--sim-seconds", type=float, default=60.0)
    parser.add_argument("--rtf", type=float, default=2.0, help="sim s per wall s to assume")
    parser.add_argument("--frames", type=int, default=120, help="frames to render")
    parser.add_argument("--width", type=int, default=120)
    parser.add_argument("--height", type=int, default=50)
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = parser.parse_args(argv)

    cfg = load_config(None, {"drones": args.drones, "forest.width_m": args.area,
                             "forest.height_m": args.area})
    stream = traffic(cfg, args.sim_seconds, args.rtf, np.random.default_rng(0))
    state = DashboardState(cfg)
    spent: dict[str, float] = defaultdict(float)
    counts: dict[str, int] = defaultdict(int)
    render_ms: list[float] = []
    every = max(1, len(stream) // args.frames)
    for k, (wall, msg) in enumerate(stream):
        t0 = time.perf_counter()
        state.on_message(KEY, msg, wall)
        name = type(msg).__name__
        spent[name] += time.perf_counter() - t0
        counts[name] += 1
        if k % every == every - 1:
            console = Console(record=True, width=args.width, height=args.height,
                              file=io.StringIO(), force_terminal=True,
                              color_system="truecolor")
            t0 = time.perf_counter()
            console.print(render(state, wall, args.width, args.height))
            render_ms.append(1e3 * (time.perf_counter() - t0))

    n_msgs = len(stream)
    ingest_s = sum(spent.values())
    ingest_share = ingest_s / (args.sim_seconds / args.rtf)  # of one core, at --rtf
    median, p95 = percentile(render_ms, 50), percentile(render_ms, 95)
    max_rate = (1.0 - ingest_share) / (p95 / 1e3)
    print(f"dashboard: {args.drones} scouts + 1 rescue drone, {args.area:g} x {args.area:g} m "
          f"map of {state.map_grid.shape[1]} x {state.map_grid.shape[0]} cells, "
          f"{args.sim_seconds:g} sim s at RTF {args.rtf:g}")
    print(f"{'ingest':<14}{'msgs':>8}{'µs/msg':>9}")
    for name in sorted(counts, key=lambda x: -counts[x]):
        print(f"  {name:<12}{counts[name]:>8}{1e6 * spent[name] / counts[name]:>9.1f}")
    print(f"  {'all':<12}{n_msgs:>8}{1e6 * ingest_s / n_msgs:>9.1f}"
          f"   ({n_msgs / (args.sim_seconds / args.rtf):.0f} msgs per wall s: "
          f"{100 * ingest_share:.1f} % of a core)")
    print(f"render + print {args.width}x{args.height}: median {median:.1f} ms, "
          f"p95 {p95:.1f} ms over {len(render_ms)} frames "
          f"(at 4 Hz: {0.4 * median:.1f} % of a core)")
    print(f"max sustainable rate: {max_rate:.0f} Hz  "
          f"({'keeps up' if max_rate >= 2.0 else 'FALLS BEHIND'} at 2 Hz)")
    if args.json is not None:
        args.json.write_text(json.dumps({
            "drones": args.drones, "area_m": args.area, "sim_seconds": args.sim_seconds,
            "rtf": args.rtf, "messages": n_msgs,
            "ingest_us_per_msg": {k: 1e6 * spent[k] / counts[k] for k in counts},
            "ingest_us_all": 1e6 * ingest_s / n_msgs, "ingest_core_share": ingest_share,
            "render_ms_median": median, "render_ms_p95": p95, "max_rate_hz": max_rate},
            indent=2))
    return 0 if max_rate >= 2.0 else 1


if __name__ == "__main__":
    sys.exit(main())
