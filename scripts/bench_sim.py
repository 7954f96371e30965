"""Benchmark the simulation: physics alone vs. the distributed lockstep, and tracking quality.

(a) The world's physics stepped alone (no bus, a constant hover command), N drones.
(b) The world plus N agent processes in lockstep over Zenoh, for each bus layout.
(c) One drone flying a 10 m square at 1 m/s (the setpoint moving along it, with a velocity
    feed-forward): tracking error to the moving setpoint (RMS, max) and corner overshoot.

    scripts/bench_sim.py [--drones 1,4,10] [--sim-seconds 20] [--layouts peer,router]
                         [--repeats 3] [--bare] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import math
import queue
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from common.bus import Bus, BusConfig, BusMode
from common.bus_layout import Layout, free_port
from common.config import MissionConfig, load_config
from common.control import Kinematics, PidState, Setpoint, control_step
from common.keys import Keys
from common.messages import WORLD, DroneState, EventKind, WorldEvent
from common.supervisor import Supervisor, tail
from scripts.mission import plan_children
from world.physics import Physics

ROOT = Path(__file__).resolve().parent.parent
FRAME_S = 1 / 48


def physics_alone(n: int, sim_seconds: float) -> float:
    """Real-time factor of stepping ``n`` hovering drones with no bus."""
    cfg = load_config(None, {"drones": n})
    frames = round(sim_seconds / FRAME_S)
    with Physics(cfg.drone, 240, [(1.0 + 0.5 * i, 1.0, 2.0) for i in range(n)]) as physics:
        hover = [cfg.drone.hover_rpm] * 4
        t0 = time.perf_counter()
        for _ in range(frames):
            for i in range(n):
                physics.state(i)
                physics.set_rpm(i, hover)
            physics.step(5)
        wall = time.perf_counter() - t0
    return frames * FRAME_S / wall


BARE = ["--set", "forest.trees=0", "--set", "forest.persons=0",
        "--set", "sensors.lidar_hz=0.1", "--set", "sensors.detector_hz=0.1"]


def lockstep(n: int, sim_seconds: float, layout: Layout, bare: bool = False
             ) -> dict[str, float]:
    """Real-time factor of the world and ``n`` agent processes in lockstep over Zenoh;
    ``bare``: the world and the agents alone (no trees, sensors nearly off, no coordinator)."""
    mission = f"bench{n}{layout.value}{int(time.time() * 1000) % 100000}"
    port = free_port()
    settings = ["--mission", mission, "--drones", str(n),
                "--set", f"sim.max_sim_time_s={sim_seconds}", "--set", "flight.hold_s=1e5",
                "--set", "flight.time_limit_s=1e5", *(BARE if bare else [])]
    cfg = load_config(None, {"name": mission, "drones": n})
    run_dir = Path(tempfile.mkdtemp(prefix="bench-sim-"))
    sup = Supervisor(run_dir, cwd=ROOT)
    states: queue.SimpleQueue[tuple[float, float]] = queue.SimpleQueue()
    silent: list[str] = []
    try:
        children = plan_children(cfg, settings, (5.0, 5.0, 2.0), layout, port)
        for child in children:
            if child.role not in ("agent", *(("coordinator",) if bare else ())):
                sup.start(child)
        endpoint = f"tcp/127.0.0.1:{port}"
        bus_cfg = (BusConfig(BusMode.CLIENT, connect=(endpoint,)) if layout is Layout.ROUTER
                   else BusConfig(listen=("tcp/127.0.0.1:0",), connect=(endpoint,)))
        with Bus(bus_cfg, Keys(mission), "bench") as bus:
            # the steady rate: sim time against wall time of d1's states as they arrive
            bus.subscribe(bus.keys.drone_state(cfg.drone_ids[0]), DroneState,
                          lambda _k, m: states.put((time.perf_counter(), m.sim_time)))
            bus.subscribe(bus.keys.world_event, WorldEvent,
                          lambda _k, e: silent.append(e.drone_id)
                          if e.kind == EventKind.AGENT_SILENT else None)
            world_up = threading.Event()
            bus.watch_alive(bus.keys.all_alive(WORLD), lambda _n, up: up and world_up.set())
            if not world_up.wait(60):
                raise RuntimeError("the world did not come up")
            for child in children:  # the world waits for its agents: nothing is missed
                if child.role == "agent":
                    sup.start(child)
            first = last = None
            while True:
                try:
                    sample = states.get(timeout=5.0 if first else 120.0)
                except queue.Empty:
                    break
                first = first or sample
                last = sample
    finally:
        sup.stop_all()
    if first is None or last is None or last[1] - first[1] < sim_seconds / 2:
        logs = "\n".join(f"{c.name}: {tail(c.log, 3)}" for c in sup.children)
        raise RuntimeError(f"lockstep run of {n} drones did not get going:\n{logs}")
    return {"rtf": (last[1] - first[1]) / (last[0] - first[0]), "silences": len(silent)}


def square_tracking(side: float = 10.0, speed: float = 1.0, cfg: MissionConfig | None = None
                    ) -> dict[str, float]:
    """Fly a ``side`` m square at ``speed`` m/s at 1 m altitude; errors in metres."""
    cfg = cfg or load_config()
    corners = np.array([[0, 0], [side, 0], [side, side], [0, side], [0, 0]], float)
    lap = 4 * side / speed
    lead_in = 3.0  # s hovering at the first corner before the setpoint starts moving

    def reference(t: float) -> tuple[np.ndarray, np.ndarray, int]:
        s = min(max(t - lead_in, 0.0), lap) * speed
        edge = min(int(s // side), 3)
        d = (corners[edge + 1] - corners[edge]) / side
        p = corners[edge] + d * (s - edge * side)
        v = d * speed if lead_in < t < lead_in + lap else np.zeros(2)
        return np.array([p[0], p[1], 1.0]), np.array([v[0], v[1], 0.0]), edge

    rows = []
    with Physics(cfg.drone, 240, [(0.0, 0.0, 1.0)]) as physics:
        pid = PidState()
        for k in range(round((lead_in + lap + 3.0) / FRAME_S)):
            t = k * FRAME_S
            s = physics.state(0)
            kin = Kinematics.from_state(s.position, s.orientation, s.velocity,
                                        s.angular_velocity)
            pos, vel, edge = reference(t)
            rows.append((t, kin.position.copy(), pos, edge))
            rpm, pid = control_step(cfg.drone, cfg.control, kin, Setpoint(pos, vel), pid,
                                    FRAME_S)
            physics.set_rpm(0, rpm)
            physics.step(5)
    t = np.array([r[0] for r in rows])
    got = np.array([r[1] for r in rows])
    want = np.array([r[2] for r in rows])
    moving = (t > lead_in) & (t < lead_in + lap)
    err = np.linalg.norm(got - want, axis=1)[moving]
    overshoot = 0.0
    for i in range(1, 5):  # past each corner, how far beyond it along the incoming edge
        corner = corners[i]
        d_in = (corners[i] - corners[i - 1]) / side
        t_corner = lead_in + i * side / speed
        near = (t >= t_corner) & (t <= t_corner + 3.0)
        overshoot = max(overshoot, float(np.max((got[near, :2] - corner) @ d_in)))
    return {"rms_m": float(np.sqrt(np.mean(err**2))), "max_m": float(err.max()),
            "overshoot_m": overshoot}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--drones", default="1,4,10")
    parser.add_argument("--sim-seconds", type=float, default=20.0)
    parser.add_argument("--layouts", default="peer,router")
    parser.add_argument("--repeats", type=int, default=3,
                        help="runs per measurement; the median is reported (this VM is noisy)")
    parser.add_argument("--bare", action="store_true",
                        help="lockstep of the world and the agents alone: no trees, sensors "
                             "nearly off, no coordinator (the walking skeleton's workload)")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    counts = [int(v) for v in args.drones.split(",")]
    layouts = [Layout(v) for v in args.layouts.split(",")]
    result: dict[str, object] = {"physics_alone_rtf": {}, "lockstep_rtf": {}}
    print(f"{'drones':>6} {'physics alone':>14} " + " ".join(
        f"{'lockstep ' + lay.value:>16} {'ratio':>6}" for lay in layouts))
    for n in counts:
        alone = statistics.median(physics_alone(n, args.sim_seconds)
                                  for _ in range(args.repeats))
        result["physics_alone_rtf"][n] = alone  # type: ignore[index]
        cells = []
        for lay in layouts:
            runs = [lockstep(n, args.sim_seconds, lay, args.bare) for _ in range(args.repeats)]
            rtf = statistics.median(r["rtf"] for r in runs)
            silences = sum(r["silences"] for r in runs)
            if silences:
                print(f"  warning: {silences} agent silences with {n} drones")
            result["lockstep_rtf"].setdefault(lay.value, {})[n] = rtf  # type: ignore[union-attr]
            cells.append(f"{rtf:15.1f}x {rtf / alone:6.2f}")
        print(f"{n:6d} {alone:13.1f}x " + " ".join(cells), flush=True)
    track = square_tracking()
    result["square"] = track
    print(f"10 m square at 1 m/s: RMS {track['rms_m']:.4f} m, max {track['max_m']:.4f} m, "
          f"corner overshoot {track['overshoot_m']:.4f} m")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0 if all(math.isfinite(v) for v in track.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
