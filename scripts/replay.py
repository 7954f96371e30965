"""Replay a recorded mission onto the bus and make its figures again from what the bus carried.

Run through ``scripts/replay.sh RUN_DIR`` (``python -m scripts.replay``). Starts, as separate
processes on loopback, a recorder (into ``--out``, by default ``RUN_DIR/replay``), the dashboard
(unless ``--no-dashboard``) and the replayer, which feeds ``RUN_DIR/recording.mcap`` back at
``--speed`` under the mission name ``<name>-replay``. The replayer's publishers block rather
than drop (back-pressure, at any speed), and its session stays open until the replay's recording
holds every message it sent (closing it earlier would drop its transmit queue), or until the
recording stops growing for ``STALL_S``. The new recording is then read back and checked
against the source: every recorded message must have come back over the bus, on its key, with
its payload (``check_replay``); the ground coverage is made again from the replayed drone states
(``replay_report.json``, next to the figures) and must equal the run's own ``report.json``'s.

Exit status: 0 every message came back (and the coverage is the run's); 1 a process failed,
messages are missing (named per key on standard error, with where the replayed recording ends)
or the coverage differs from the run's report; 2 a bad option; 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import struct
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from mcap.opcode import Opcode
from mcap.stream_reader import MAGIC_SIZE

from common.bus_layout import Layout, bus_args, free_port
from common.files import write_json
from common.keys import Keys, valid_name
from common.process import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE
from common.supervisor import GRACE_S, Child, Supervisor, tail
from coordinator.recorder import READY, RECORDING
from coordinator.recording import Recording, read_recording
from coordinator.replay import SENT, moved
from scripts.analysis.figures import draw_coverage_time, draw_map_paths
from scripts.analysis.mission_log import (
    MissionLog,
    mission_config,
    read_log,
    replay_coverage,
    replayed_coverage_figures,
)
from world.coverage import GroundCoverage
from world.forest import Forest, mission_forest

ROOT = Path(__file__).resolve().parent.parent
STALL_S = 30.0  # wall s without a message recorded before the replay gives up on the rest
POLL_S = 0.2  # wall s between looks at the replay's recording
RECORD_HEADER = struct.Struct("<BQ")  # an MCAP record: opcode, length of what follows
COVERAGE_FIELDS = ("area_fraction", "free_area_m2", "seen_area_m2", "overlap_area_m2")
COVERAGE_TOL = 1e-9  # the same states give the same figures: any difference is a loss


@dataclass
class ReplayCheck:
    """What came back of a replay: of the ``expected`` messages of the source recording (those
    the replayer sends: its mission's keys), per key (the replay's) the ``missing`` ones (by
    payload: a message counts back only with its key and its payload) and the ``extra`` ones
    the replay's recording holds besides; where each recording ends [sim s]."""

    expected: int
    came_back: int
    missing: dict[str, int] = field(default_factory=dict)
    extra: dict[str, int] = field(default_factory=dict)
    source_end_s: float = 0.0
    replay_end_s: float = 0.0

    @property
    def complete(self) -> bool:
        return not self.missing

    def record(self) -> dict:
        return {"complete": self.complete, "expected": self.expected,
                "came_back": self.came_back, "missing": self.missing, "extra": self.extra,
                "source_end_s": round(self.source_end_s, 3),
                "replay_end_s": round(self.replay_end_s, 3)}

    def problem(self) -> str:
        """The missing messages in words ("" when none is)."""
        if self.complete:
            return ""
        lost = sum(self.missing.values())
        keys = ", ".join(f"{k} {n}" for k, n in sorted(self.missing.items(),
                                                        key=lambda kv: (-kv[1], kv[0])))
        return (f"{lost} of {self.expected} messages did not come back over the bus "
                f"({keys}); the replayed recording ends at {self.replay_end_s:.1f} s of "
                f"{self.source_end_s:.1f} s sim")


def check_replay(source: Recording, replayed: Recording, old: str, new: str) -> ReplayCheck:
    """Compare the replay's recording ``replayed`` (mission ``new``) with ``source`` (mission
    ``old``): every source message on a key of ``old`` must be in it, moved to ``new``, with
    the same payload, as often as in the source."""
    old_keys, new_keys = Keys(old), Keys(new)
    wanted: Counter[tuple[str, bytes]] = Counter()
    for m in source.messages:
        key = moved(m.key, old_keys, new_keys)
        if key is not None:
            wanted[(key, m.payload)] += 1
    got = Counter((m.key, m.payload) for m in replayed.messages)
    missing: Counter[str] = Counter()
    for (key, _), n in (wanted - got).items():
        missing[key] += n
    extra: Counter[str] = Counter()
    for (key, _), n in (got - wanted).items():
        extra[key] += n
    expected = sum(wanted.values())
    return ReplayCheck(expected, expected - sum(missing.values()), dict(sorted(missing.items())),
                       dict(sorted(extra.items())),
                       max((m.sim_time_s for m in source.messages), default=0.0),
                       max((m.sim_time_s for m in replayed.messages), default=0.0))


class RecordedCount:
    """How many messages a recording being written holds so far: reads on from where it last
    stopped, whole records only (the recorder writes unchunked and flushes record by record)."""

    def __init__(self, path: Path) -> None:
        self._path = path
        self._offset = MAGIC_SIZE
        self.messages = 0

    def update(self) -> int:
        """Count the message records written since the last call; return the total so far."""
        try:
            with self._path.open("rb") as f:
                f.seek(self._offset)
                data = f.read()
        except OSError:  # not created yet
            return self.messages
        at = 0
        while at + RECORD_HEADER.size <= len(data):
            opcode, length = RECORD_HEADER.unpack_from(data, at)
            end = at + RECORD_HEADER.size + length
            if end > len(data):
                break  # the record is still being written
            if opcode == Opcode.MESSAGE:
                self.messages += 1
            at = end
        self._offset += at
        return self.messages


def wait_sent(sup: Supervisor, replayer: Child) -> int | None:
    """Wait until ``replayer`` has logged that it sent every message (None), or exited first
    (its exit status)."""
    while not sup.wait_ready(replayer, SENT, timeout=1.0):
        if (code := replayer.poll()) is not None:
            return code
    return None


def wait_recorded(path: Path, expected: int, alive: Callable[[], bool],
                  stall_s: float = STALL_S, poll_s: float = POLL_S) -> int:
    """Wait until the recording at ``path`` holds ``expected`` messages, while ``alive()``
    (the processes the messages go through still run); give up when the recording has not
    grown for ``stall_s`` wall s. Return how many it holds."""
    count = RecordedCount(path)
    seen, since = -1, time.monotonic()
    while (n := count.update()) < expected and alive():
        if n != seen:
            seen, since = n, time.monotonic()
        elif time.monotonic() - since >= stall_s:
            break
        time.sleep(poll_s)
    return n


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="scripts/replay.sh", description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", type=Path, help="a run directory holding recording.mcap")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="sim seconds per wall second (default 1; 0: as fast as possible)")
    parser.add_argument("--out", type=Path, default=None,
                        help="where the replay's recording and report go (default RUN_DIR/replay)")
    parser.add_argument("--mission", default=None,
                        help="mission name of the replay (default <recorded name>-replay)")
    parser.add_argument("--no-dashboard", action="store_true", help="no live terminal view")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    source = args.run_dir / RECORDING
    if not source.is_file():
        print(f"replay: error: {source}: no such file (not a run directory?)", file=sys.stderr)
        return EXIT_USAGE
    if not args.speed >= 0:
        print(f"replay: error: --speed {args.speed}: must be 0 or more", file=sys.stderr)
        return EXIT_USAGE
    if args.mission is not None and not valid_name(args.mission):
        print(f"replay: error: --mission {args.mission!r}: letters, digits, '_' and '-' only",
              file=sys.stderr)
        return EXIT_USAGE
    recording = read_recording(source)
    try:
        cfg = mission_config(recording)
    except ValueError as exc:
        print(f"replay: error: {source}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    name = args.mission or f"{cfg.name[:57]}-replay"
    old_keys, new_keys = Keys(cfg.name), Keys(name)
    expected = sum(moved(m.key, old_keys, new_keys) is not None for m in recording.messages)
    out = args.out or args.run_dir / "replay"
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / "mission.json", asdict(replace(cfg, name=name)))
    except OSError as exc:
        print(f"replay: error: --out {out}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    mission = ["--scenario", str(out / "mission.json"), "--mission", name]
    port = free_port()
    py = [sys.executable, "-m"]
    children = [
        Child("recorder", "recorder", [*py, "coordinator.recorder", *mission, "--run-dir",
                                       str(out), *bus_args(Layout.PEER, port, hub=True)]),
        *([] if args.no_dashboard else [Child(
            "dashboard", "dashboard", [*py, "coordinator.dashboard", *mission,
                                       *bus_args(Layout.PEER, port, False)], foreground=True)]),
        Child("replay", "replay", [*py, "coordinator.replay", str(source), "--mission", name,
                                   "--speed", str(args.speed), "--wait-for", "recorder", "--hold",
                                   *bus_args(Layout.PEER, port, False)]),
    ]
    print(f"replay: {len(recording.messages)} messages of mission {cfg.name!r} from {source} "
          f"as {name!r}, into {out}", flush=True)
    sup = Supervisor(out, cwd=ROOT)

    def on_signal(_signum: int, _frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        for child in children:
            sup.start(child)
            if child.role == "recorder" and not sup.wait_ready(child, READY):
                print(f"replay: the recorder did not start; see {child.log}\n{tail(child.log)}",
                      file=sys.stderr)
                return EXIT_FAILED
        replayer, recorder = children[-1], children[0]
        code = wait_sent(sup, replayer)
        if code is None:  # every message handed to the bus; its session drains while open
            # the replayer's session stays open (closing it would drop its transmit queue)
            # until the recorder has written every message it sent, or stopped getting them
            wait_recorded(out / RECORDING, expected,
                          lambda: replayer.poll() is None and recorder.poll() is None)
            sup.stop(replayer)
            code = replayer.poll()
        if code != EXIT_OK:
            print(f"replay: the replayer failed (exit status {code}); see {replayer.log}\n"
                  f"{tail(replayer.log)}", file=sys.stderr)
            return EXIT_FAILED
        for role, wait_s in (("dashboard", GRACE_S), ("recorder", 0.0)):
            for child in children:
                if child.role == role:
                    sup.stop(child, wait_s)
    except KeyboardInterrupt:
        print("replay: interrupted; stopping every process", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        sup.stop_all()
    return write_replay_report(args.run_dir, out, recording)


def draw_replay_figures(out: Path, log: MissionLog, seen: GroundCoverage,
                        forest: Forest) -> list[str]:
    """Fig. 1 and coverage against time, from the replayed messages alone (and the forest)."""
    history = seen.history()
    drones = {d: history[d] for d in log.cfg.all_drone_ids}
    if log.map_states is None:
        raise ValueError("the replay's log was read without the map")
    figures = [
        draw_map_paths(out / "fig1_map_paths.png", log.map_states, log.cfg.map.resolution_m,
                       forest.trees, forest.persons, log.tracks(), cell_m=log.cfg.coverage.cell_m,
                       scanned_by=log.scanned_by(), unreachable=log.unreachable(),
                       rescuers=log.cfg.rescuer_ids, title="Shared map and flown paths (replay)"),
        draw_coverage_time(out / "coverage_time.png", history["t"], history["all"], drones,
                           free_area_m2=float(seen.free.sum()) * seen.cell_area)]
    return [f.name for f in figures]


def run_coverage(run_dir: Path) -> dict | None:
    """The ``COVERAGE_FIELDS`` of the run's own ``report.json`` (None without one)."""
    original = run_dir / "report.json"
    if not original.exists():
        return None
    coverage = json.loads(original.read_text()).get("coverage", {})
    return {f: coverage[f] for f in COVERAGE_FIELDS if f in coverage} or None


def coverage_differences(replayed: dict, run: dict) -> dict[str, tuple[float, float]]:
    """The coverage figures the replay's (``replayed``) and the run's report's (``run``) do
    not agree on: field -> (replay's, run's)."""
    return {f: (replayed[f], run[f]) for f in COVERAGE_FIELDS if f in replayed and f in run
            and not math.isclose(replayed[f], run[f], rel_tol=0.0, abs_tol=COVERAGE_TOL)}


def write_replay_report(run_dir: Path, out: Path, source: Recording) -> int:
    """Read the replay's own recording back, check it against ``source`` (``check_replay``)
    and its coverage against the run's ``report.json`` (when there is one);
    ``EXIT_FAILED``, said on standard error, when messages are missing or the coverage
    differs."""
    replayed = read_recording(out / RECORDING)
    log = read_log(replayed)
    check = check_replay(source, replayed, mission_config(source).name, log.cfg.name)
    forest = mission_forest(log.cfg)
    seen = replay_coverage(log, forest)
    coverage = replayed_coverage_figures(log, seen)
    was = run_coverage(run_dir)
    differs = coverage_differences(coverage, was) if was is not None else {}
    report = {"source": str(run_dir), "source_messages": len(source.messages),
              "replayed_messages": len(replayed.messages), "invalid_messages": log.invalid,
              "check": check.record(), "coverage": coverage, "run_coverage": was,
              "coverage_matches": None if was is None else not differs,
              "figures": draw_replay_figures(out, log, seen, forest)}
    write_json(out / "replay_report.json", report)
    line = (f"replay: {check.came_back} of {check.expected} messages came back over the "
            f"bus; coverage {100 * coverage['area_fraction']:.2f} %")
    if was is not None and "area_fraction" in was:
        line += f" (the run's report: {100 * was['area_fraction']:.2f} %)"
    print(f"{line}; report in {out / 'replay_report.json'}", flush=True)
    problems = [check.problem()] if not check.complete else []
    if differs:
        problems.append("the replay's coverage differs from the run's report: " + ", ".join(
            f"{f} {mine} against {theirs}" for f, (mine, theirs) in differs.items()))
    for problem in problems:
        print(f"replay: error: {problem}", file=sys.stderr, flush=True)
    return EXIT_FAILED if problems else EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
