"""``python -m agents``: one drone agent process (flight control of one drone)."""

from __future__ import annotations

import argparse
import sys
import threading

from agents.node import AgentNode, Outcome
from common.bus import Bus, BusConfig, add_bus_arguments, bus_config_from_args
from common.cli import (
    ConfigError,
    add_mission_arguments,
    check_target,
    start_process,
    vec3,
)
from common.config import MissionConfig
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

EXIT_CODES = {Outcome.ARRIVED: EXIT_OK, Outcome.UNREACHABLE: EXIT_UNREACHABLE,
              Outcome.TIME_LIMIT: EXIT_TIMEOUT,
              Outcome.WORLD_LOST: EXIT_PEER_LOST, Outcome.STOPPED: EXIT_INTERRUPTED}


def run(cfg: MissionConfig, bus_cfg: BusConfig, drone_id: str, target: Vec3,
        stop: threading.Event) -> Outcome:
    with Bus(bus_cfg, Keys(cfg.name), f"agent-{drone_id}") as bus:
        return AgentNode(cfg, bus, drone_id, target).run(stop)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents", description=__doc__)
    parser.add_argument("--id", required=True, help="drone id, e.g. d1")
    parser.add_argument("--goto", type=vec3, required=True, metavar="X,Y,Z",
                        help="fly there [m, world frame], hold, land")
    add_mission_arguments(parser)
    add_bus_arguments(parser)
    args = parser.parse_args(argv)

    def check(cfg: MissionConfig) -> None:
        if not valid_name(args.id) or args.id not in cfg.drone_ids:
            raise ConfigError(f"--id: {args.id!r} is not one of {', '.join(cfg.drone_ids)}")
        check_target(cfg, args.goto)

    started = start_process(f"agent-{args.id}", args, check)
    if started is None:
        return EXIT_USAGE
    cfg, stop = started
    return EXIT_CODES[run(cfg, bus_config_from_args(args), args.id, args.goto, stop)]


if __name__ == "__main__":
    sys.exit(main())
