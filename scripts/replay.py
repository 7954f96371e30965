"""Replay a recorded mission onto the bus and make its figures again from what the bus carried.

Run through ``scripts/replay.sh RUN_DIR`` (``python -m scripts.replay``). Starts, as separate
processes on loopback, a recorder (into ``--out``, by default ``RUN_DIR/replay``), the dashboard
(unless ``--no-dashboard``) and the replayer, which feeds ``RUN_DIR/recording.mcap`` back at
``--speed`` under the mission name ``<name>-replay``. When it is done, the new recording is read
back: the ground coverage is made again from the replayed drone states (``replay_report.json``,
next to the figures), to compare with the run's own ``report.json``.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from dataclasses import asdict, replace
from pathlib import Path

from common.bus_layout import Layout, bus_args, free_port
from common.files import write_json
from common.keys import valid_name
from common.process import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE
from common.supervisor import GRACE_S, Child, Supervisor, tail
from coordinator.recorder import READY, RECORDING
from coordinator.recording import read_recording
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
                                   "--speed", str(args.speed), "--wait-for", "recorder",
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
        replayer = children[-1]
        code = replayer.proc.wait()  # type: ignore[union-attr]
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
    return write_replay_report(args.run_dir, out, len(recording.messages))


def draw_replay_figures(out: Path, log: MissionLog, seen: GroundCoverage,
                        forest: Forest) -> list[str]:
    """Fig. 1 and coverage against time, from the replayed messages alone (and the forest)."""
    history = seen.history()
    drones = {d: history[d] for d in log.cfg.all_drone_ids}
    figures = [
        draw_map_paths(out / "fig1_map_paths.png", log.map_states, log.cfg.map.resolution_m,
                       forest.trees, forest.persons, log.tracks(), cell_m=log.cfg.coverage.cell_m,
                       rescuers=log.cfg.rescuer_ids, title="Shared map and flown paths (replay)"),
        draw_coverage_time(out / "coverage_time.png", history["t"], history["all"], drones,
                           free_area_m2=float(seen.free.sum()) * seen.cell_area)]
    return [f.name for f in figures]


def write_replay_report(run_dir: Path, out: Path, source_messages: int) -> int:
    """Read the replay's own recording back and judge the coverage it shows."""
    replayed = read_recording(out / RECORDING)
    log = read_log(replayed)
    forest = mission_forest(log.cfg)
    seen = replay_coverage(log, forest)
    coverage = replayed_coverage_figures(log, seen)
    report = {"source": str(run_dir), "source_messages": source_messages,
              "replayed_messages": len(replayed.messages), "invalid_messages": log.invalid,
              "coverage": coverage, "figures": draw_replay_figures(out, log, seen, forest)}
    write_json(out / "replay_report.json", report)
    line = (f"replay: {len(replayed.messages)} of {source_messages} messages came back over the "
            f"bus; coverage {100 * coverage['area_fraction']:.2f} %")
    original = run_dir / "report.json"
    if original.exists():
        was = json.loads(original.read_text()).get("coverage", {}).get("area_fraction")
        if was is not None:
            line += f" (the run's report: {100 * was:.2f} %)"
    print(f"{line}; report in {out / 'replay_report.json'}", flush=True)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
