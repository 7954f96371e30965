"""``python -m coordinator.replay RECORDING``: feeds a recorded mission back onto the bus.

Every recorded message is published again, in recorded order, on its key moved to the mission
named by ``--mission`` (the recorded one by default: mind a live mission of that name), paced
by its sim-time stamp: ``--speed`` sim seconds per wall second, 0 for as fast as the bus takes
them. With ``--wait-for ROLE`` it first waits until a process of that role (e.g. the recorder
of the replay) is on the bus. Payloads go out unchanged, valid or not, as they were carried.

Nothing is dropped on the way: the publishers block when the transmit queue is full (the bus's
reliable publishers), for as long as the receivers take (``BLOCK_WAIT_S``; zenoh's own limit,
5 s, would close the link and lose what is in flight when a loaded receiver stalls), so at any
speed the replayer goes no faster than the slowest subscriber. Closing a session drops what its
transmit queue still holds, so the replayer keeps its session open after the last message: with
``--hold`` until it is stopped (the caller stops it once the receiver has recorded everything,
as ``scripts/replay.py`` does), else for ``LINGER_S``.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
from dataclasses import replace
from pathlib import Path

from common.bus import Bus, BusConfig, Publisher, add_bus_arguments, bus_config_from_args
from common.clock import WALL_CLOCK, Clock
from common.keys import Keys, valid_name
from common.process import EXIT_FAILED, EXIT_OK, EXIT_USAGE, setup_logging, stop_on_signals
from coordinator.recording import Recorded, read_recording

log = logging.getLogger("replay")

WAIT_S = 20.0
LINGER_S = 3.0  # wall s the session stays open after the last message (0.5 s lost some)
BLOCK_WAIT_S = 3600.0  # wall s a put may block on a full transmit queue before zenoh gives up
SENT = "replay: sent every message"  # logged once the last message is handed to the bus
PROGRESS_EVERY = 10_000  # messages


def moved(key: str, old: Keys, new: Keys) -> str | None:
    """``key`` of mission ``old`` as the same key of mission ``new`` (None if not ``old``'s)."""
    if not key.startswith(old.prefix + "/"):
        return None
    return new.prefix + key[len(old.prefix):]


def replay(messages: list[Recorded], bus: Bus, old: Keys, speed: float,
           stop: threading.Event, clock: Clock = WALL_CLOCK) -> int:
    """Publish ``messages`` on ``bus`` (keys moved from ``old`` to the bus's mission) at
    ``speed`` sim s per wall s of ``clock``; return how many were sent."""
    pubs: dict[str, Publisher] = {}
    t0_sim = messages[0].sim_time_s if messages else 0.0
    t0_wall = clock()
    sent = 0
    for m in messages:
        if stop.is_set():
            break
        key = moved(m.key, old, bus.keys)
        if key is None:
            continue
        if speed > 0:
            ahead = (m.sim_time_s - t0_sim) / speed - (clock() - t0_wall)
            if ahead > 0 and stop.wait(ahead):
                break
        if key not in pubs:
            pubs[key] = bus.publisher(key, reliable=True)  # blocks, never drops
        pubs[key].put_raw(m.payload)
        sent += 1
        if sent % PROGRESS_EVERY == 0:
            log.info("replayed %d of %d messages (sim time %.1f s)", sent, len(messages),
                     m.sim_time_s)
    return sent


def wait_for(bus: Bus, role: str, stop: threading.Event, timeout: float = WAIT_S,
             clock: Clock = WALL_CLOCK) -> bool:
    """Whether a process of ``role`` came onto the bus within ``timeout`` wall s."""
    present = threading.Event()
    bus.watch_presence(role, (role,), lambda _id, up: present.set() if up else None)
    deadline = clock() + timeout
    while not present.is_set() and not stop.is_set() and clock() < deadline:
        present.wait(0.05)
    return present.is_set()


def run(recording: Path, mission: str | None, speed: float, bus_cfg: BusConfig,
        stop: threading.Event, wait_role: str | None = None, clock: Clock = WALL_CLOCK,
        hold: bool = False) -> int:
    rec = read_recording(recording)
    meta = rec.metadata.get("mission", {})
    if "name" not in meta or not valid_name(meta["name"]):
        log.error("%s: no mission name in the recording's metadata", recording)
        return EXIT_FAILED
    old = Keys(meta["name"])
    new = Keys(mission or meta["name"])
    log.info("%s: %d messages%s, mission %s as %s, speed %s", recording, len(rec.messages),
             "" if rec.complete else " (cut short)", old.mission, new.mission,
             speed or "as fast as possible")
    with Bus(replace(bus_cfg, block_wait_s=BLOCK_WAIT_S), new, "replay") as bus:
        if wait_role and not wait_for(bus, wait_role, stop, clock=clock):
            log.error("no %s on the bus after %.0f s", wait_role, WAIT_S)
            return EXIT_FAILED
        sent = replay(rec.messages, bus, old, speed, stop, clock)
        log.info("%s (%d)", SENT, sent)
        stop.wait(None if hold else LINGER_S)  # the queue drains while the session is open
    log.info("replayed %d messages", sent)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m coordinator.replay",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("recording", type=Path, help="an MCAP file written by the recorder")
    parser.add_argument("--mission", default=None, help="replay under this mission name")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="sim seconds per wall second (0: as fast as possible)")
    parser.add_argument("--wait-for", default=None, metavar="ROLE",
                        help="first wait for a process of this role on the bus")
    parser.add_argument("--hold", action="store_true",
                        help="after the last message keep the session open until stopped "
                             f"(default: for {LINGER_S:.0f} s)")
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    problems = []
    if not args.recording.is_file():
        problems.append(f"recording {args.recording}: no such file")
    if not args.speed >= 0:
        problems.append(f"--speed {args.speed}: must be 0 or more")
    if args.mission is not None and not valid_name(args.mission):
        problems.append(f"--mission {args.mission!r}: letters, digits, '_' and '-' only")
    if problems:
        print("replay: error: " + "; ".join(problems), file=sys.stderr)
        return EXIT_USAGE
    setup_logging("replay")
    stop = threading.Event()
    stop_on_signals(stop)
    return run(args.recording, args.mission, args.speed, bus_config_from_args(args), stop,
               args.wait_for, hold=args.hold)


if __name__ == "__main__":
    sys.exit(main())
