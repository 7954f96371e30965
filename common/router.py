"""``python -m common.router``: a Zenoh router for a swarm whose processes run as clients.

With access control in its ``--zenoh-config`` (the secure layout) it logs every message it
refuses, and whom it refused: "... CertCommonName(d1) ... is unauthorized to Put (ingress) on
sar/<mission>/world/event"."""

from __future__ import annotations

import argparse
import sys
import threading

from common.bus import add_bus_arguments, bus_config_from_args, log_refusals, serve_router
from common.process import EXIT_OK, setup_logging, stop_on_signals


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m common.router", description=__doc__)
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    setup_logging("router")
    log_refusals()
    stop = threading.Event()
    stop_on_signals(stop)
    serve_router(bus_config_from_args(args), stop)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
