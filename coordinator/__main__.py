"""``python -m coordinator``: the coordinator process (shared map, coverage, dispatch)."""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path

from common.bus import Bus, BusConfig, add_bus_arguments, bus_config_from_args
from common.cli import add_mission_arguments, start_process
from common.clock import WALL_CLOCK, Clock
from common.config import MissionConfig
from common.keys import Keys
from common.messages import COORDINATOR
from common.process import EXIT_OK, EXIT_PEER_LOST, EXIT_USAGE
from coordinator.node import CoordinatorNode

JOURNAL = "journal"  # the coordinator's journal folder inside the run directory


def run(cfg: MissionConfig, bus_cfg: BusConfig, stop: threading.Event,
        run_dir: Path | None = None, dispatch: bool = True, recover: bool = False,
        clock: Clock = WALL_CLOCK) -> int:
    """Coordinate mission ``cfg`` until it ends or ``stop``; ``EXIT_PEER_LOST`` if the world
    vanished. Its journal lives in ``run_dir`` (none without one)."""
    journal = run_dir / JOURNAL if run_dir is not None else None
    with Bus(bus_cfg, Keys(cfg.name), COORDINATOR) as bus:
        node = CoordinatorNode(cfg, bus, run_dir, dispatch, journal, recover, clock)
        lost = node.run(stop)
    return EXIT_PEER_LOST if lost else EXIT_OK


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m coordinator", description=__doc__)
    add_mission_arguments(parser)
    parser.add_argument("--run-dir", type=Path, default=None,
                        help="write the final map and the coordinator's results here")
    parser.add_argument("--no-dispatch", action="store_true",
                        help="keep the shared map only; send no tasks (agents fly --goto)")
    parser.add_argument("--recover", action="store_true",
                        help=f"a restart: take up the state kept in RUN_DIR/{JOURNAL}")
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    started = start_process(COORDINATOR, args)
    if started is None:
        return EXIT_USAGE
    cfg, stop = started
    if args.recover and args.run_dir is None:
        print("coordinator: error: --recover needs --run-dir (where the journal is)",
              file=sys.stderr)
        return EXIT_USAGE
    return run(cfg, bus_config_from_args(args), stop, args.run_dir, not args.no_dispatch,
               args.recover)


if __name__ == "__main__":
    sys.exit(main())
