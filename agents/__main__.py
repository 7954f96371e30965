"""``python -m agents``: one drone agent process (flight control of one drone)."""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path

from agents.node import AgentNode, Outcome
from common.bus import Bus, BusConfig, add_bus_arguments, bus_config_from_args
from common.cli import (
    ConfigError,
    add_mission_arguments,
    check_target,
    start_process,
    vec3,
)
from common.clock import WALL_CLOCK, Clock
from common.config import MissionConfig
from common.files import write_json
from common.keys import Keys, valid_name
from common.messages import Vec3
from common.process import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_PEER_LOST,
    EXIT_TIMEOUT,
    EXIT_UNREACHABLE,
    EXIT_USAGE,
)

EXIT_CODES = {Outcome.ARRIVED: EXIT_OK, Outcome.MISSION_OVER: EXIT_OK,
              Outcome.UNREACHABLE: EXIT_UNREACHABLE, Outcome.TIME_LIMIT: EXIT_TIMEOUT,
              Outcome.WORLD_LOST: EXIT_PEER_LOST, Outcome.STOPPED: EXIT_INTERRUPTED}


def run(cfg: MissionConfig, bus_cfg: BusConfig, drone_id: str, target: Vec3 | None,
        stop: threading.Event, run_dir: Path | None = None,
        clock: Clock = WALL_CLOCK) -> Outcome:
    """Fly drone ``drone_id`` (to ``target``, or the coordinator's tasks) until the flight or the
    mission ends or ``stop`` is set; write its results into ``run_dir`` if given."""
    with Bus(bus_cfg, Keys(cfg.name), f"agent-{drone_id}") as bus:
        node = AgentNode(cfg, bus, drone_id, target, clock=clock)
        outcome = node.run(stop)
        if run_dir is not None:
            write_json(run_dir / f"agent_{drone_id}.json", {"outcome": outcome.value,
                                                            **node.results()})
        return outcome


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents", description=__doc__)
    parser.add_argument("--id", required=True, help="drone id, e.g. d1")
    parser.add_argument("--goto", type=vec3, default=None, metavar="X,Y,Z",
                        help="fly there [m, world frame], hold, land (default: fly the "
                             "coordinator's tasks)")
    parser.add_argument("--run-dir", type=Path, default=None,
                        help="write this agent's results (planning figures) here")
    add_mission_arguments(parser)
    add_bus_arguments(parser)
    args = parser.parse_args(argv)

    def check(cfg: MissionConfig) -> None:
        if not valid_name(args.id) or args.id not in cfg.all_drone_ids:
            raise ConfigError(f"--id: {args.id!r} is not one of {', '.join(cfg.all_drone_ids)}")
        if args.goto is not None:
            check_target(cfg, args.goto)

    started = start_process(f"agent-{args.id}", args, check)
    if started is None:
        return EXIT_USAGE
    cfg, stop = started
    return EXIT_CODES[run(cfg, bus_config_from_args(args), args.id, args.goto, stop,
                          args.run_dir, WALL_CLOCK)]


if __name__ == "__main__":
    sys.exit(main())
