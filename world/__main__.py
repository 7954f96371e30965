"""``python -m world``: the world process (PyBullet physics, the simulation clock)."""

from __future__ import annotations

import argparse
import sys
import threading

from common.bus import Bus, BusConfig, add_bus_arguments, bus_config_from_args
from common.cli import ConfigError, add_mission_arguments, mission_config_from_args
from common.config import MissionConfig
from common.keys import Keys
from common.process import EXIT_OK, EXIT_USAGE, setup_logging, stop_on_signals
from world.layout import launch_positions
from world.node import WorldNode
from world.physics import Physics


def run(cfg: MissionConfig, bus_cfg: BusConfig, stop: threading.Event, gui: bool = False) -> int:
    with (Bus(bus_cfg, Keys(cfg.name), "world") as bus,
          Physics(cfg.drone, cfg.sim.physics_hz, launch_positions(cfg), gui=gui) as physics):
        WorldNode(cfg, bus, physics, cfg.drone_ids).run(stop)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m world", description=__doc__)
    add_mission_arguments(parser)
    parser.add_argument("--gui", action="store_true", help="open PyBullet's 3D window")
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    try:
        cfg = mission_config_from_args(args)
    except ConfigError as exc:
        print(f"world: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    setup_logging("world")
    stop = threading.Event()
    stop_on_signals(stop)
    return run(cfg, bus_config_from_args(args), stop, gui=args.gui)


if __name__ == "__main__":
    sys.exit(main())
