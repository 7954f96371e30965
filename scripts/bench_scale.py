"""What a mission costs as the swarm grows (issue 19): N = 1, 3, 5 on the default forest, 10 and
20 on their scale scenarios, each flown as a user flies it (``scripts/launch.py``, no dashboard).

    python scripts/bench_scale.py                       # N = 1 3 5 10 20, seed 0
    python scripts/bench_scale.py --cases 4 --json out.json
    python scripts/bench_scale.py --plot BENCH_DIR      # the figures of a JSON written before

Per case: the CPU of every mission process (world, coordinator, agents, recorder; read
from ``/proc`` while they run, so the launcher's own report and figures are left out) per
drone and control frame, by process kind; the total CPU per frame; the real-time factor and
wall time; coverage time against its lower bound; bus bytes per drone per sim second (every
message of the recording but the wall-clock beats). ``--plot DIR`` draws CPU per drone-frame
and coverage time against N into ``DIR``. The script reads only what every commit since
fd1cd94 writes, so ``scripts/bench_ab.py`` can run it on an older checkout. Linux only.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parent.parent
TICK = os.sysconf("SC_CLK_TCK")
SCENARIOS = {10: "scenarios/scale10.toml", 20: "scenarios/scale20.toml"}
MISSION_ROLES = ("world", "coordinator", "agent", "recorder")
POLL_S = 0.2


def process_cpu(pid: int) -> float | None:
    """CPU seconds (user + system, every thread) of a running process; None once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / TICK


def mission_args(n: int, seed: int) -> list[str]:
    """The launcher's options for case ``n``: its scenario, or the default forest."""
    if n in SCENARIOS:
        return ["--scenario", str(ROOT / SCENARIOS[n]), "--seed", str(seed)]
    return ["--drones", str(n), "--seed", str(seed)]


def fly(n: int, seed: int, run_dir: Path, extra: list[str]) -> dict[str, float]:
    """Fly case ``n`` into ``run_dir``; the CPU seconds of the mission's processes by role,
    last read just before each exited."""
    cmd = [sys.executable, "-m", "scripts.launch", "--no-dashboard",
           "--run-dir", str(run_dir), *mission_args(n, seed), *extra]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    help_text = subprocess.run([*cmd[:3], "--help"], capture_output=True, text=True,
                               cwd=ROOT, env=env).stdout
    if "--no-figures" in help_text:
        cmd.append("--no-figures")
    last: dict[int, tuple[str, float]] = {}
    log = (run_dir.parent / f"{run_dir.name}.launcher.log").open("w")
    with subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=log,
                          stderr=subprocess.STDOUT) as launcher:
        while launcher.poll() is None:
            try:
                rows = json.loads((run_dir / "processes.json").read_text())
            except (OSError, ValueError):
                rows = []
            for row in rows:
                if row.get("role") in MISSION_ROLES and row.get("pid"):
                    cpu = process_cpu(row["pid"])
                    if cpu is not None:
                        last[row["pid"]] = (row["role"], cpu)
            time.sleep(POLL_S)
    log.close()
    by_role: Counter[str] = Counter()
    for role, cpu in last.values():
        by_role[role] += cpu
    return dict(by_role)


def bus_bytes(recording: Path) -> int:
    """Payload bytes of every recorded message but the wall-clock beats."""
    total = 0
    with recording.open("rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            if "/beat/" not in channel.topic:
                total += len(message.data)
    return total


def measure(n: int, seed: int, keep: Path, extra: list[str]) -> dict:
    run_dir = keep / f"n{n}"
    cpu = fly(n, seed, run_dir, extra)
    report = json.loads((run_dir / "report.json").read_text())
    mission = json.loads((run_dir / "mission.json").read_text())
    sim = mission["sim"]
    frames = report["sim_time_s"] * sim["physics_hz"] / sim["steps_per_frame"]
    drones = mission["drones"] + mission["rescuers"]
    timing = report.get("timing", report)  # fd1cd94 kept the wall time at the top level
    total = sum(cpu.values())
    return {
        "n": n, "scouts": mission["drones"], "drones": drones, "outcome": report["outcome"],
        "sim_time_s": report["sim_time_s"], "frames": round(frames),
        "wall_time_s": timing["wall_time_s"], "rtf": timing["real_time_factor"],
        "coverage_time_s": report["coverage_time_s"], "lower_bound_s": report["lower_bound_s"],
        "coverage_over_bound": report["coverage_time_s"] / report["lower_bound_s"],
        "cpu_s": cpu, "cpu_ms_per_frame": 1e3 * total / frames,
        "cpu_ms_per_drone_frame": {role: 1e3 * s / frames / drones for role, s in cpu.items()},
        "bus_bytes_per_drone_s": bus_bytes(run_dir / "recording.mcap")
        / report["sim_time_s"] / drones,
        "contacts": report.get("collisions"), "run_dir": str(run_dir),
    }


def plot(results: list[dict], out: Path) -> list[Path]:
    """CPU per drone-frame by process kind, and coverage time with its bound, against N."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ns = [r["n"] for r in results]
    fig, ax = plt.subplots(figsize=(6, 4))
    for role in MISSION_ROLES:
        ax.plot(ns, [r["cpu_ms_per_drone_frame"].get(role, 0.0) for r in results], "o-",
                label=role)
    ax.plot(ns, [r["cpu_ms_per_frame"] / r["drones"] for r in results], "k.--", label="all")
    ax.set(xlabel="scouts N", ylabel="CPU ms per drone per control frame",
           title="CPU per drone-frame by process kind", xticks=ns)
    cpu_png = _save(fig, ax, out / "scale_cpu.png")
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(ns, [r["coverage_time_s"] for r in results], "o-", label="coverage time")
    ax.plot(ns, [r["lower_bound_s"] for r in results], "s--", label="lower bound")
    ax.plot(ns, [1.5 * r["lower_bound_s"] for r in results], ":", color="grey",
            label="1.5 x lower bound")
    ax.set(xlabel="scouts N (1-5: the 30 m forest; 10: 60 m; 20: 100 m)", ylabel="sim seconds",
           title="Coverage time against N", xticks=ns)
    return [cpu_png, _save(fig, ax, out / "scale_coverage.png")]


def _save(fig: Any, ax: Any, path: Path) -> Path:
    """Legend and grid on ``ax``; ``fig`` written to ``path`` and closed."""
    import matplotlib.pyplot as plt

    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def row(r: dict) -> str:
    per = r["cpu_ms_per_drone_frame"]
    return (f"| {r['n']} | {r['outcome']} | {r['rtf']:.2f} | {r['wall_time_s']:.0f} | "
            f"{per.get('world', 0):.2f} | {per.get('coordinator', 0):.2f} | "
            f"{per.get('agent', 0):.2f} | {per.get('recorder', 0):.2f} | "
            f"{r['cpu_ms_per_frame']:.1f} | "
            f"{r['coverage_time_s']:.1f} / {r['lower_bound_s']:.1f} = "
            f"{r['coverage_over_bound']:.2f}x | {r['bus_bytes_per_drone_s'] / 1e3:.1f} |")


HEADER = ("| N | outcome | RTF | wall s | world | coordinator | agent | recorder | CPU ms/frame | "
          "coverage / bound | bus kB/drone/s |\n|---|---|---|---|---|---|---|---|---|---|---|")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", type=int, nargs="+", default=[1, 3, 5, 10, 20],
                    help="scouts per mission: 10 and 20 fly their scale scenario, the others "
                         "the default forest (default: 1 3 5 10 20)")
    ap.add_argument("--seed", type=int, default=0, help="the missions' seed (default 0)")
    ap.add_argument("--keep", type=Path, default=None,
                    help="keep the run directories here (default: a temporary directory)")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    ap.add_argument("--plot", type=Path, default=None,
                    help="draw the figures into this directory (with --from: of that JSON)")
    ap.add_argument("--from", dest="source", type=Path, default=None,
                    help="plot the results of a JSON written before instead of flying")
    ap.add_argument("launcher", nargs=argparse.REMAINDER,
                    help="-- options for every launcher (e.g. --set sim.max_sim_time_s=600)")
    args = ap.parse_args(argv)
    if any(n < 1 for n in args.cases):
        ap.error("--cases: every case must be at least 1 scout")
    extra = args.launcher[1:] if args.launcher[:1] == ["--"] else args.launcher
    if args.source:
        results = json.loads(args.source.read_text())["cases"]
    else:
        keep = args.keep or Path(tempfile.mkdtemp(prefix="bench-scale-"))
        keep.mkdir(parents=True, exist_ok=True)
        results = []
        print(HEADER, flush=True)
        for n in args.cases:
            t0 = time.monotonic()
            print(f"flying N = {n} into {keep / f'n{n}'} ...", file=sys.stderr, flush=True)
            results.append(measure(n, args.seed, keep, extra))
            print(row(results[-1]), flush=True)
            print(f"  ({time.monotonic() - t0:.0f} s)", file=sys.stderr, flush=True)
    if args.json:
        args.json.write_text(json.dumps({"seed": args.seed, "cases": results,
                                         "by_n": {str(r["n"]): r for r in results}}, indent=1))
    if args.plot:
        args.plot.mkdir(parents=True, exist_ok=True)
        for png in plot(results, args.plot):
            print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
