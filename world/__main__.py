"""``python -m world``: the world process (PyBullet physics, the simulation clock)."""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path

from common.bus import Bus, BusConfig, add_bus_arguments, bus_config_from_args
from common.cli import ConfigError, add_mission_arguments, start_process
from common.clock import WALL_CLOCK, Clock
from common.config import MissionConfig
from common.keys import Keys
from common.layout import launch_positions
from common.messages import WORLD
from common.process import EXIT_OK, EXIT_USAGE
from common.seeds import sensor_rng
from world.forest import mission_forest
from world.node import WorldNode
from world.perception import Perception
from world.physics import Physics


def run(cfg: MissionConfig, bus_cfg: BusConfig, stop: threading.Event, gui: bool = False,
        run_dir: Path | None = None, clock: Clock = WALL_CLOCK) -> int:
    forest = mission_forest(cfg)
    if run_dir is not None:
        run_dir.mkdir(parents=True, exist_ok=True)
        forest.write(run_dir / "ground_truth.json")  # for the evaluation; nobody else reads it
    with (Bus(bus_cfg, Keys(cfg.name), WORLD) as bus,
          Physics(cfg.drone, cfg.sim.physics_hz, launch_positions(cfg), gui=gui) as physics):
        physics.add_forest(forest.trees, forest.tree_height_m, forest.persons)
        ids = list(cfg.all_drone_ids)
        perception = Perception(cfg, physics, forest, ids, {d: sensor_rng(cfg, d) for d in ids})
        WorldNode(cfg, bus, physics, cfg.all_drone_ids, perception, run_dir,
                  clock=clock, coordinator=True).run(stop)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m world", description=__doc__)
    add_mission_arguments(parser)
    parser.add_argument("--gui", action="store_true", help="open PyBullet's 3D window")
    parser.add_argument("--run-dir", type=Path, default=None,
                        help="write the ground truth and the world's results here")
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    started = start_process(WORLD, args)
    if started is None:
        return EXIT_USAGE
    cfg, stop = started
    try:
        return run(cfg, bus_config_from_args(args), stop, gui=args.gui, run_dir=args.run_dir,
                   clock=WALL_CLOCK)
    except ConfigError as exc:  # e.g. a forest too dense to generate
        print(f"{WORLD}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
