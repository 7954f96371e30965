"""Command-line options shared by every process: the mission and its configuration."""

from __future__ import annotations

import argparse
import sys
import threading
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from common.config import ALLOCATORS, ConfigError, CoverageConfig, MissionConfig, load_config
from common.process import setup_logging, stop_on_signals


def start_process(name: str, args: argparse.Namespace,
                  check: Callable[[MissionConfig], None] | None = None
                  ) -> tuple[MissionConfig, threading.Event] | None:
    """The start of every ``main``: build and validate the configuration (and ``check`` it),
    set up logging, turn SIGINT/SIGTERM into a stop event. None, after printing
    ``<name>: error: ...``, when a value is bad (the caller exits with ``EXIT_USAGE``)."""
    try:
        cfg = mission_config_from_args(args)
        if check is not None:
            check(cfg)
    except ConfigError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return None
    setup_logging(name)
    stop = threading.Event()
    stop_on_signals(stop)
    return cfg, stop


def _override(text: str) -> tuple[str, Any]:
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected FIELD=VALUE, got {text!r}")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare string
    return key.strip(), value


def vec3(text: str) -> tuple[float, float, float]:
    """Parse ``x,y,z`` [m]."""
    try:
        x, y, z = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected x,y,z in metres, got {text!r}") from None
    return x, y, z


def check_target(cfg: MissionConfig, target: tuple[float, float, float],
                 drones: int = 1, spacing: float = 0.0) -> None:
    """Refuse a ``--goto`` target outside the area or the sky (``ConfigError``)."""
    x, y, z = target
    xs = [x + spacing * i for i in range(drones)]
    if min(xs) < 0 or max(xs) > cfg.forest.width_m or not 0 <= y <= cfg.forest.height_m:
        raise ConfigError(f"--goto: ({x}, {y}) is outside the {cfg.forest.width_m:g} x "
                          f"{cfg.forest.height_m:g} m area (drone i flies to x + {spacing} i)")
    if not 0.3 <= z <= 100.0:
        raise ConfigError(f"--goto: altitude {z} m is outside [0.3, 100]")


def add_mission_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("mission")
    g.add_argument("--mission", default=None, help="mission name: the bus key prefix sar/<name>/")
    g.add_argument("--scenario", "--config", dest="config", type=Path, default=None,
                   metavar="FILE", help="scenario and mission configuration (TOML)")
    g.add_argument("--drones", type=int, default=None, help="number of scout drones")
    g.add_argument("--seed", type=int, default=None, help="seed of the forest and every rng")
    g.add_argument("--allocator", default=None, help="coverage allocator: "
                   + " or ".join(ALLOCATORS) + f" (default {CoverageConfig.allocator})")
    g.add_argument("--realtime", nargs="?", type=float, const=1.0, default=None,
                   metavar="FACTOR", help="pace the world to wall clock x FACTOR, not lockstep")
    g.add_argument("--set", action="append", type=_override, default=[], metavar="FIELD=VALUE",
                   help="override one configuration field, e.g. sim.cmd_timeout_s=0.2")


def mission_config_from_args(args: argparse.Namespace) -> MissionConfig:
    """Build and validate the configuration; raises ``ConfigError`` naming the bad field."""
    overrides: dict[str, Any] = dict(args.set)
    if args.mission is not None:
        overrides["name"] = args.mission
    for name, dotted in (("drones", "drones"), ("seed", "seed"),
                         ("allocator", "coverage.allocator")):
        if getattr(args, name, None) is not None:
            overrides[dotted] = getattr(args, name)
    if args.realtime is not None:
        overrides["sim.lockstep"] = False
        overrides["sim.realtime_factor"] = args.realtime
    return load_config(args.config, overrides)


__all__ = ["ConfigError", "add_mission_arguments", "check_target", "mission_config_from_args",
           "start_process", "vec3"]
