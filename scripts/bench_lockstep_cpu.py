"""Where the lockstep's time goes: CPU per control frame by process and thread.

    scripts/bench_lockstep_cpu.py [--drones 4] [--sim-seconds 40] [--whole] [--json OUT]

The world runs in this process (no trees, sensors nearly off, no coordinator: the walking
skeleton's workload, as ``bench_sim.py --bare``; with ``--whole`` the default forest, sensors
and a coordinator process, as ``bench_sim.py``), the agents as their own processes. After the
take-off, every frame's phases are timed in the world (publishing the states, waiting for the
commands, physics), and the CPU of every thread of the world and of the agents is read from
``/proc`` before and after: the interpreter's own thread against Zenoh's (rx, tx, net, acc).
Linux only.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import threading
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

from common.bus import Bus, BusConfig
from common.bus_layout import Layout, free_port
from common.cli import add_mission_arguments, mission_config_from_args
from common.keys import Keys
from common.layout import launch_positions
from common.supervisor import Supervisor
from scripts.bench_sim import BARE
from scripts.mission import plan_children
from world.forest import mission_forest, mission_rngs
from world.node import WorldNode
from world.perception import Perception
from world.physics import Physics

ROOT = Path(__file__).resolve().parent.parent
TICK = os.sysconf("SC_CLK_TCK")
WARM_UP_S = 3.0  # sim s of take-off left out of the frame timings


def thread_cpu(pid: int) -> dict[int, tuple[str, float]]:
    """(thread name, CPU seconds) of every thread of process ``pid``."""
    out = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            name = Path(f"/proc/{pid}/task/{tid}/comm").read_text().strip()
            fields = Path(f"/proc/{pid}/task/{tid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:  # the thread ended meanwhile
            continue
        out[int(tid)] = (name, (int(fields[11]) + int(fields[12])) / TICK)
    return out


def by_role(pid: int, before: dict, after: dict) -> Counter[str]:
    """CPU seconds between two ``thread_cpu`` readings, by role: the interpreter's main
    thread, Zenoh's pools (named rx-N, tx-N, ...), and any other thread."""
    spent: Counter[str] = Counter()
    for tid, (name, cpu) in after.items():
        role = "python" if tid == pid else name.split("-")[0] if "-" in name else "other"
        spent[role] += cpu - before.get(tid, (name, 0.0))[1]
    return spent


def timed(fn: Callable, into: list[float]) -> Callable:
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        result = fn(*args, **kwargs)
        into.append(time.perf_counter() - t0)
        return result
    return wrapper


def measure(n: int, sim_seconds: float, whole: bool = False) -> dict:
    mission = f"cpu{n}x{os.getpid()}"
    port = free_port()
    bare = [] if whole else BARE
    settings = ["--mission", mission, "--drones", str(n),
                "--set", f"sim.max_sim_time_s={sim_seconds + WARM_UP_S}",
                "--set", "flight.hold_s=1e5", "--set", "flight.time_limit_s=1e5", *bare]
    parser = argparse.ArgumentParser()
    add_mission_arguments(parser)
    cfg = mission_config_from_args(parser.parse_args(settings))  # as the agents build theirs
    phases: dict[str, list[float]] = {"publish": [], "wait": [], "physics": [], "frame": []}
    sup = Supervisor(Path(tempfile.mkdtemp(prefix="bench-cpu-")), cwd=ROOT)
    bus_cfg = BusConfig(listen=(f"tcp/127.0.0.1:{port}",))
    try:
        with (Bus(bus_cfg, Keys(mission), "world") as bus,
              Physics(cfg.drone, cfg.sim.physics_hz, launch_positions(cfg)) as physics):
            forest = mission_forest(cfg)
            physics.add_forest(forest.trees, forest.tree_height_m, forest.persons)
            perception = Perception(cfg, physics, forest, list(cfg.all_drone_ids),
                                    mission_rngs(cfg.seed)[1])
            world = WorldNode(cfg, bus, physics, cfg.drone_ids, perception)
            for child in plan_children(cfg, settings, (5.0, 5.0, 2.0), Layout.PEER, port):
                if child.role == "agent" or (whole and child.role == "coordinator"):
                    sup.start(child)
            stop = threading.Event()
            if not world.wait_for_agents(stop):
                raise RuntimeError("the agents did not come up")
            while world.sim_time < WARM_UP_S:
                world.step()
            agents = [c.proc.pid for c in sup.children if c.role == "agent" and c.proc]
            others = [c.proc.pid for c in sup.children if c.role != "agent" and c.proc]
            before = {pid: thread_cpu(pid) for pid in [os.getpid(), *agents, *others]}
            world._publish_states = timed(world._publish_states, phases["publish"])
            world._gather = timed(world._gather, phases["wait"])
            physics.step = timed(physics.step, phases["physics"])
            frame0, wall0 = world.frame, time.perf_counter()
            step = timed(world.step, phases["frame"])
            while world.sim_time < WARM_UP_S + sim_seconds:
                step()
            wall = time.perf_counter() - wall0
            frames = world.frame - frame0
            after = {pid: thread_cpu(pid) for pid in before}
    finally:
        sup.stop_all()
    world_cpu = by_role(os.getpid(), before[os.getpid()], after[os.getpid()])
    agent_cpu: Counter[str] = Counter()
    for pid in agents:
        agent_cpu.update(by_role(pid, before[pid], after[pid]))
    coordinator_cpu: Counter[str] = Counter()
    for pid in others:
        coordinator_cpu.update(by_role(pid, before[pid], after[pid]))
    ms = 1e3 / frames
    return {
        "drones": n, "frames": frames, "rtf": frames * world.frame_dt / wall,
        "frame_ms": {k: 1e3 * statistics.median(v) for k, v in phases.items()},
        "world_cpu_ms": {k: v * ms for k, v in sorted(world_cpu.items())},
        "agent_cpu_ms": {k: v * ms / n for k, v in sorted(agent_cpu.items())},
        "coordinator_cpu_ms": {k: v * ms for k, v in sorted(coordinator_cpu.items())},
        "cpu_ms_per_frame": (sum(world_cpu.values()) + sum(agent_cpu.values())
                             + sum(coordinator_cpu.values())) * ms,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--drones", type=int, default=4)
    parser.add_argument("--sim-seconds", type=float, default=40.0)
    parser.add_argument("--whole", action="store_true",
                        help="the default forest, sensors and a coordinator process")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.drones < 1 or args.sim_seconds <= 0:
        parser.error("--drones must be at least 1 and --sim-seconds positive")
    r = measure(args.drones, args.sim_seconds, args.whole)
    print(f"{r['drones']} drones, {r['frames']} frames: {r['rtf']:.1f}x real time")
    print("frame phases, median ms: " + ", ".join(f"{k} {v:.3f}"
                                                  for k, v in r["frame_ms"].items()))
    print("world CPU ms/frame: " + ", ".join(f"{k} {v:.3f}" for k, v in
                                             r["world_cpu_ms"].items() if v > 0))
    print("each agent's CPU ms/frame: " + ", ".join(f"{k} {v:.3f}" for k, v in
                                                    r["agent_cpu_ms"].items() if v > 0))
    if r["coordinator_cpu_ms"]:
        print("coordinator CPU ms/frame: " + ", ".join(
            f"{k} {v:.3f}" for k, v in r["coordinator_cpu_ms"].items() if v > 0))
    print(f"all processes: {r['cpu_ms_per_frame']:.2f} ms of CPU per frame "
          f"({r['cpu_ms_per_frame'] / 2:.2f} ms of wall time on 2 cores at best)")
    if args.json:
        args.json.write_text(json.dumps(r, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
