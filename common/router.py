"""``python -m common.router``: a Zenoh router for a swarm whose processes run as clients.

With access control in its ``--zenoh-config`` (the secure layout) it logs every message it
refuses, and whom it refused: "... CertCommonName(d1) ... is unauthorized to Put (ingress) on
sar/<mission>/world/event". Zenoh logs every grant at the same level (about 170,000 lines, 49 MB,
for one default mission) to standard output; unless ``RUST_LOG`` is set, the router leaves
those out."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import threading

from common.bus import add_bus_arguments, bus_config_from_args, log_refusals, serve_router
from common.output_filter import filtered_output
from common.process import EXIT_OK, setup_logging, stop_on_signals

GRANTED = b" is authorized to "  # an access-control grant, first or cached ("unauthorized" is not)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m common.router", description=__doc__)
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    setup_logging("router")
    stop = threading.Event()
    stop_on_signals(stop)
    with contextlib.ExitStack() as stack:
        if "RUST_LOG" not in os.environ:
            stack.enter_context(filtered_output(1, lambda line: GRANTED not in line))
        log_refusals()
        serve_router(bus_config_from_args(args), stop)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
