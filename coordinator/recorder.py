"""``python -m coordinator.recorder``: writes every message of the mission's bus to an MCAP file.

Read-only: it subscribes to every key under ``sar/<mission>/`` and records payloads as they were
carried, valid or not (a hostile message is part of what happened). Each is stamped with the
world's sim time as last seen in a valid drone state from the world. The mission configuration
goes in as metadata (``mission``: ``name``, ``config`` JSON), so a recording is replayable on its
own. It runs until stopped (SIGINT/SIGTERM), then finishes the file and writes
``recorder_results.json`` (messages per key). Each message also carries the wall time it arrived
at [ns since the epoch, so that recordings and logs of several processes line up], from an
injected clock.
"""

from __future__ import annotations

import argparse
import json
import logging
import queue
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from common.bus import Bus, BusConfig, add_bus_arguments, bus_config_from_args
from common.cli import add_mission_arguments, start_process
from common.codec import DecodeError, decode
from common.config import MissionConfig
from common.files import write_json
from common.inbox import drain
from common.keys import Keys
from common.messages import DroneState
from common.process import EXIT_OK, EXIT_USAGE
from coordinator.recording import RecordingWriter

log = logging.getLogger("recorder")

RECORDER = "recorder"  # the process's name and liveliness role
RECORDING = "recording.mcap"
READY = "recorder: ready"  # logged once subscribed (the launcher waits for it)


def mission_metadata(cfg: MissionConfig) -> dict[str, dict[str, str]]:
    return {"mission": {"name": cfg.name, "config": json.dumps(asdict(cfg))}}


class Recorder:
    """Records the bus of one mission into ``path``, each message stamped by ``wall_ns`` (epoch
    ns) as it arrives; callbacks only stamp and enqueue."""

    def __init__(self, cfg: MissionConfig, bus: Bus, path: Path,
                 wall_ns: Callable[[], int] = time.time_ns) -> None:
        self.bus = bus
        self.cfg = cfg
        self.sim_time = 0.0
        self.writer = RecordingWriter(path, mission_metadata(cfg))
        self._inbox: queue.SimpleQueue[tuple[str, bytes, int]] = queue.SimpleQueue()
        self._states = {bus.keys.drone_state(d) for d in cfg.all_drone_ids}
        bus.subscribe_raw(bus.keys.everything,
                          lambda key, payload: self._inbox.put((key, payload, wall_ns())))
        self._token = bus.declare_token(RECORDER, RECORDER)

    def step(self, timeout: float) -> int:
        items = drain(self._inbox, timeout)
        for key, payload, wall_ns in items:
            if key in self._states:
                self._tick(payload)
            self.writer.write(key, payload, self.sim_time, wall_ns)
        return len(items)

    def _tick(self, payload: bytes) -> None:
        """Move the clock on to a valid world state's sim time (its frame's, within the
        mission's limit)."""
        try:
            state = decode(DroneState, payload)
        except DecodeError:
            return
        dt = 1.0 / self.cfg.sim.frame_hz
        if abs(state.sim_time - state.frame * dt) <= dt / 2 \
                and state.sim_time <= self.cfg.sim.max_sim_time_s + dt:
            self.sim_time = max(self.sim_time, state.sim_time)

    def run(self, stop: threading.Event) -> dict:
        log.info(READY)
        while not stop.is_set():
            self.step(0.1)
        time.sleep(0.2)  # what was in flight when the stop came
        while self.step(0.0):
            pass
        self.writer.close()
        counts = dict(sorted(self.writer.counts.items()))
        log.info("recorded %d messages on %d keys up to sim time %.2f s",
                 sum(counts.values()), len(counts), self.sim_time)
        return {"messages": sum(counts.values()), "per_key": counts,
                "sim_time_s": round(self.sim_time, 4)}


def run(cfg: MissionConfig, bus_cfg: BusConfig, stop: threading.Event, run_dir: Path) -> int:
    with Bus(bus_cfg, Keys(cfg.name), RECORDER) as bus:
        results = Recorder(cfg, bus, run_dir / RECORDING).run(stop)
    write_json(run_dir / "recorder_results.json", results)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m coordinator.recorder",
                                     description=__doc__.split("\n\n")[0])
    add_mission_arguments(parser)
    parser.add_argument("--run-dir", type=Path, required=True,
                        help=f"write {RECORDING} and recorder_results.json here")
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    started = start_process(RECORDER, args)
    if started is None:
        return EXIT_USAGE
    cfg, stop = started
    args.run_dir.mkdir(parents=True, exist_ok=True)
    return run(cfg, bus_config_from_args(args), stop, args.run_dir)


if __name__ == "__main__":
    sys.exit(main())
