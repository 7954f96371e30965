"""``python -m scripts.secure --router HOST:PORT --out DIR [mission options]``: the secure
layout's certificates and Zenoh files for a mission whose router listens on HOST:PORT, made
once and copied (same path) to every host; then the commands each host runs.

Exit 0, or 2 for a bad option or configuration value (named).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from common.cli import Parser, add_mission_arguments, mission_config_from_args
from common.config import ConfigError
from common.process import EXIT_OK, EXIT_USAGE
from scripts.secure.setup import secure_files

NAME = "secure"


def host_port(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return host, int(port)


def commands(files: dict[str, Path], mission_args: list[str], run_dir: str) -> list[str]:
    """One line per process: what to type on the host it runs on."""
    into = f"--run-dir {run_dir}"
    flags = " ".join(mission_args)

    def client(identity: str) -> str:
        return f"--mode client --zenoh-config {files[identity]}"

    out = [f"python -m common.router --zenoh-config {files['router']}",
           f"python -m coordinator.recorder {flags} {into} {client('recorder')}",
           f"python -m world {flags} {into} {client('world')}",
           f"python -m coordinator {flags} {into} {client('coordinator')}"]
    out += [f"python -m agents --id {d} {flags} {into} {client(d)}" for d in files
            if d not in ("router", "world", "coordinator", "recorder", "dashboard", "foxglove")]
    out.append(f"python -m coordinator.dashboard {flags} {client('dashboard')}")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = Parser(name=NAME, prog="python -m scripts.secure",
                    description=__doc__.splitlines()[0])
    parser.add_argument("--router", type=host_port, required=True, metavar="HOST:PORT",
                        help="where the router listens (its certificate names HOST)")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR",
                        help="the directory to write (mode 0700; copy it to every host)")
    add_mission_arguments(parser)
    args = parser.parse_args(argv)
    try:
        cfg = mission_config_from_args(args)
    except ConfigError as exc:
        print(f"{NAME}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    host, port = args.router
    files = secure_files(args.out.resolve(), cfg, host, port)
    mission = ["--mission", cfg.name, *(argv_tail(args))]
    print(f"{NAME}: certificates and Zenoh files for mission {cfg.name!r} in {args.out}; on "
          "each host, from the project's directory (the router's host first):")
    for line in commands(files, mission, "runs/" + cfg.name):
        print(f"    {line}")
    return EXIT_OK


def argv_tail(args: argparse.Namespace) -> list[str]:
    """The mission options given, as every process must get them."""
    out: list[str] = []
    for flag, value in (("--config", args.config), ("--drones", args.drones),
                        ("--seed", args.seed), ("--allocator", args.allocator)):
        if value is not None:
            out += [flag, str(value)]
    for key, value in args.set:
        out += ["--set", f"{key}={json.dumps(value)}"]
    return out


if __name__ == "__main__":
    sys.exit(main())
