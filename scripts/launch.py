"""Start every process of a mission on this machine, watch them, stop them all cleanly.

Run through ``scripts/run_swarm.sh`` (``python -m scripts.launch``). The children, their logs
and ``<run-dir>/processes.json`` are ``common.supervisor``'s; which children a mission has and
how they are watched, ``scripts.mission``'s; ``report.json``, the figures and ``summary.md``,
``scripts.analysis.report``'s.

By default the mission is the cooperative scan: the coordinator splits the area among the
scouts, they scan it and come home, every process exits, and the launcher writes
``report.json`` and exits 0 only when the outcome is complete. With ``--goto`` each drone flies
to a point, holds and lands instead (no tasks). Any child failing stops the rest, named; on
SIGINT/SIGTERM every child is stopped (SIGTERM, then SIGKILL after a grace period).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import asdict
from datetime import datetime
from pathlib import Path

from common.bus_layout import LOOPBACK, Layout, free_port
from common.cli import (
    Parser,
    add_mission_arguments,
    check_target,
    mission_config_from_args,
    port_number,
    vec3,
)
from common.config import ConfigError, CoverageConfig, FlightConfig, MissionConfig, number
from common.files import write_json
from common.process import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_TIMEOUT,
    EXIT_USAGE,
)
from common.supervisor import GRACE_S, Child, Supervisor, tail
from scripts.mission import (
    MISSION_ROLES,
    TARGET_SPACING_M,
    VIEWER_ROLES,
    LauncherRecord,
    plan_children,
    watch,
    watch_mission,
)
from world.forest import mission_forest

ROOT = Path(__file__).resolve().parent.parent
PRELOAD_AFTER_S = 60.0  # wall s after the start: import the analysis even if the world is slow
RECORDER_DRAIN_S = 30.0  # wall s the recorder has, once stopped, to write what it holds
LINGER_S = 2.0  # wall s a router or recorder of --only outlasts this host's mission processes
FOXGLOVE_PORT = 8765  # the live view's WebSocket port when --foxglove names none
NAME = "run_swarm"  # every refusal is one line "run_swarm: error: ..." and exit status 2
EXIT_STATUS = f"""\
exit status:
  {EXIT_OK:<4} the mission is complete (--goto: every drone arrived and landed)
  {EXIT_FAILED:<4} a process failed (named, with the tail of its log) or the scan ended
       incomplete; report.json says why
  {EXIT_USAGE:<4} a bad option or configuration value: "{NAME}: error: ..." names it
  {EXIT_TIMEOUT:<4} --goto: a drone's flight passed its sim-time limit (--time-limit)
  {EXIT_INTERRUPTED:<4} interrupted (SIGINT or SIGTERM); every process started is stopped

examples:
  scripts/run_swarm.sh --drones 2 --set forest.width_m=20 --set forest.height_m=20
  scripts/run_swarm.sh --goto 5,5,2 --drones 1 --time-limit 30
  scripts/run_swarm.sh --scenario scenario.toml --no-dashboard
"""


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = Parser(
        name=NAME, prog="scripts/run_swarm.sh", epilog=EXIT_STATUS,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run a mission: the world, the coordinator and every drone agent as\n"
                    "separate processes. By default the scouts scan the whole area together\n"
                    "and the rescue drone serves the persons they find.")
    add_mission_arguments(parser)
    parser.add_argument("--goto", type=vec3, default=None, metavar="X,Y,Z",
                        help="instead of the scan, each drone takes off, flies there (drone i "
                             f"shifted by {number(TARGET_SPACING_M)} m x i along x), holds and "
                             "lands (default: the scan)")
    parser.add_argument("--time-limit", type=float, default=None, metavar="SECONDS",
                        help="--goto only: sim seconds a drone's flight may take before it "
                             f"counts as failed, exit {EXIT_TIMEOUT} (default "
                             f"{number(FlightConfig.time_limit_s)}; the scan's limit is "
                             "coverage.time_limit_s, default "
                             f"{number(CoverageConfig.time_limit_s)})")
    parser.add_argument("--layout", choices=[v.value for v in Layout], default=Layout.PEER.value,
                        help="Zenoh layout on loopback (default: peer; see README)")
    parser.add_argument("--secure", action="store_const", dest="layout",
                        const=Layout.SECURE.value,
                        help="the same as --layout secure: a router over mutual TLS with access "
                             "control, a certificate per process in RUN_DIR/pki (see README)")
    parser.add_argument("--only", type=roles, default=None, metavar="ROLE[,ROLE...]",
                        help="start only these of the mission's processes on this host ("
                             f"{', '.join(ROLES)}), with --pki: one command per host of a "
                             "swarm over several (see README, \"Across hosts\"; default: "
                             "every process)")
    parser.add_argument("--pki", type=Path, default=None, metavar="DIR",
                        help="the secure layout with the certificates and Zenoh files of DIR, "
                             "made once for every host by `python -m scripts.secure` "
                             "(default: made in RUN_DIR/pki for this host alone)")
    parser.add_argument("--gui", action="store_true",
                        help="open PyBullet's 3D window (needs a display; default: none)")
    parser.add_argument("--run-dir", type=Path, default=None, metavar="DIR",
                        help="where logs and results go (default: runs/<time>-<mission>)")
    parser.add_argument("--no-figures", action="store_true",
                        help="write report.json only, not the figures and summary.md "
                             "(scripts/plot_run.py RUN_DIR draws them later; default: all)")
    parser.add_argument("--foxglove", type=port_number, nargs="?", const=FOXGLOVE_PORT,
                        default=None, metavar="PORT",
                        help="serve the mission live to Foxglove on ws://127.0.0.1:PORT "
                             f"(default port {FOXGLOVE_PORT}; see README; default: no live "
                             "view)")
    parser.add_argument("--no-dashboard", action="store_true",
                        help="no live terminal view; plain progress lines only (default: the "
                             "dashboard)")
    return parser.parse_args(argv)


ROLES = ("router", "recorder", "world", "coordinator", "agents", "foxglove", "dashboard")


def roles(text: str) -> frozenset[str]:
    """``--only``'s roles: a comma-separated subset of ``ROLES`` (``agents``: every agent)."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    bad = [n for n in names if n not in ROLES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"expected roles out of {', '.join(ROLES)}, got "
                                         f"{text!r}")
    return frozenset("agent" if n == "agents" else n for n in names)


def pki_files(directory: Path, identities: list[str]) -> dict[str, Path] | str:
    """The Zenoh file of each identity in ``directory`` (``python -m scripts.secure``'s),
    or why it cannot serve."""
    files = {name: directory / f"{name}.json5" for name in identities}
    missing = [name for name, path in files.items() if not path.is_file()]
    if missing:
        return (f"--pki {directory}: no Zenoh file for {', '.join(missing)} (make the "
                "directory with `python -m scripts.secure` for this mission)")
    return files


def refuse(message: str) -> int:
    """Say why the options cannot run, the one way every refusal is said; ``EXIT_USAGE``."""
    print(f"{NAME}: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def mission_argv(args: argparse.Namespace) -> list[str]:
    """The mission flags forwarded unchanged to every child."""
    out: list[str] = []
    for flag, value in (("--mission", args.mission), ("--config", args.config),
                        ("--drones", args.drones), ("--seed", args.seed),
                        ("--allocator", args.allocator)):
        if value is not None:
            out += [flag, str(value)]
    if args.realtime is not None:
        out += ["--realtime", str(args.realtime)]
    for key, value in args.set:
        out += ["--set", f"{key}={json.dumps(value)}"]
    return out


def configure(args: argparse.Namespace) -> tuple[MissionConfig, Path] | int:
    """The mission's configuration and its run directory, made and holding ``mission.json``;
    ``EXIT_USAGE``, said on standard error, for a bad option or value."""
    if args.only is not None and args.pki is None:
        return refuse("--only: only with --pki (a swarm over several hosts meets at its "
                      "router; `python -m scripts.secure` makes the directory)")
    if args.time_limit is not None and args.goto is None:
        return refuse("--time-limit: only with --goto (the scan's limit is "
                      "coverage.time_limit_s: --set coverage.time_limit_s=SECONDS)")
    if args.time_limit is not None:  # a field override like any other, for every child too
        args.set.append(("flight.time_limit_s", args.time_limit))
    if args.goto is not None:  # a goto flight has no rescue drone
        args.set.append(("rescuers", 0))

    def check(cfg: MissionConfig) -> None:
        if args.goto is not None:
            check_target(cfg, args.goto, cfg.drones, TARGET_SPACING_M)
        mission_forest(cfg)  # a forest too dense to grow is refused here, not by the world

    try:
        cfg = mission_config_from_args(args, check)
    except ConfigError as exc:
        return refuse(str(exc))
    if args.gui and sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                              or os.environ.get("WAYLAND_DISPLAY")):
        return refuse("--gui: no display here (DISPLAY is not set)")
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir: Path = args.run_dir or ROOT / "runs" / f"{stamp}-{cfg.name}"
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        write_json(run_dir / "mission.json", asdict(cfg))  # the whole configuration, as run
    except OSError as exc:
        return refuse(f"--run-dir {run_dir}: {exc.strerror or exc}")
    return cfg, run_dir


def preload_analysis(run_dir: Path, over: threading.Event) -> threading.Thread:
    """Import what writes the report and the figures (matplotlib, scipy: seconds of CPU) on a
    thread once the world flies (its log says it started; at the latest after
    ``PRELOAD_AFTER_S``), while the launcher only watches, rather than after the mission, when
    it would add its import time to the launcher's; nothing once the mission is ``over``."""
    world_log = run_dir / "world.log"

    def load() -> None:
        deadline = time.monotonic() + PRELOAD_AFTER_S
        while time.monotonic() < deadline:
            if over.wait(0.2):
                return
            with contextlib.suppress(OSError):
                if "event started" in world_log.read_text(errors="replace"):
                    break
        importlib.import_module("scripts.analysis.report")

    thread = threading.Thread(target=load, name="preload-analysis", daemon=True)
    thread.start()
    return thread


def stop_recorder(sup: Supervisor, recorder: Child, record: LauncherRecord | None = None
                  ) -> None:
    """SIGTERM the recorder and give it ``RECORDER_DRAIN_S`` to write what it still holds and
    close the recording: on a loaded machine it lags behind the mission by seconds, and killed
    after the supervisor's grace the recording would end without its summary. A recorder
    still writing then is stopped, and that goes into ``record`` (``launcher.json``)."""
    if recorder.proc is not None and recorder.proc.poll() is None:
        recorder.proc.send_signal(signal.SIGTERM)
        with contextlib.suppress(subprocess.TimeoutExpired):
            recorder.proc.wait(RECORDER_DRAIN_S)
        if recorder.proc.poll() is None:
            print(f"launcher: the recorder did not finish writing in {RECORDER_DRAIN_S:g} s; "
                  "stopping it", file=sys.stderr)
            sup.stop(recorder)
            if record is not None:
                record.add(recorder, "stopped", f"it had not finished writing "
                                                f"{RECORDER_DRAIN_S:g} s after the mission",
                           recorder.poll())
    sup.stop(recorder)


def run(args: argparse.Namespace, cfg: MissionConfig, sup: Supervisor) -> int:
    """Start the mission's children, watch them and stop them all (SIGINT and SIGTERM stop
    them too); the launcher's exit status so far."""
    from coordinator.recorder import READY as RECORDER_READY  # zenoh: a second to import
    interrupted: list[int] = []

    def on_signal(signum: int, _frame: object) -> None:
        interrupted.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        layout, port = Layout(args.layout), free_port()
        files = None
        if args.pki is not None:
            layout = Layout.SECURE
            from common.keys import Keys
            from scripts.secure.acl import grants
            from scripts.secure.pki import ROUTER
            identities = [ROUTER, *grants(Keys(cfg.name), cfg.all_drone_ids)]
            found = pki_files(args.pki, identities)
            if isinstance(found, str):
                return refuse(found)
            files = found
        elif layout is Layout.SECURE:
            from scripts.secure.setup import PKI_DIR, secure_files
            files = secure_files(sup.run_dir / PKI_DIR, cfg, LOOPBACK, port)
        children = plan_children(cfg, mission_argv(args), args.goto, layout, port, args.gui,
                                 sup.run_dir, dashboard=not args.no_dashboard,
                                 foxglove_port=args.foxglove, zenoh_files=files)
        if args.only is not None:
            children = [c for c in children if c.role in args.only]
        for child in children:
            sup.start(child)
            if child.role == "recorder" and not sup.wait_ready(child, RECORDER_READY):
                print(f"launcher: the recorder did not start; see {child.log}\n"
                      f"{tail(child.log)}", file=sys.stderr)
                return EXIT_FAILED
        print("launcher: started " + ", ".join(f"{c.name} ({c.proc.pid})" for c in children
                                               if c.proc), flush=True)
        record = LauncherRecord(sup.run_dir)  # launcher.json: what the launcher had to do
        if not any(c.role in MISSION_ROLES for c in children):  # e.g. the router's host
            print("launcher: no mission process on this host: serving until interrupted",
                  flush=True)
            signal.pause()
        code = (watch(children) if args.goto
                else watch_mission(sup, children, echo=args.no_dashboard, record=record))
        if args.only is not None and any(c.role in ("router", "recorder") for c in children):
            # the other hosts' processes end about when this one's do: the router carries,
            # the recorder records, what they send last
            print(f"launcher: this host's mission processes are done; the router and the "
                  f"recorder stay {LINGER_S:g} s for the other hosts'", flush=True)
            time.sleep(LINGER_S)
        for child in children:
            if child.role in VIEWER_ROLES:
                sup.stop(child, GRACE_S)  # it ends by itself once it saw the end
        for child in children:
            if child.role == "recorder":
                stop_recorder(sup, child, record)
    except KeyboardInterrupt:
        print(f"launcher: {signal.Signals(interrupted[0]).name if interrupted else 'interrupt'}"
              "; stopping every process", file=sys.stderr)
        code = EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        sup.stop_all()
    return code


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    configured = configure(args)
    if isinstance(configured, int):
        return configured
    cfg, run_dir = configured
    what = f"goto {args.goto}" if args.goto else f"scan with the {cfg.coverage.allocator} allocator"
    print(f"launcher: mission {cfg.name!r}, {cfg.drones} drone(s), {what}, "
          f"run directory {run_dir}", flush=True)
    sup = Supervisor(run_dir, cwd=ROOT)
    wall0 = time.monotonic()
    over = threading.Event()
    preload = preload_analysis(run_dir, over)
    try:
        code = run(args, cfg, sup)
    finally:
        over.set()
        preload.join()
    from scripts.analysis.report import (
        write_aborted_report,
        write_figures_and_summary,
        write_report,
    )
    if sup.failure and args.goto is None:
        write_aborted_report(run_dir, sup.failure, time.monotonic() - wall0)
    if code != EXIT_OK:
        return code
    if args.only is not None:  # a part of the mission: its report needs every host's part
        print(f"launcher: this host's part of the mission is over; gather every host's run "
              f"directory into one and write the report there: python -m scripts.gather_runs "
              f"OUT {run_dir} ...", flush=True)
        return EXIT_OK
    report = write_report(run_dir, time.monotonic() - wall0)
    if report is not None and not args.no_figures:
        write_figures_and_summary(run_dir, report)
    outcome = report.get("outcome", "complete") if report else "unknown"
    if args.goto is None and outcome != "complete":
        print(f"launcher: mission {outcome}: {report.get('reason', '') if report else ''}",
              file=sys.stderr)
        return EXIT_FAILED
    print(f"launcher: mission {report.get('verdict', outcome) if report else outcome}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
