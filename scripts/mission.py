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
from collections.abc import Callable
from pathlib import Path
from typing import Any

from common.bus_layout import Layout, bus_args
from common.config import MissionConfig
from common.files import write_json
from common.process import EXIT_FAILED, EXIT_OK, EXIT_PEER_LOST, EXIT_TIMEOUT, EXIT_USAGE
from common.supervisor import GRACE_S, Child, Supervisor, describe_exit, tail

TARGET_SPACING_M = 0.5  # drone i flies to --goto + (i * spacing, 0, 0)
MISSION_ROLES = ("world", "coordinator", "agent")  # the others serve or watch the mission
VIEWER_ROLES = ("dashboard", "foxglove")  # read-only: one that stops never stops the mission
MAX_RESTARTS = 3  # of a coordinator that died, each from its journal
LAUNCHER_RECORD = "launcher.json"  # what the launcher had to do (``LauncherRecord``)


def plan_children(cfg: MissionConfig, mission_args: list[str],
                  goto: tuple[float, float, float] | None, layout: Layout, port: int,
                  gui: bool = False, run_dir: Path | None = None,
                  dashboard: bool = False, foxglove_port: int | None = None,
                  zenoh_files: dict[str, Path] | None = None) -> list[Child]:
    """The processes of one mission, in start order (``goto`` None: the coverage mission).
    With a run directory the recorder comes first (in the peer layout it is the hub the others
    join, so that it hears the mission from its first message); the viewers come last: the
    Foxglove live view on ``foxglove_port`` (None: none), then the dashboard. The secure
    layout needs ``zenoh_files``: each identity's Zenoh file (``scripts.secure.setup``)."""
    into = ["--run-dir", str(run_dir)] if run_dir else []
    py = [sys.executable, "-m"]
    children = []

    def bus(identity: str, hub: bool = False) -> list[str]:
        if layout is not Layout.SECURE:
            return bus_args(layout, port, hub)
        assert zenoh_files is not None, "the secure layout needs its Zenoh files"
        return ["--mode", "client", "--zenoh-config", str(zenoh_files[identity])]

    if layout is Layout.ROUTER:
        children.append(Child("router", "router", [*py, "common.router", "--listen",
                                                    f"tcp/127.0.0.1:{port}"]))
    elif layout is Layout.SECURE:
        assert zenoh_files is not None, "the secure layout needs its Zenoh files"
        children.append(Child("router", "router", [*py, "common.router", "--zenoh-config",
                                                    str(zenoh_files["router"])]))
    if run_dir is not None:
        children.append(Child("recorder", "recorder", [
            *py, "coordinator.recorder", *mission_args, *into, *bus("recorder", hub=True)]))
    children.append(Child("world", "world", [*py, "world", *mission_args,
                                             *(["--gui"] if gui else []), *into,
                                             *bus("world", hub=run_dir is None)]))
    children.append(Child("coordinator", "coordinator", [
        *py, "coordinator", *mission_args, *into, *(["--no-dispatch"] if goto else []),
        *bus("coordinator")]))
    for i, drone in enumerate(cfg.drone_ids if goto else cfg.all_drone_ids):
        flight = []
        if goto is not None:
            flight = ["--goto", f"{goto[0] + TARGET_SPACING_M * i},{goto[1]},{goto[2]}"]
        children.append(Child("agent", drone, [*py, "agents", "--id", drone, *flight,
                                               *mission_args, *into, *bus(drone)]))
    if foxglove_port is not None:
        children.append(Child("foxglove", "foxglove", [
            *py, "scripts.view3d", *mission_args, "--port", str(foxglove_port),
            *bus("foxglove")]))
    if dashboard:
        children.append(Child("dashboard", "dashboard", [
            *py, "coordinator.dashboard", *mission_args, *bus("dashboard")],
            foreground=True))
    return children


class LauncherRecord:
    """What the launcher had to do about the mission's children, kept in
    ``<run_dir>/launcher.json`` for the report: ``{"events": [{"process", "role", "id",
    "what", "detail", "exit", "wall_s"}]}``, ``what`` one of ``died`` (an agent, the recorder
    or the dashboard; the mission went on), ``restarted`` (the coordinator, from its
    journal), ``failed`` (the mission was cut short), ``stopped`` (still running when it
    should have exited: the launcher stopped it); ``exit`` its exit status (None if not known
    yet), ``wall_s`` wall seconds since the watch began. Written whole at the start (no
    events) and after every event."""

    def __init__(self, run_dir: Path | None, clock: Callable[[], float] = time.monotonic
                 ) -> None:
        self.path = run_dir / LAUNCHER_RECORD if run_dir is not None else None
        self.clock, self.t0 = clock, clock()
        self.events: list[dict[str, Any]] = []
        self._write()

    def add(self, child: Child, what: str, detail: str, code: int | None = None) -> None:
        self.events.append({"process": child.name, "role": child.role, "id": child.id,
                            "what": what, "detail": detail, "exit": code,
                            "wall_s": round(self.clock() - self.t0, 2)})
        self._write()

    def _write(self) -> None:
        if self.path is not None:
            with contextlib.suppress(OSError):  # a record lost is no reason to stop a mission
                write_json(self.path, {"events": self.events})


class Voice:
    """The launcher's lines. While a foreground child (the dashboard) draws its live view on
    a terminal, a line printed between two redraws stays behind above it as a fragment: so
    while one runs there, lines are held, and printed in order once it has ended
    (``release``, ``flush``). Without a terminal (``live`` False) every line goes out at
    once: the dashboard prints plain lines then."""

    def __init__(self, children: list[Child], live: bool | None = None) -> None:
        self.foreground = [c for c in children if c.foreground]
        self.live = sys.stdout.isatty() if live is None else live
        self.held: list[tuple[str, bool]] = []

    def holding(self) -> bool:
        """Whether a foreground child is running with a live view now."""
        return self.live and any(c.proc is not None and c.poll() is None
                                 for c in self.foreground)

    def say(self, text: str, err: bool = True) -> None:
        """Print ``text`` (on standard error, or standard output), or hold it."""
        if self.holding():
            self.held.append((text, err))
            return
        self.flush()
        print(text, file=sys.stderr if err else sys.stdout, flush=True)

    def flush(self) -> None:
        """Print every line held so far."""
        for text, err in self.held:
            print(text, file=sys.stderr if err else sys.stdout, flush=True)
        self.held.clear()

    def release(self, sup: Supervisor, record: LauncherRecord | None = None,
                wait_s: float = GRACE_S, why: str = "the mission was over") -> None:
        """With lines held: give the foreground children ``wait_s`` to end by themselves
        (the dashboard does once it saw the end), stop those left (noted in ``record``),
        then print the lines."""
        if not self.held:
            return
        for c in self.foreground:
            if c.proc is None:
                continue
            with contextlib.suppress(subprocess.TimeoutExpired):
                c.proc.wait(wait_s)
            if c.poll() is None:
                sup.stop(c)
                if record is not None:
                    record.add(c, "stopped", f"{why} but it had not exited" + (
                        f" {wait_s:.0f} s later" if wait_s else ""), c.poll())
        self.flush()


class Progress:
    """Echoes the coordinator's progress lines from its log."""

    def __init__(self, log: Path | None, voice: Voice | None = None) -> None:
        self.log, self.offset = log, 0
        self.voice = voice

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
                text = "launcher: " + line.split("progress: ", 1)[1]
                if self.voice is not None:
                    self.voice.say(text, err=False)
                else:
                    print(text, flush=True)


def watch_mission(sup: Supervisor, children: list[Child], echo: bool = True,
                  voice: Voice | None = None, record: LauncherRecord | None = None) -> int:
    """Wait until every mission child (world, coordinator, agents) has exited; ``echo`` repeats
    the coordinator's progress lines. A coordinator that dies is restarted from its journal
    (while the world runs); a world, coordinator or router that fails stops the watch, named
    (``sup.failure`` says why); an agent that dies is named and the mission goes on without it
    (the coordinator hands its cells to the others; the outcome decides the exit status), and
    so does a recorder (its recording stays readable up to its death) or a dashboard that
    stops. Each of these, and each child the launcher had to stop, goes into
    ``launcher.json`` (``record``, a new ``LauncherRecord`` if not given); the launcher's
    lines wait while the dashboard's live view owns the terminal (``Voice``)."""
    voice = voice or Voice(children)
    record = record or LauncherRecord(sup.run_dir)
    try:
        return _watch_mission(sup, children, echo, voice, record)
    finally:
        voice.flush()


def _watch_mission(sup: Supervisor, children: list[Child], echo: bool, voice: Voice,
                   record: LauncherRecord) -> int:
    progress = Progress(next((c.log for c in children if c.role == "coordinator"), None)
                        if echo else None, voice)
    watched = [c for c in children if c.role not in VIEWER_ROLES]
    viewers = [c for c in children if c.role in VIEWER_ROLES]
    ended: float | None = None  # when the world and the coordinator had both exited
    # (on a host of a swarm over several without them, the agents end by themselves)
    leads = any(c.role in ("world", "coordinator") for c in children)
    restarts = 0
    while any(c.role in MISSION_ROLES for c in watched):
        progress.poll()
        if leads and ended is None and not any(c.role in ("world", "coordinator")
                                               for c in watched):
            ended = time.monotonic()
        if ended is not None and time.monotonic() - ended > GRACE_S:
            late = [c for c in watched if c.role == "agent"]
            voice.say(f"launcher: the mission is over but {', '.join(c.name for c in late)} "
                      "did not exit; stopping it")
            for c in late:
                sup.stop(c)
                record.add(c, "stopped", f"the mission was over but it had not exited "
                                         f"{GRACE_S:.0f} s later", c.poll())
            break
        for c in list(watched):
            code = c.poll()
            if code is None:
                continue
            watched.remove(c)
            if code == EXIT_OK:
                continue
            if c.role in ("agent", "recorder"):
                record.add(c, "died", describe_exit(code), code)
                voice.say(f"launcher: {c.name} died: {describe_exit(code)}; the mission goes "
                          f"on without it (see {c.log})")
                continue
            world_on = any(w.role == "world" for w in watched)
            if c.role == "coordinator" and world_on and restarts < MAX_RESTARTS \
                    and code not in (EXIT_USAGE, EXIT_TIMEOUT, EXIT_PEER_LOST) \
                    and "--run-dir" in c.argv:
                restarts += 1
                record.add(c, "restarted", f"{describe_exit(code)}; restarted from its "
                                           f"journal ({restarts}/{MAX_RESTARTS})", code)
                voice.say(f"launcher: the coordinator died: {describe_exit(code)}; restarting "
                          f"it from its journal ({restarts}/{MAX_RESTARTS})")
                again = Child(c.role, c.id, [*c.argv, *([] if "--recover" in c.argv
                                                      else ["--recover"])])
                sup.start(again, log_name=f"{c.name}-{restarts}")
                watched.append(again)
                if progress.log is not None:  # echo the new log's lines
                    progress.log, progress.offset = again.log, 0
                continue
            record.add(c, "failed", describe_exit(code), code)
            voice.say(f"launcher: {c.name} failed: {describe_exit(code)}; see {c.log}\n"
                      f"{tail(c.log)}")
            voice.release(sup, record, 0.0, f"the {c.name} had failed")  # now, not in 5 s
            sup.failure = f"the {c.name} process failed: {describe_exit(code)}"
            let_notice(watched, record=record, voice=voice)
            return EXIT_TIMEOUT if code == EXIT_TIMEOUT else EXIT_FAILED
        for c in list(viewers):
            code = c.poll()
            if code is not None:
                viewers.remove(c)
                if code != EXIT_OK:
                    record.add(c, "died", describe_exit(code), code)
                    voice.say(f"launcher: the {c.name} stopped: {describe_exit(code)}; the "
                              f"mission goes on (see {c.log})")
        time.sleep(0.1)
    progress.poll()
    voice.release(sup, record)
    return EXIT_OK


def let_notice(children: list[Child], wait_s: float = GRACE_S,
               record: LauncherRecord | None = None, voice: Voice | None = None) -> None:
    """Give the mission's other processes ``wait_s`` to notice a failure and exit by
    themselves (each says why in its log) before they are stopped (each left is noted in
    ``record``: the launcher stops it next)."""
    deadline = time.monotonic() + wait_s
    say = voice.say if voice is not None else print
    for c in children:
        if c.role in MISSION_ROLES and c.proc is not None:
            with contextlib.suppress(subprocess.TimeoutExpired):
                c.proc.wait(max(0.0, deadline - time.monotonic()))
            code = c.proc.poll()
            if code is not None:
                say(f"launcher: {c.name} exited: {describe_exit(code)}")
            elif record is not None:
                record.add(c, "stopped", f"still running {wait_s:.0f} s after the failure")


def watch(children: list[Child], voice: Voice | None = None) -> int:
    """Wait until every agent of a ``--goto`` flight is done or something fails; return the
    launcher's exit status. The launcher's lines wait while the dashboard's live view owns
    the terminal and come after it (``Voice``)."""
    voice = voice or Voice(children)
    try:
        return _watch(children, voice)
    finally:
        voice.flush()


def _watch(children: list[Child], voice: Voice) -> int:
    agents = [c for c in children if c.role == "agent"]
    others = [c for c in children if c.role not in ("agent", *VIEWER_ROLES)]
    done: set[str] = set()
    while len(done) < len(agents):
        for c in agents:
            code = c.poll()
            if code is None or c.name in done:
                continue
            if code != EXIT_OK:
                voice.say(f"launcher: {c.name} failed: {describe_exit(code)}; see {c.log}\n"
                          f"{tail(c.log)}")
                return EXIT_TIMEOUT if code == EXIT_TIMEOUT else EXIT_FAILED
            done.add(c.name)
            voice.say(f"launcher: {c.id} finished its flight ({len(done)}/{len(agents)})",
                      err=False)
        for c in others:
            code = c.poll()
            if code is not None:
                voice.say(f"launcher: {c.name} stopped unexpectedly: {describe_exit(code)}; "
                          f"see {c.log}\n{tail(c.log)}")
                return EXIT_FAILED
        time.sleep(0.05)
    return EXIT_OK
