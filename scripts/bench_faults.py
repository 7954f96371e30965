"""Benchmark of the mission under faults: the default mission (every process real) with one
fault injected at a random moment, against the same seed without it.

    .venv/bin/python scripts/bench_faults.py [--faults scout_kill scout_stall rescue_kill
        coordinator_kill world_kill hostile] [--seeds 0 1 2] [--hostile-count 10000]

Faults: ``scout_kill`` SIGKILLs scout d2 once 15-60 % of the cells are scanned (random);
``scout_stall`` SIGSTOPs it there for 5 s wall, then SIGCONTs it; ``rescue_kill`` SIGKILLs the
rescue drone 0.5-3 s (wall, random) after it was dispatched; ``coordinator_kill`` SIGKILLs the
coordinator (the launcher restarts it from its journal); ``world_kill`` SIGKILLs the world (the
mission must end aborted, everyone saying why); ``hostile`` pushes ``--hostile-count`` hostile
messages at every subscribed key while the mission runs (``scripts/bench_hostile.py``).

Per run: outcome, coverage, detection time (sim s from the fault to the coordinator's
``drone_lost`` event; for the coordinator, until the restarted one's first status; for the
world, wall s until the coordinator said it was gone), coverage time lost against the seed's
run without a fault. For ``hostile``: crashes, obstacle reports accepted beyond those the agents
sent (each would have changed map cells: target 0), drops counted. Writes
``--json`` (``bench_faults.json``) into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import statistics
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

from common.codec import DecodeError, decode
from common.keys import Keys
from common.messages import MissionEvent
from coordinator.recording import read_recording
from scripts.bench_hostile import targets

ROOT = Path(__file__).resolve().parent.parent

RUNS = Path("/tmp/bench_faults")
FAULTS = ("scout_kill", "scout_stall", "rescue_kill", "coordinator_kill", "world_kill",
          "hostile")
STALL_S = 5.0
CELLS = 100
DRONES = ("d1", "d2", "d3", "r1")
GHOSTS = ("ghost", "-1", "d999")  # ids of no drone
HOSTILE_RATE = 400  # hostile messages per second per key


def cells_scanned(log: Path) -> int:
    text = log.read_text() if log.exists() else ""
    lines = [x for x in text.splitlines() if "cells scanned" in x]
    return int(lines[-1].split(" s sim, ")[1].split("/")[0]) if lines else 0


def logged_at(log: Path, text: str) -> float | None:
    """Wall time (epoch s) of the first line of ``log`` holding ``text``."""
    for line in log.read_text().splitlines() if log.exists() else []:
        if text in line:
            return datetime.strptime(line[:23], "%Y-%m-%d %H:%M:%S,%f").timestamp()
    return None


def process(run_dir: Path, role: str, node: str | None = None) -> dict:
    rows = json.loads((run_dir / "processes.json").read_text())
    return next(r for r in reversed(rows) if r["role"] == role and (node is None
                                                                     or r["id"] == node))


def wait(condition, proc: subprocess.Popen, timeout: float = 600.0) -> bool:
    deadline = time.monotonic() + timeout
    while not condition():
        if proc.poll() is not None or time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


def inject(fault: str, run_dir: Path, proc: subprocess.Popen, rng: random.Random,
           mission: str, hostile_count: int) -> dict:
    """Wait for the fault's moment, inject it; what was done and when (wall ns)."""
    log = run_dir / "coordinator.log"
    if fault == "rescue_kill":
        if not wait(lambda: log.exists() and "event rescue_dispatched r1" in log.read_text(),
                    proc):
            return {}
        time.sleep(rng.uniform(0.5, 3.0))
    else:
        at = round(rng.uniform(0.15, 0.6) * CELLS) if fault != "hostile" else 1
        if not wait(lambda: cells_scanned(log) >= at, proc):
            return {}
    victim = {"scout_kill": ("agent", "d2"), "scout_stall": ("agent", "d2"),
              "rescue_kill": ("agent", "r1"), "coordinator_kill": ("coordinator", None),
              "world_kill": ("world", None)}.get(fault)
    done = {"wall_ns": time.time_ns(), "cells_at_fault": cells_scanned(log)}
    if fault == "hostile":
        argv = process(run_dir, "recorder")["argv"]
        hub = argv[argv.index("--listen") + 1]
        keys = len(targets(Keys(mission), list(DRONES), list(GHOSTS)))
        bench = subprocess.run(
            [sys.executable, str(ROOT / "scripts" / "bench_hostile.py"), "--mission", mission,
             "--connect", hub, "--count", str(hostile_count * keys), "--rate",
             str(HOSTILE_RATE), "--drones", ",".join(DRONES), "--ghosts", ",".join(GHOSTS),
             "--json", str(run_dir / "hostile.json")],
            capture_output=True, text=True, cwd=ROOT)
        done["hostile_keys"] = keys
        done["hostile_exit"] = bench.returncode
        done["hostile_output"] = bench.stdout[-2000:]
        return done
    assert victim is not None
    pid = process(run_dir, *victim)["pid"]
    if fault == "scout_stall":
        os.kill(pid, signal.SIGSTOP)
        time.sleep(STALL_S)
        os.kill(pid, signal.SIGCONT)
    else:
        os.kill(pid, signal.SIGKILL)
    return done


def detection(fault: str, run_dir: Path, mission: str, at_ns: int) -> float | None:
    """See the module docstring; None when it cannot be told."""
    if fault == "world_kill":
        noticed = logged_at(run_dir / "coordinator.log", "the world process is gone")
        return round(noticed - at_ns / 1e9, 3) if noticed else None
    recording = read_recording(run_dir / "recording.mcap")
    keys = Keys(mission)
    before = [m for m in recording.messages if m.wall_ns <= at_ns]
    sim_at = before[-1].sim_time_s if before else 0.0
    later = [m for m in recording.messages if m.wall_ns > at_ns]
    if fault == "coordinator_kill":
        back = next((m for m in later if m.key == keys.mission_status), None)
        return round(back.sim_time_s - sim_at, 3) if back else None
    victim = "r1" if fault == "rescue_kill" else "d2"
    for m in later:
        if m.key != keys.mission_event:
            continue
        try:
            event = decode(MissionEvent, m.payload)
        except DecodeError:
            continue
        if event.kind == "drone_lost" and event.drone_id == victim:
            return round(event.sim_time - sim_at, 3)
    return None


def crashed(run_dir: Path) -> list[str]:
    """Logs of processes that died of an exception."""
    return sorted(p.name for p in run_dir.glob("*.log") if "Traceback" in p.read_text())


def hostile_figures(run_dir: Path, report: dict) -> dict:
    """Obstacle reports the coordinator accepted beyond those the agents sent, drops counted,
    hostile messages that reached the recorder (it hears every key: what the bus delivered).
    The counts of wall-clock keys (heartbeats, map snapshots) are in ``timing.bus``."""
    coord = json.loads((run_dir / "coordinator_results.json").read_text())
    accepted = sum(coord["reports"].values())
    buses = [report["bus"], report.get("timing", {}).get("bus", {})]
    sent = sum(n for per_key in report["bus"]["sent"].values() for k, n in per_key.items()
               if k.endswith("/obstacles"))
    drops = sum(n for bus in buses for per in bus.get("dropped", {}).values()
                for n in per.values())
    genuine = sum(n for bus in buses for per_key in bus.get("sent", {}).values()
                  for n in per_key.values())
    recorded = sum(bus.get("recorded", {}).get("messages", 0) for bus in buses) \
        if "recorded" in report["bus"] else genuine
    return {"reports_accepted_beyond_sent": accepted - sent, "drops_counted": drops,
            "hostile_reaching_the_recorder": recorded - genuine}


def run(fault: str, seed: int, rng: random.Random, hostile_count: int) -> dict:
    run_dir = RUNS / f"{fault}-s{seed}"
    subprocess.run(["rm", "-rf", str(run_dir)], check=True)
    mission = f"faults-{fault.replace('_', '-')}-{seed}"
    t0 = time.monotonic()
    proc = subprocess.Popen(
        [str(ROOT / "scripts" / "run_swarm.sh"), "--no-dashboard", "--seed", str(seed),
         "--mission", mission, "--run-dir", str(run_dir)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    done = inject(fault, run_dir, proc, rng, mission, hostile_count) if fault != "none" else {}
    _, err = proc.communicate(timeout=900)
    wall = time.monotonic() - t0
    report_file = run_dir / "report.json"
    report = json.loads(report_file.read_text()) if report_file.exists() else {}
    row = {"fault": fault, "seed": seed, "exit": proc.returncode,
           "outcome": report.get("outcome", "failed"), "reason": report.get("reason", ""),
           "wall_s": round(wall, 1), "coverage_time_s": report.get("coverage_time_s"),
           "area_fraction": report.get("coverage", {}).get("area_fraction"),
           "cells_at_fault": done.get("cells_at_fault"), "crashed": crashed(run_dir),
           "run_dir": str(run_dir)}
    if fault not in ("none", "hostile") and done:
        row["detection"] = detection(fault, run_dir, mission, done["wall_ns"])
    if fault == "hostile" and report.get("bus"):
        sent = json.loads((run_dir / "hostile.json").read_text()) \
            if (run_dir / "hostile.json").exists() else {}
        row.update(hostile_figures(run_dir, report), hostile_exit=done.get("hostile_exit"),
                   hostile_keys=done.get("hostile_keys"), hostile_sent=sent.get("total", sent))
    if proc.returncode not in (0, 1):
        row["stderr"] = err[-1500:]
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--faults", nargs="+", default=list(FAULTS), choices=FAULTS)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--hostile-count", type=int, default=10_000,
                        help="hostile messages per subscribed key")
    parser.add_argument("--rng-seed", type=int, default=7, help="of the fault moments")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    parser.add_argument("--json", default="bench_faults.json", help="file name in --out")
    args = parser.parse_args(argv)
    RUNS.mkdir(parents=True, exist_ok=True)
    rng = random.Random(args.rng_seed)
    plan = [("none", s) for s in args.seeds] + [(f, s) for f in args.faults for s in args.seeds]
    rows, baseline = [], {}
    for k, (fault, seed) in enumerate(plan, 1):
        row = run(fault, seed, rng, args.hostile_count)
        if fault == "none":
            baseline[seed] = row["coverage_time_s"]
        elif row["coverage_time_s"] is not None and baseline.get(seed) is not None:
            row["time_lost_s"] = round(row["coverage_time_s"] - baseline[seed], 2)
        rows.append(row)
        print(f"[{k}/{len(plan)}] {fault} seed {seed}: {row['outcome']} (exit {row['exit']}), "
              f"coverage {row['area_fraction']}, detection {row.get('detection')}, lost "
              f"{row.get('time_lost_s')} s, crashed {row['crashed']}"
              + (f", accepted beyond sent {row.get('reports_accepted_beyond_sent')}, drops "
                 f"{row.get('drops_counted')}" if fault == "hostile" else ""), flush=True)
    summary = []
    for fault in ["none", *args.faults]:
        group = [r for r in rows if r["fault"] == fault]
        det = [r["detection"] for r in group if r.get("detection") is not None]
        lost = [r["time_lost_s"] for r in group if r.get("time_lost_s") is not None]
        summary.append({"fault": fault, "runs": len(group),
                        "complete": sum(r["outcome"] == "complete" for r in group),
                        "aborted": sum(r["outcome"] == "aborted" for r in group),
                        "min_area_fraction": min((r["area_fraction"] for r in group
                                                  if r["area_fraction"] is not None),
                                                 default=None),
                        "detection_max": max(det) if det else None,
                        "detection_median": statistics.median(det) if det else None,
                        "time_lost_median_s": statistics.median(lost) if lost else None,
                        "crashes": sum(bool(r["crashed"]) for r in group)})
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / args.json).write_text(json.dumps({"runs": rows, "summary": summary},
                                                           indent=2))
    for s in summary:
        print(json.dumps(s))
    return 0


if __name__ == "__main__":
    sys.exit(main())
