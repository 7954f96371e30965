"""``python -m scripts.view3d --port 8765``: the mission live in Foxglove, a read-only process.

It listens to the mission like the dashboard (every drone's state and status, the map
updates, the mission status and events, the world's events), asks once for the map snapshot
so that it can join late, and serves what it hears as a 3D scene over the Foxglove WebSocket
protocol (``foxglove-sdk``): open ``ws://HOST:PORT`` in Foxglove (Open connection > Foxglove
WebSocket) with ``docs/foxglove_layout.json``. It publishes nothing on the bus and declares no
liveliness token, so it never slows the lockstep. It exits 0 ``--linger`` wall s after the
mission reached a final phase or the world stopped; SIGINT/SIGTERM end it (exit 130).
"""

from __future__ import annotations

import argparse
import logging
import queue
import sys
import threading

import foxglove

from common.bus import Bus, BusConfig, add_bus_arguments, bus_config_from_args
from common.cli import Parser, add_mission_arguments, port_number, start_process
from common.clock import WALL_CLOCK, Clock
from common.config import MissionConfig
from common.inbox import drain
from common.keys import Keys
from common.messages import EventKind, MapSnapshot, MissionPhase, MissionStatus, WorldEvent
from common.process import EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE
from scripts.view3d.publish import Publisher, ns
from scripts.view3d.scene import Scene
from scripts.view3d.sources import subscriptions
from world.forest import mission_forest

log = logging.getLogger("foxglove")
READY = "serving the Foxglove WebSocket protocol on"  # logged once the server listens
PERIOD_S = 0.05  # wall s between passes of the loop
SNAPSHOT_TIMEOUT_S = 1.0


def ended(msg: object) -> bool:
    """Whether ``msg`` says the mission is over."""
    if isinstance(msg, MissionStatus):
        return msg.phase in MissionPhase.__members__.values() and MissionPhase(msg.phase).final
    return isinstance(msg, WorldEvent) and msg.kind == EventKind.STOPPED


def run(cfg: MissionConfig, bus_cfg: BusConfig, stop: threading.Event, host: str, port: int,
        linger_s: float = 2.0, clock: Clock = WALL_CLOCK) -> int:
    """Serve mission ``cfg`` on ``host:port`` until ``linger_s`` wall s after its end
    (``EXIT_OK``) or until ``stop`` is set (``EXIT_INTERRUPTED``)."""
    inbox: queue.SimpleQueue[object] = queue.SimpleQueue()
    context = foxglove.Context()
    server = foxglove.start_server(name=f"sar-swarm {cfg.name}", host=host, port=port,
                                   capabilities=[foxglove.Capability.Time], context=context)
    scene = Scene(cfg)
    publisher = Publisher(scene, context, mission_forest(cfg).trees)
    log.info("%s ws://%s:%d", READY, host, server.port)
    over_at: float | None = None
    try:
        with Bus(bus_cfg, Keys(cfg.name), "foxglove") as bus:
            for key_expr, cls in subscriptions(bus.keys):
                bus.subscribe(key_expr, cls, lambda _key, msg: inbox.put(msg))
            snapshot = bus.query(bus.keys.map_snapshot, MapSnapshot, timeout=SNAPSHOT_TIMEOUT_S)
            if snapshot is not None:
                scene.map.load(snapshot)
                scene.map_version += 1
            while not stop.is_set():
                for msg in drain(inbox, PERIOD_S):
                    scene.on_message(msg)
                    publisher.emit()
                    if over_at is None and ended(msg):
                        over_at = clock()
                server.broadcast_time(ns(scene.sim_time))
                if over_at is not None and clock() - over_at >= linger_s:
                    return EXIT_OK
    finally:
        server.stop()
        log.info("sent %d messages on %d topics; %d messages did not fit the mission",
                 sum(publisher.counts.values()), len(publisher.counts), scene.invalid)
    return EXIT_INTERRUPTED


def main(argv: list[str] | None = None) -> int:
    parser = Parser(name="foxglove", prog="python -m scripts.view3d", description=__doc__,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    add_mission_arguments(parser)
    g = parser.add_argument_group("view")
    g.add_argument("--host", default="127.0.0.1",
                   help="address to serve on (default 127.0.0.1: this machine only)")
    g.add_argument("--port", type=port_number, default=8765,
                   help="WebSocket port (default 8765; 0: any free port)")
    g.add_argument("--linger", type=float, default=2.0, metavar="S",
                   help="wall s to keep serving after the mission ended (default 2)")
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    if args.linger < 0:
        parser.error("--linger must not be negative")
    started = start_process("foxglove", args)
    if started is None:
        return EXIT_USAGE
    cfg, stop = started
    return run(cfg, bus_config_from_args(args), stop, args.host, args.port, args.linger)


if __name__ == "__main__":
    sys.exit(main())
