"""Start every process of a mission on this machine, watch them, stop them all cleanly.

Run through ``scripts/run_swarm.sh``. Children are separate commands (never forked after a
Zenoh session is open: this launcher opens none). Their output goes to ``<run-dir>/<name>.log``;
``<run-dir>/processes.json`` lists role, id and pid of each.

By default the mission is the cooperative scan: the coordinator splits the area among the
scouts, they scan it and come home, every process exits, and the launcher writes
``report.json`` and exits 0 only when the outcome is complete. With ``--goto`` each drone flies
to a point, holds and lands instead (no tasks). Any child failing stops the rest, named; on
SIGINT/SIGTERM every child is stopped (SIGTERM, then SIGKILL after a grace period).
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from datetime import datetime
from enum import StrEnum
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from common.cli import (  # noqa: E402
    add_mission_arguments,
    check_target,
    mission_config_from_args,
    vec3,
)
from common.config import ConfigError, MissionConfig  # noqa: E402
from common.files import write_json  # noqa: E402
from common.messages import MissionPhase  # noqa: E402
from common.process import (  # noqa: E402
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_PEER_LOST,
    EXIT_TIMEOUT,
    EXIT_USAGE,
)
from coordinator.recorder import READY as RECORDER_READY  # noqa: E402
from coordinator.recorder import RECORDING  # noqa: E402
from coordinator.recording import read_recording  # noqa: E402
from scripts.analysis.evaluation import evaluate_run  # noqa: E402
from scripts.analysis.figures import write_figures  # noqa: E402
from scripts.analysis.mission_log import read_log  # noqa: E402
from scripts.analysis.summary import write_summary  # noqa: E402

GRACE_S = 5.0
TARGET_SPACING_M = 0.5  # drone i flies to --goto + (i * spacing, 0, 0)
EXIT_MEANING = {EXIT_USAGE: "bad usage or configuration", EXIT_TIMEOUT: "sim-time limit reached",
                4: "lost the world", 5: "target unreachable", 130: "interrupted", -9: "killed",
                -15: "terminated"}


class Layout(StrEnum):
    """How the processes join one Zenoh network on loopback (see README, "Bus layout")."""

    PEER = "peer"  # every process a peer that also listens; gossip links them all directly
    ROUTER = "router"  # a router process, every other process its client


MISSION_ROLES = ("world", "coordinator", "agent")  # the others serve or watch the mission
MAX_RESTARTS = 3  # of a coordinator that died, each from its journal
READY_TIMEOUT_S = 20.0


@dataclass
class Child:
    role: str
    id: str
    argv: list[str]
    proc: subprocess.Popen | None = field(default=None, repr=False)
    log: Path | None = None
    foreground: bool = False  # its standard output is the launcher's (the dashboard)

    @property
    def name(self) -> str:
        return self.role if self.role == self.id else f"{self.role}-{self.id}"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def bus_args(layout: Layout, port: int, hub: bool) -> list[str]:
    """Zenoh flags of one process: the hub listens on ``port``, the others join it."""
    endpoint = f"tcp/127.0.0.1:{port}"
    if layout is Layout.ROUTER:
        return ["--mode", "client", "--connect", endpoint]
    if hub:
        return ["--listen", endpoint]
    return ["--listen", "tcp/127.0.0.1:0", "--connect", endpoint]


def plan_children(cfg: MissionConfig, mission_args: list[str],
                  goto: tuple[float, float, float] | None, layout: Layout, port: int,
                  gui: bool = False, run_dir: Path | None = None,
                  dashboard: bool = False) -> list[Child]:
    """The processes of one mission, in start order (``goto`` None: the coverage mission).
    With a run directory the recorder comes first (in the peer layout it is the hub the others
    join, so that it hears the mission from its first message); the dashboard comes last."""
    into = ["--run-dir", str(run_dir)] if run_dir else []
    py = [sys.executable, "-m"]
    children = []
    if layout is Layout.ROUTER:
        children.append(Child("router", "router", [*py, "common.router", "--listen",
                                                    f"tcp/127.0.0.1:{port}"]))
    if run_dir is not None:
        children.append(Child("recorder", "recorder", [
            *py, "coordinator.recorder", *mission_args, *into,
            *bus_args(layout, port, hub=True)]))
    children.append(Child("world", "world", [*py, "world", *mission_args,
                                             *(["--gui"] if gui else []), *into,
                                             *bus_args(layout, port, hub=run_dir is None)]))
    children.append(Child("coordinator", "coordinator", [
        *py, "coordinator", *mission_args, *into, *(["--no-dispatch"] if goto else []),
        *bus_args(layout, port, False)]))
    for i, drone in enumerate(cfg.drone_ids if goto else cfg.all_drone_ids):
        flight = []
        if goto is not None:
            flight = ["--goto", f"{goto[0] + TARGET_SPACING_M * i},{goto[1]},{goto[2]}"]
        children.append(Child("agent", drone, [*py, "agents", "--id", drone, *flight,
                                               *mission_args, *into,
                                               *bus_args(layout, port, False)]))
    if dashboard:
        children.append(Child("dashboard", "dashboard", [
            *py, "coordinator.dashboard", *mission_args, *bus_args(layout, port, False)],
            foreground=True))
    return children


def _die_with_parent() -> None:
    """In the child, before exec: get SIGTERM if the launcher dies (Linux)."""
    with contextlib.suppress(OSError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


class Supervisor:
    """Starts children, reports their fate, and stops them all."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = run_dir
        self.children: list[Child] = []
        self.stopping = False
        self.failure = ""  # why the mission was cut short, in words

    def start(self, child: Child, log_name: str | None = None) -> None:
        child.log = self.run_dir / f"{log_name or child.name}.log"
        with child.log.open("wb") as out:
            child.proc = subprocess.Popen(child.argv, stdout=None if child.foreground else out,
                                          stderr=out if child.foreground else subprocess.STDOUT,
                                          stdin=subprocess.DEVNULL, cwd=ROOT,
                                          preexec_fn=_die_with_parent)
        self.children.append(child)
        self._write_manifest()

    def wait_ready(self, child: Child, line: str, timeout: float = READY_TIMEOUT_S) -> bool:
        """Wait until ``child`` has logged ``line`` (False if it exits or the time is up)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if child.log and line in child.log.read_text(errors="replace"):
                return True
            if child.proc and child.proc.poll() is not None:
                return False
            time.sleep(0.05)
        return False

    def stop(self, child: Child, wait_s: float = 0.0) -> None:
        """Let ``child`` end by itself for ``wait_s``, then SIGTERM it (SIGKILL after grace)."""
        if child.proc is None:
            return
        with contextlib.suppress(subprocess.TimeoutExpired):
            child.proc.wait(wait_s)
        if child.proc.poll() is None:
            child.proc.send_signal(signal.SIGTERM)
            try:
                child.proc.wait(GRACE_S)
            except subprocess.TimeoutExpired:
                child.proc.kill()
                child.proc.wait()

    def _write_manifest(self) -> None:
        rows = [{"role": c.role, "id": c.id, "pid": c.proc.pid if c.proc else None,
                 "log": str(c.log), "argv": c.argv} for c in self.children]
        tmp = self.run_dir / "processes.json.tmp"
        tmp.write_text(json.dumps(rows, indent=2))
        tmp.replace(self.run_dir / "processes.json")

    def stop_all(self) -> None:
        """SIGTERM every running child, wait up to ``GRACE_S``, SIGKILL what is left."""
        self.stopping = True
        alive = [c for c in self.children if c.proc and c.proc.poll() is None]
        for wave in ([c for c in alive if c.role not in ("recorder", "router")],
                     [c for c in alive if c.role in ("recorder", "router")]):
            self._terminate(wave)  # the recorder last: it hears the others' last words

    def _terminate(self, alive: list[Child]) -> None:
        for c in reversed(alive):
            c.proc.send_signal(signal.SIGTERM)  # type: ignore[union-attr]
        deadline = time.monotonic() + GRACE_S
        for c in alive:
            try:
                c.proc.wait(max(0.0, deadline - time.monotonic()))  # type: ignore[union-attr]
            except subprocess.TimeoutExpired:
                print(f"launcher: {c.name} did not stop in {GRACE_S:.0f} s; killing it",
                      file=sys.stderr)
                c.proc.kill()  # type: ignore[union-attr]
                c.proc.wait()  # type: ignore[union-attr]


def describe_exit(code: int) -> str:
    meaning = EXIT_MEANING.get(code)
    return f"exit status {code}" + (f" ({meaning})" if meaning else "")


def tail(path: Path | None, lines: int = 15) -> str:
    if path is None or not path.exists():
        return ""
    text = path.read_text(errors="replace").splitlines()[-lines:]
    return "\n".join("    " + line for line in text)


class Progress:
    """Echoes the coordinator's progress lines from its log."""

    def __init__(self, log: Path | None) -> None:
        self.log, self.offset = log, 0

    def poll(self) -> None:
        if self.log is None or not self.log.exists():
            return
        with self.log.open("rb") as f:
            f.seek(self.offset)
            chunk = f.read()
        end = chunk.rfind(b"\n") + 1
        self.offset += end
        for line in chunk[:end].decode(errors="replace").splitlines():
            if "progress: " in line:
                print("launcher: " + line.split("progress: ", 1)[1], flush=True)


def watch_mission(sup: Supervisor, children: list[Child], echo: bool = True) -> int:
    """Wait until every mission child (world, coordinator, agents) has exited; ``echo`` repeats
    the coordinator's progress lines. A coordinator that dies is restarted from its journal
    (while the world runs); a world, coordinator or router that fails stops the watch, named;
    an agent that dies is named and the mission goes on without it (the coordinator hands its
    cells to the others; the outcome decides the exit status), and so does a recorder (its
    recording stays readable up to its death) or a dashboard that stops."""
    progress = Progress(next((c.log for c in children if c.role == "coordinator"), None)
                        if echo else None)
    watched = [c for c in children if c.role != "dashboard"]
    dashboards = [c for c in children if c.role == "dashboard"]
    ended: float | None = None  # when the world and the coordinator had both exited
    restarts = 0
    while any(c.role in MISSION_ROLES for c in watched):
        progress.poll()
        if ended is None and not any(c.role in ("world", "coordinator") for c in watched):
            ended = time.monotonic()
        if ended is not None and time.monotonic() - ended > GRACE_S:
            names = ", ".join(c.name for c in watched if c.role == "agent")
            print(f"launcher: the mission is over but {names} did not exit; stopping it",
                  file=sys.stderr, flush=True)
            for c in watched:
                if c.role == "agent":
                    sup.stop(c)
            break
        for c in list(watched):
            code = c.proc.poll() if c.proc else None
            if code is None:
                continue
            watched.remove(c)
            if code == EXIT_OK:
                continue
            if c.role in ("agent", "recorder"):
                print(f"launcher: {c.name} died: {describe_exit(code)}; the mission goes on "
                      f"without it (see {c.log})", file=sys.stderr, flush=True)
                continue
            world_on = any(w.role == "world" for w in watched)
            if c.role == "coordinator" and world_on and restarts < MAX_RESTARTS \
                    and code not in (EXIT_USAGE, EXIT_TIMEOUT, EXIT_PEER_LOST) \
                    and "--run-dir" in c.argv:
                restarts += 1
                print(f"launcher: the coordinator died: {describe_exit(code)}; restarting it "
                      f"from its journal ({restarts}/{MAX_RESTARTS})", file=sys.stderr,
                      flush=True)
                again = Child(c.role, c.id, [*c.argv, *([] if "--recover" in c.argv
                                                      else ["--recover"])])
                sup.start(again, log_name=f"{c.name}-{restarts}")
                watched.append(again)
                if progress.log is not None:  # echo the new log's lines
                    progress.log, progress.offset = again.log, 0
                continue
            print(f"launcher: {c.name} failed: {describe_exit(code)}; see {c.log}\n"
                  f"{tail(c.log)}", file=sys.stderr)
            sup.failure = f"the {c.name} process failed: {describe_exit(code)}"
            let_notice(watched)
            return EXIT_TIMEOUT if code == EXIT_TIMEOUT else EXIT_FAILED
        for c in list(dashboards):
            code = c.proc.poll() if c.proc else None
            if code is not None:
                dashboards.remove(c)
                if code != EXIT_OK:
                    print(f"launcher: the dashboard stopped: {describe_exit(code)}; the "
                          f"mission goes on (see {c.log})", file=sys.stderr, flush=True)
        time.sleep(0.1)
    progress.poll()
    return EXIT_OK


def let_notice(children: list[Child], wait_s: float = GRACE_S) -> None:
    """Give the mission's other processes ``wait_s`` to notice a failure and exit by
    themselves (each says why in its log) before they are stopped."""
    deadline = time.monotonic() + wait_s
    for c in children:
        if c.role in MISSION_ROLES and c.proc is not None:
            with contextlib.suppress(subprocess.TimeoutExpired):
                c.proc.wait(max(0.0, deadline - time.monotonic()))
            code = c.proc.poll()
            if code is not None:
                print(f"launcher: {c.name} exited: {describe_exit(code)}", file=sys.stderr)


def watch(sup: Supervisor, children: list[Child]) -> int:
    """Wait until every agent is done or something fails; return the launcher's exit status."""
    agents = [c for c in children if c.role == "agent"]
    others = [c for c in children if c.role not in ("agent", "dashboard")]
    done: set[str] = set()
    while len(done) < len(agents):
        for c in agents:
            code = c.proc.poll() if c.proc else None
            if code is None or c.name in done:
                continue
            if code != EXIT_OK:
                print(f"launcher: {c.name} failed: {describe_exit(code)}; see {c.log}\n"
                      f"{tail(c.log)}", file=sys.stderr)
                return EXIT_TIMEOUT if code == EXIT_TIMEOUT else EXIT_FAILED
            done.add(c.name)
            print(f"launcher: {c.id} finished its flight ({len(done)}/{len(agents)})")
        for c in others:
            code = c.proc.poll() if c.proc else None
            if code is not None:
                print(f"launcher: {c.name} stopped unexpectedly: {describe_exit(code)}; see "
                      f"{c.log}\n{tail(c.log)}", file=sys.stderr)
                return EXIT_FAILED
        time.sleep(0.05)
    return EXIT_OK


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="scripts/run_swarm.sh",
        description="Run a mission: the world, the coordinator and every drone agent as "
                    "separate processes. By default the scouts scan the whole area together.")
    add_mission_arguments(parser)
    parser.add_argument("--goto", type=vec3, default=None, metavar="X,Y,Z",
                        help="instead of the scan, each drone takes off, flies there (drone i "
                             f"shifted by {TARGET_SPACING_M} m x i along x), holds and lands")
    parser.add_argument("--time-limit", type=float, default=None, metavar="SECONDS",
                        help="sim seconds the flight may take before it counts as failed")
    parser.add_argument("--layout", choices=[v.value for v in Layout], default=Layout.PEER.value,
                        help="Zenoh layout on loopback (default: peer; see README)")
    parser.add_argument("--gui", action="store_true", help="open PyBullet's 3D window")
    parser.add_argument("--run-dir", type=Path, default=None,
                        help="where logs and results go (default: runs/<time>-<mission>)")
    parser.add_argument("--no-dashboard", action="store_true",
                        help="no live terminal view; plain progress lines only")
    return parser.parse_args(argv)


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


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.time_limit is not None:  # a field override like any other, for every child too
        args.set.append(("flight.time_limit_s", args.time_limit))
    if args.goto is not None:  # a goto flight has no rescue drone
        args.set.append(("rescuers", 0))
    forwarded = mission_argv(args)
    try:
        cfg = mission_config_from_args(args)
        if args.goto is not None:
            check_target(cfg, args.goto, cfg.drones, TARGET_SPACING_M)
    except ConfigError as exc:
        print(f"run_swarm: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.gui and sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                              or os.environ.get("WAYLAND_DISPLAY")):
        print("run_swarm: error: --gui: no display here (DISPLAY is not set)", file=sys.stderr)
        return EXIT_USAGE
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir = args.run_dir or ROOT / "runs" / f"{stamp}-{cfg.name}"
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        write_json(run_dir / "mission.json", asdict(cfg))  # the whole configuration, as run
    except OSError as exc:
        print(f"run_swarm: error: --run-dir {run_dir}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    what = f"goto {args.goto}" if args.goto else f"scan with the {cfg.coverage.allocator} allocator"
    print(f"launcher: mission {cfg.name!r}, {cfg.drones} drone(s), {what}, "
          f"run directory {run_dir}", flush=True)
    sup = Supervisor(run_dir)
    wall0 = time.monotonic()
    interrupted = []

    def on_signal(signum: int, _frame: object) -> None:
        interrupted.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    code = EXIT_FAILED
    try:
        children = plan_children(cfg, forwarded, args.goto, Layout(args.layout), free_port(),
                                 args.gui, run_dir, dashboard=not args.no_dashboard)
        for child in children:
            sup.start(child)
            if child.role == "recorder" and not sup.wait_ready(child, RECORDER_READY):
                print(f"launcher: the recorder did not start; see {child.log}\n"
                      f"{tail(child.log)}", file=sys.stderr)
                return EXIT_FAILED
        print("launcher: started " + ", ".join(f"{c.name} ({c.proc.pid})" for c in children
                                               if c.proc), flush=True)
        code = (watch(sup, children) if args.goto
                else watch_mission(sup, children, echo=args.no_dashboard))
        for role, wait_s in (("dashboard", GRACE_S), ("recorder", 0.0)):
            for child in children:
                if child.role == role:
                    sup.stop(child, wait_s)  # the dashboard ends by itself once it saw the end
    except KeyboardInterrupt:
        print(f"launcher: {signal.Signals(interrupted[0]).name if interrupted else 'interrupt'}"
              "; stopping every process", file=sys.stderr)
        code = EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        sup.stop_all()
    if sup.failure and args.goto is None:
        write_aborted_report(run_dir, sup.failure, time.monotonic() - wall0)
    if code == EXIT_OK:
        report = write_report(run_dir, time.monotonic() - wall0)
        if report is not None:
            write_figures_and_summary(run_dir, report)
        outcome = report.get("outcome", "complete") if report else "unknown"
        if args.goto is None and outcome != "complete":
            print(f"launcher: mission {outcome}: {report.get('reason', '') if report else ''}",
                  file=sys.stderr)
            return EXIT_FAILED
        print(f"launcher: mission {outcome}")
    return code


def write_aborted_report(run_dir: Path, reason: str, wall_s: float) -> dict:
    """``report.json`` of a mission cut short: the outcome, why, and how far it got as the
    recording shows it (the world's ground truth files may be missing)."""
    report: dict = {"outcome": MissionPhase.ABORTED.value, "reason": reason,
                    "wall_time_s": round(wall_s, 2)}
    recording = run_dir / RECORDING
    if recording.exists():
        log = read_log(read_recording(recording))
        if log.status is not None:
            st = log.status
            report.update(sim_time_s=round(st.sim_time, 3), phase_reached=st.phase,
                          coverage={"cells_total": st.cells_total,
                                    "cells_scanned": st.cells_scanned,
                                    "cells_unreachable": st.cells_unreachable},
                          persons_found=st.persons_found, persons_served=st.persons_served)
        report["events"] = [{"sim_time_s": round(e.sim_time, 3), "kind": e.kind,
                             "drone": e.drone_id, "detail": e.detail} for e in log.events]
    write_json(run_dir / "report.json", report)
    print(f"launcher: mission aborted: {reason}; report in {run_dir / 'report.json'}",
          file=sys.stderr, flush=True)
    return report


def write_figures_and_summary(run_dir: Path, report: dict) -> None:
    """The run's PNG figures and ``summary.md`` (see ``scripts.analysis.figures``)."""
    figures = write_figures(run_dir, report)
    summary = write_summary(run_dir, report, figures)
    print(f"launcher: {len(figures)} figures and {summary}", flush=True)


def write_report(run_dir: Path, wall_s: float) -> dict | None:
    """Judge the run against the ground truth; write ``report.json``."""
    try:
        report = evaluate_run(run_dir, wall_s)
    except FileNotFoundError as exc:
        print(f"launcher: no evaluation: {exc.filename} is missing", file=sys.stderr)
        return None
    write_json(run_dir / "report.json", report)
    m = report["map"]
    line = (f"launcher: map recall {m['recall']:.3f}, precision {m['precision']:.3f}, "
            f"collisions {report['collisions']}")
    if "coverage" in report:
        c = report["coverage"]
        line += (f", coverage {100 * c['area_fraction']:.1f} % of the reachable area in "
                 f"{report['coverage_time_s']} s sim ({report['real_time_factor']:.1f}x real "
                 "time)")
    print(f"{line}; report in {run_dir / 'report.json'}")
    return report


if __name__ == "__main__":
    sys.exit(main())
