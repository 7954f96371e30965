"""What the 3D view costs: issue 20's benchmark.

    python -m scripts.bench_foxglove [--seed 0] [--runs 3] [--json FILE]

Flies the default mission ``--runs`` times without and with the live view (``--foxglove``, a
Foxglove WebSocket client subscribed to every channel all along), alternating (none, view,
none, view, ...), and compares the real-time factors of the two series. Then, on the last
run's directory, times the export (``foxglove.mcap``) and the animation (``mission.mp4``) in
CPU seconds (this process, plus ffmpeg for the animation).
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from common.bus_layout import free_port
from scripts.bench_determinism import ROOT, fly, real_time_factor
from scripts.view3d.client import Collector


def fly_with_view(run_dir: Path, seed: int) -> tuple[dict[str, Any], int]:
    """The default mission with the live view and a client: its report and the messages the
    client received."""
    port = free_port()
    client = Collector(f"ws://127.0.0.1:{port}").start()
    try:
        _, report = fly(ROOT, seed, run_dir, "--foxglove", str(port))
    finally:
        client.join(30)
        client.stop()
    if client.error is not None:
        raise RuntimeError(f"the client failed: {client.error}")
    return report, len(client.messages)


def cpu_s() -> float:
    """CPU seconds [s] of this process and its waited-for children so far."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(
        resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def views(run_dir: Path) -> dict[str, Any]:
    """CPU [s] and output of the export and of the animation of ``run_dir``."""
    from scripts.view3d.animate import write_animation
    from scripts.view3d.export import export
    t0 = cpu_s()
    out, counts = export(run_dir)
    t1 = cpu_s()
    animation = write_animation(run_dir)
    t2 = cpu_s()
    return {"export_cpu_s": round(t1 - t0, 2), "export_messages": sum(counts.values()),
            "export_mb": round(out.stat().st_size / 1e6, 2),
            "animation_cpu_s": round(t2 - t1, 2), "animation_frames": animation.frames,
            "animation_mb": round(animation.path.stat().st_size / 1e6, 2),
            "animation_sim_s": round(animation.sim_s, 2)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--runs", type=int, default=3, help="runs per series (default 3)")
    parser.add_argument("--json", type=Path, default=None, metavar="FILE")
    args = parser.parse_args(argv)
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="bench_foxglove_") as scratch:
        last = None
        for run in range(args.runs):
            for view in (False, True):
                run_dir = Path(scratch) / f"{'view' if view else 'none'}-{run}"
                t0 = time.monotonic()
                if view:
                    report, received = fly_with_view(run_dir, args.seed)
                else:
                    _, report = fly(ROOT, args.seed, run_dir)
                    received = 0
                rows.append({"view": view, "run": run, "rtf": real_time_factor(report),
                             "wall_s": round(time.monotonic() - t0, 1),
                             "coverage_time_s": report.get("coverage_time_s"),
                             "client_messages": received})
                print(json.dumps(rows[-1]), flush=True)
                last = run_dir
        assert last is not None
        made = views(last)
    print(json.dumps(made), flush=True)
    none = [r["rtf"] for r in rows if not r["view"]]
    view = [r["rtf"] for r in rows if r["view"]]
    ratio = statistics.median(view) / statistics.median(none)
    print(f"real-time factor: without {none}, with the view {view}; median with / without "
          f"{ratio:.3f}")
    if args.json is not None:
        args.json.write_text(json.dumps({"runs": rows, "views": made, "rtf_ratio": ratio},
                                        indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
