"""Command-line options shared by every process: the mission and its configuration."""

from __future__ import annotations

import argparse
import sys
import threading
import tomllib
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path
from typing import Any, NoReturn

from common.config import (
    ALLOCATORS,
    ConfigError,
    CoverageConfig,
    MissionConfig,
    in_file,
    load_config,
    number,
)
from common.process import EXIT_USAGE, setup_logging, stop_on_signals


class Parser(argparse.ArgumentParser):
    """An argument parser whose refusals read like the project's own: one line
    ``<name>: error: <option>: <what is wrong>`` on standard error and exit status 2, the same
    as a bad configuration value (argparse's usage block and ``argument`` prefix go)."""

    def __init__(self, *args: Any, name: str, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.name = name

    def error(self, message: str) -> NoReturn:
        message = message.removeprefix("argument ")
        unknown = "unrecognized arguments: "
        if message.startswith(unknown):
            message = (f"{message.removeprefix(unknown)}: unknown option or argument "
                       f"({self.prog} --help lists them)")
        self.exit(EXIT_USAGE, f"{self.name}: error: {message}\n")


def start_process(name: str, args: argparse.Namespace,
                  check: Callable[[MissionConfig], None] | None = None
                  ) -> tuple[MissionConfig, threading.Event] | None:
    """The start of every ``main``: build and validate the configuration (and ``check`` it),
    set up logging, turn SIGINT/SIGTERM into a stop event. None, after printing
    ``<name>: error: ...``, when a value is bad (the caller exits with ``EXIT_USAGE``)."""
    try:
        cfg = mission_config_from_args(args, check)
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


def port_number(text: str) -> int:
    """Parse a TCP port (0: any free one)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"port {value} outside 0..65535")
    return value


def check_target(cfg: MissionConfig, target: tuple[float, float, float],
                 drones: int = 1, spacing: float = 0.0) -> None:
    """Refuse a ``--goto`` target outside the area or the sky (``ConfigError``)."""
    x, y, z = target
    xs = [x + spacing * i for i in range(drones)]
    if min(xs) < 0 or max(xs) > cfg.forest.width_m or not 0 <= y <= cfg.forest.height_m:
        raise ConfigError(f"--goto: ({x}, {y}) is outside the {cfg.forest.width_m:g} x "
                          f"{cfg.forest.height_m:g} m area (drone i flies to x + {spacing} i)")
    if not 0.3 <= z <= 100.0:
        raise ConfigError(f"--goto: altitude {number(z)} m is outside the allowed range 0.3..100")


def _int_field(name: str) -> str:
    """``1..64, default 3``: the range and default of integer field ``name`` of
    ``MissionConfig``, for a help text."""
    f = next(f for f in fields(MissionConfig) if f.name == name)
    lo, hi = f.metadata["range"]
    return f"{number(lo, int)}..{number(hi, int)}, default {f.default}"


def add_mission_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("mission")
    g.add_argument("--mission", default=None, metavar="NAME",
                   help=f"mission name: the bus key prefix sar/NAME/ (default "
                   f"{MissionConfig.name!r})")
    g.add_argument("--scenario", "--config", dest="config", type=Path, default=None,
                   metavar="FILE", help="scenario and mission configuration (TOML; default none: "
                   "the defaults of common/config.py)")
    g.add_argument("--drones", type=int, default=None, metavar="N",
                   help=f"number of scout drones ({_int_field('drones')})")
    g.add_argument("--seed", type=int, default=None, metavar="N",
                   help=f"seed of the forest and every random stream ({_int_field('seed')})")
    g.add_argument("--allocator", default=None, metavar="|".join(ALLOCATORS),
                   help=f"coverage allocator (default {CoverageConfig.allocator})")
    g.add_argument("--realtime", nargs="?", type=float, const=1.0, default=None,
                   metavar="FACTOR", help="pace the world to the wall clock x FACTOR (1 when "
                   "not given) instead of lockstep (default: lockstep, as fast as it goes)")
    g.add_argument("--set", action="append", type=_override, default=[], metavar="FIELD=VALUE",
                   help="override one configuration field, e.g. sim.cmd_timeout_s=0.2; "
                   "repeatable (the fields, defaults and ranges: common/config.py)")


def mission_config_from_args(args: argparse.Namespace,
                             check: Callable[[MissionConfig], None] | None = None
                             ) -> MissionConfig:
    """Build and validate the configuration, then ``check`` it; raises ``ConfigError`` naming
    the bad field (and the scenario file first when the value came from it)."""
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
    cfg = load_config(args.config, overrides)
    if check is not None:
        try:
            check(cfg)
        except ConfigError as exc:
            raise in_file(exc, args.config, overrides) from None
    return cfg


__all__ = ["ConfigError", "Parser", "add_mission_arguments", "check_target",
           "mission_config_from_args", "start_process", "vec3"]
