"""Benchmark the forest, the sensors and the shared map.

    .venv/bin/python -m scripts.bench_map [--seconds 5] [--json OUT]

(as a module from the repository root: its in-process mission is the tests' own,
``tests/integration/harness.py``)

- physics steps per second (240 Hz steps, rotor forces applied, drones hovering among the
  trunks) for the default forest with 3 drones and for 100 m x 100 m, 2,200 trees, 10 drones;
- the cost of one lidar scan (rays, ranges, which trunk was hit) and of merging one report;
- a mission in one process over Zenoh (world, coordinator, 3 agents flying planned paths to
  three far corners of the default forest): map-update and obstacle-report bytes per second per
  drone, and map recall and precision against the ground truth.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from common.bus import Bus, BusConfig
from common.codec import encode
from common.config import MissionConfig, load_config
from common.frames import beam_ends, heading_to_world
from common.grid import GridGeometry
from common.keys import Keys
from common.layout import BASE_XY, launch_positions
from common.messages import ObstacleReport
from coordinator.mapping import OccupancyGrid, trace_beams
from scripts.analysis.evaluation import map_quality
from tests.integration.harness import fly_agents
from world.forest import generate_forest
from world.perception import Perception
from world.physics import Physics


def forest_of(cfg: MissionConfig):
    forest_rng, sensor_rng = np.random.default_rng(cfg.seed).spawn(2)
    return generate_forest(cfg.forest, BASE_XY, forest_rng), sensor_rng


def steps_per_second(cfg: MissionConfig, seconds: float) -> float:
    forest, _ = forest_of(cfg)
    rng = np.random.default_rng(1)
    starts = []
    while len(starts) < cfg.drones:  # hover spots clear of trunks, spread over the area
        x, y = rng.uniform(1, cfg.forest.width_m - 1), rng.uniform(1, cfg.forest.height_m - 1)
        if np.min(np.hypot(*(forest.trees[:, :2] - (x, y)).T) - forest.trees[:, 2]) > 0.5:
            starts.append((x, y, 2.0))
    with Physics(cfg.drone, cfg.sim.physics_hz, starts) as physics:
        physics.add_forest(forest.trees, forest.tree_height_m, forest.persons)
        hover = [cfg.drone.hover_rpm] * 4
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            for i in range(cfg.drones):
                physics.set_rpm(i, hover)
            physics.step(cfg.sim.steps_per_frame)
            steps += cfg.sim.steps_per_frame
        return steps / (time.perf_counter() - t0)


def scan_and_merge_cost(cfg: MissionConfig, n: int = 300) -> tuple[float, float, float]:
    """Median ms of one lidar scan and of merging its report, at random spots of the forest,
    and the mean size [bytes] of such a report on the bus."""
    forest, sensor_rng = forest_of(cfg)
    geometry = GridGeometry(cfg.forest.width_m, cfg.forest.height_m, cfg.map.resolution_m)
    grid = OccupancyGrid(geometry, cfg.map)
    rng = np.random.default_rng(2)
    scans, merges, sizes = [], [], []
    with Physics(cfg.drone, cfg.sim.physics_hz, launch_positions(cfg)[:cfg.drones]) as physics:
        physics.add_forest(forest.trees, forest.tree_height_m, forest.persons)
        perception = Perception(cfg, physics, forest, list(cfg.drone_ids), sensor_rng)
        for _ in range(n):
            pos = (rng.uniform(1, 29), rng.uniform(1, 29), 2.0)
            yaw = rng.uniform(-np.pi, np.pi)
            physics.place(0, pos, (0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)))
            physics.step()  # the broadphase sees the drone where it scans from, as in flight
            state = physics.state(0)
            t0 = time.perf_counter()
            scan = perception._scan(0, 0, 0.0, state)
            t1 = time.perf_counter()
            ends = heading_to_world(beam_ends(scan.range_array, scan.angle_min,
                                              scan.angle_step), pos, yaw)[:, :2]
            hits = scan.range_array < scan.max_range
            t2 = time.perf_counter()
            grid.integrate(*trace_beams(geometry, pos, ends, hits))
            t3 = time.perf_counter()
            scans.append(t1 - t0)
            merges.append(t3 - t2)
            sizes.append(len(encode(ObstacleReport("d1", 0, 0.0, pos, ends.astype("<f4").tobytes(),
                                                   hits.astype(np.uint8).tobytes()))))
    return 1e3 * statistics.median(scans), 1e3 * statistics.median(merges), statistics.mean(sizes)


def mission(cfg: MissionConfig, report_bytes: float) -> dict:
    """Three drones to three far corners; bytes on the bus and map quality."""
    folder = tempfile.mkdtemp(prefix="zb")
    endpoint = f"unixsock-stream/{folder}/hub.sock"
    opened: list[Bus] = []
    keys = Keys(cfg.name)

    def make_bus(name: str) -> Bus:
        bus_cfg = (BusConfig(listen=(endpoint,)) if not opened else
                   BusConfig(listen=("tcp/127.0.0.1:0",), connect=(endpoint,)))
        opened.append(Bus(bus_cfg, keys, name))
        return opened[-1]

    forest, _ = forest_of(cfg)
    targets = {"d1": (28.5, 28.5, 1.5), "d2": (28.5, 6.0, 2.0), "d3": (6.0, 28.5, 2.5)}
    try:
        t0 = time.perf_counter()
        flight = fly_agents(cfg, make_bus, targets, forest=forest, coordinator=True,
                            timeout_s=900.0)
        wall = time.perf_counter() - t0
    finally:
        for bus in reversed(opened):
            bus.close()
        shutil.rmtree(folder, ignore_errors=True)
    coord = flight.coordinator
    perception = flight.world.perception
    assert coord is not None and perception is not None
    sim = flight.world.sim_time
    quality = map_quality(coord.geometry, coord.grid.states(), forest.trees,
                          np.array(sorted(perception.trunks_hit)))
    scans = statistics.mean(r.scans for r in perception.records.values())
    return {"sim_s": sim, "wall_s": wall,
            "outcomes": {d: str(o) for d, o in flight.outcomes.items()},
            "collisions": sum(len(r.collisions) for r in perception.records.values()),
            "min_clearance_m": min(r.min_clearance_m for r in perception.records.values()),
            "map_update_bytes_per_s_per_drone": coord.update_bytes / sim / len(targets),
            "obstacle_report_bytes_per_s_per_drone": report_bytes * scans / sim,
            "merge_ms_median": statistics.median(coord.merge_s) * 1e3, **quality}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    out: dict = {}
    small = load_config(None, {"drones": 3})
    big = load_config(None, {"drones": 10, "forest.width_m": 100.0, "forest.height_m": 100.0,
                             "forest.trees": 2200})
    out["steps_per_s_default_3_drones"] = steps_per_second(small, args.seconds)
    out["steps_per_s_100m_2200_trees_10_drones"] = steps_per_second(big, args.seconds)
    print(f"physics: {out['steps_per_s_default_3_drones']:.0f} steps/s (30 m, 200 trees, "
          f"3 drones); {out['steps_per_s_100m_2200_trees_10_drones']:.0f} steps/s "
          "(100 m, 2,200 trees, 10 drones)", flush=True)
    out["scan_ms"], out["merge_ms"], out["report_bytes"] = scan_and_merge_cost(small)
    print(f"one lidar scan {out['scan_ms']:.3f} ms, merging its report {out['merge_ms']:.3f} ms",
          flush=True)
    run = mission(load_config(None, {"name": f"benchmap{int(time.time()) % 100000}",
                                     "drones": 3, "sim.max_sim_time_s": 90.0,
                                     "sim.cmd_timeout_s": 5.0, "flight.hold_s": 1.0,
                                     "flight.time_limit_s": 85.0}), out["report_bytes"])
    out["mission"] = run
    print(f"mission: {run['sim_s']:.0f} s sim in {run['wall_s']:.0f} s wall, outcomes "
          f"{run['outcomes']}, collisions {run['collisions']}, min clearance "
          f"{run['min_clearance_m']:.3f} m")
    print(f"map updates {run['map_update_bytes_per_s_per_drone']:.0f} B/s per drone, obstacle "
          f"reports {run['obstacle_report_bytes_per_s_per_drone']:.0f} B/s per drone")
    print(f"map recall {run['recall']:.4f} ({run['trunks_hit']} trunks hit), precision "
          f"{run['precision']:.4f} ({run['occupied_cells']} occupied cells)")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
