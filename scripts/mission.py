"""The processes of one mission and how the launcher watches them.

``plan_children`` lists the commands of a mission in start order (router, recorder, world,
coordinator, agents, dashboard); ``watch_mission`` follows a scan until every mission process
has exited (restarting a dead coordinator from its journal, going on without a dead agent or
recorder); ``watch`` follows ``--goto`` flights until every agent has landed.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
import time
from pathlib import Path

from common.bus_layout import Layout, bus_args
from common.config import MissionConfig
from common.process import EXIT_FAILED, EXIT_OK, EXIT_PEER_LOST, EXIT_TIMEOUT, EXIT_USAGE
from common.supervisor import GRACE_S, Child, Supervisor, describe_exit, tail

TARGET_SPACING_M = 0.5  # drone i flies to --goto + (i * spacing, 0, 0)
MISSION_ROLES = ("world", "coordinator", "agent")  # the others serve or watch the mission
MAX_RESTARTS = 3  # of a coordinator that died, each from its journal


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


class Progress:
    """Echoes the coordinator's progress lines from its log."""

    def __init__(self, log: Path | None) -> None:
        self.log, self.offset = log, 0

    def poll(self) -> None:
        """Print the progress lines the log gained since the last call, whole lines only."""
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
    (while the world runs); a world, coordinator or router that fails stops the watch, named
    (``sup.failure`` says why); an agent that dies is named and the mission goes on without it
    (the coordinator hands its cells to the others; the outcome decides the exit status), and
    so does a recorder (its recording stays readable up to its death) or a dashboard that
    stops."""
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
            code = c.poll()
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
            code = c.poll()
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


def watch(children: list[Child]) -> int:
    """Wait until every agent of a ``--goto`` flight is done or something fails; return the
    launcher's exit status."""
    agents = [c for c in children if c.role == "agent"]
    others = [c for c in children if c.role not in ("agent", "dashboard")]
    done: set[str] = set()
    while len(done) < len(agents):
        for c in agents:
            code = c.poll()
            if code is None or c.name in done:
                continue
            if code != EXIT_OK:
                print(f"launcher: {c.name} failed: {describe_exit(code)}; see {c.log}\n"
                      f"{tail(c.log)}", file=sys.stderr)
                return EXIT_TIMEOUT if code == EXIT_TIMEOUT else EXIT_FAILED
            done.add(c.name)
            print(f"launcher: {c.id} finished its flight ({len(done)}/{len(agents)})")
        for c in others:
            code = c.poll()
            if code is not None:
                print(f"launcher: {c.name} stopped unexpectedly: {describe_exit(code)}; see "
                      f"{c.log}\n{tail(c.log)}", file=sys.stderr)
                return EXIT_FAILED
        time.sleep(0.05)
    return EXIT_OK
