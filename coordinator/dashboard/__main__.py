"""``python -m coordinator.dashboard``: the operator's live dashboard, a read-only process.

It listens to the mission (status, events, every drone's status and state, map updates, world
events, liveliness), asks once for the map snapshot so that it can join late, and draws the
view at ``--rate`` Hz on a terminal, or prints one status line every ``--plain-every`` wall s
when stdout is not one (or with ``--plain``). It exits 0 ``--linger`` wall s after the mission
reached a final phase or the world stopped, after a last frame or line; SIGINT/SIGTERM end it
cleanly (exit 130). It publishes nothing and declares no liveliness token.
"""

from __future__ import annotations

import argparse
import queue
import sys
import threading
from collections.abc import Callable
from typing import Protocol, TextIO

from rich.console import Console
from rich.live import Live

from common.bus import Bus, BusConfig, add_bus_arguments, bus_config_from_args
from common.cli import add_mission_arguments, start_process
from common.clock import WALL_CLOCK, Clock
from common.config import MissionConfig
from common.inbox import drain
from common.keys import AGENT_ROLE, Keys
from common.messages import (
    AgentStatus,
    DroneState,
    MapSnapshot,
    MapUpdate,
    MissionEvent,
    MissionStatus,
    WorldEvent,
)
from common.process import EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE
from coordinator.dashboard.state import PROCESS_ROLES, DashboardState
from coordinator.dashboard.view import render, status_line

SNAPSHOT_TIMEOUT_S = 1.0  # wall s to wait for the coordinator's map snapshot at start

# inbox items: ("msg", wall_s, key, message) or ("alive", wall_s, role, node_id, present)
Inbox = queue.SimpleQueue[tuple]


def listen(bus: Bus, inbox: Inbox, clock: Clock = WALL_CLOCK, drones: tuple[str, ...] = ()) -> None:
    """Subscribe to everything the dashboard shows; the callbacks only stamp (with ``clock``)
    and enqueue."""
    keys = bus.keys

    def sink(key: str, msg: object) -> None:
        inbox.put(("msg", clock(), key, msg))

    def presence(role: str) -> Callable[[str, bool], None]:
        return lambda node, up: inbox.put(("alive", clock(), role, node, up))

    for key_expr, cls in ((keys.mission_status, MissionStatus),
                          (keys.mission_event, MissionEvent),
                          (keys.all_drones("status"), AgentStatus),
                          (keys.all_drones("state"), DroneState),
                          (keys.map_update, MapUpdate),
                          (keys.world_event, WorldEvent)):
        bus.subscribe(key_expr, cls, sink)
    # watch_alive hands over only the node id: one watch per role keeps the role
    for role in (AGENT_ROLE, *PROCESS_ROLES):
        bus.watch_presence(role, drones if role == AGENT_ROLE else (role,), presence(role))


def ingest(state: DashboardState, items: list[tuple]) -> None:
    for item in items:
        if item[0] == "msg":
            state.on_message(item[2], item[3], item[1])
        else:
            state.on_alive(item[2], item[3], item[4], item[1])


class Screen(Protocol):
    """Where the state is shown: ``show`` is called every tick, ``close`` once at the end."""

    def show(self, state: DashboardState, now_wall_s: float) -> None: ...

    def close(self, state: DashboardState, now_wall_s: float) -> None: ...


class LiveScreen:
    """The full view, redrawn in place on a terminal."""

    def __init__(self, console: Console) -> None:
        self.console = console
        self.live = Live(console=console, auto_refresh=False, transient=False,
                         redirect_stdout=False, redirect_stderr=False)
        self.live.start()

    def _frame(self, state: DashboardState, now_wall_s: float) -> None:
        width, height = self.console.size
        self.live.update(render(state, now_wall_s, width, max(10, height - 1)), refresh=True)

    def show(self, state: DashboardState, now_wall_s: float) -> None:
        self._frame(state, now_wall_s)

    def close(self, state: DashboardState, now_wall_s: float) -> None:
        self._frame(state, now_wall_s)
        self.live.stop()


class PlainScreen:
    """One status line every ``every_s`` wall s."""

    def __init__(self, out: TextIO, every_s: float) -> None:
        self.out, self.every_s = out, every_s
        self.next_s: float | None = None

    def show(self, state: DashboardState, now_wall_s: float) -> None:
        if self.next_s is None or now_wall_s >= self.next_s:
            self.next_s = now_wall_s + self.every_s
            print(status_line(state, now_wall_s), file=self.out, flush=True)

    def close(self, state: DashboardState, now_wall_s: float) -> None:
        print(status_line(state, now_wall_s), file=self.out, flush=True)


def run(cfg: MissionConfig, bus_cfg: BusConfig, stop: threading.Event, rate_hz: float = 2.0,
        plain: bool = False, plain_every_s: float = 5.0, linger_s: float = 2.0,
        out: TextIO | None = None, clock: Clock = WALL_CLOCK) -> int:
    """Show mission ``cfg`` until ``linger_s`` wall s (of ``clock``) after its end
    (``EXIT_OK``) or until ``stop`` is set (``EXIT_INTERRUPTED``)."""
    out = out or sys.stdout
    state = DashboardState(cfg)
    inbox: Inbox = queue.SimpleQueue()
    period = 1.0 / rate_hz
    with Bus(bus_cfg, Keys(cfg.name), "dashboard") as bus:
        listen(bus, inbox, clock, cfg.all_drone_ids)
        snapshot = bus.query(bus.keys.map_snapshot, MapSnapshot, timeout=SNAPSHOT_TIMEOUT_S)
        if snapshot is not None:
            state.on_message(bus.keys.map_snapshot, snapshot, clock())
        screen: Screen = (PlainScreen(out, plain_every_s) if plain
                          else LiveScreen(Console(file=out)))
        outcome = EXIT_INTERRUPTED
        next_tick = clock()
        try:
            while not stop.is_set():
                ingest(state, drain(inbox, 0))
                state.bus_rejects = sum(bus.dropped.values())
                now = clock()
                if state.finished_wall_s is not None and now - state.finished_wall_s >= linger_s:
                    outcome = EXIT_OK
                    break
                screen.show(state, now)
                next_tick = max(next_tick + period, now)
                stop.wait(next_tick - clock())
        finally:
            ingest(state, drain(inbox, 0))
            screen.close(state, clock())
    return outcome


def positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0 < value < 1e6:
        raise argparse.ArgumentTypeError(f"{value} must be positive")
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m coordinator.dashboard",
                                     description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_mission_arguments(parser)
    g = parser.add_argument_group("dashboard")
    g.add_argument("--rate", type=positive, default=2.0, metavar="HZ",
                   help="redraws per wall second (default 2)")
    g.add_argument("--plain", action="store_true",
                   help="print status lines even on a terminal")
    g.add_argument("--plain-every", type=positive, default=5.0, metavar="S",
                   help="wall s between status lines in plain mode (default 5)")
    g.add_argument("--linger", type=float, default=2.0, metavar="S",
                   help="wall s to keep showing the mission after it ended (default 2)")
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    if args.linger < 0:
        parser.error("--linger must not be negative")
    started = start_process("dashboard", args)
    if started is None:
        return EXIT_USAGE
    cfg, stop = started
    plain = args.plain or not sys.stdout.isatty()
    return run(cfg, bus_config_from_args(args), stop, args.rate, plain, args.plain_every,
               args.linger)


if __name__ == "__main__":
    sys.exit(main())
