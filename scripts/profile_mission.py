"""Where does a mission's CPU go? Every process of one mission sampled by py-spy (issue 19).

    python scripts/profile_mission.py                    # the default mission, seed 7
    python scripts/profile_mission.py --seed 0 --top 12 -- --drones 5

Launches the mission (``scripts.launch``, no dashboard, no figures), attaches ``py-spy record``
to every process as soon as the launcher lists it (``processes.json``), without pausing it
(``--nonblocking``, 100 Hz, busy threads only), and prints per process the functions that
held the CPU the most: self samples (the function itself running) and total samples (it or
what it called), as a share of the process's busy samples. The raw stacks stay in
``RUN_DIR/profile/``. Options after ``--`` go to the launcher.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FRAME = re.compile(r"^(?P<name>.*?) \((?P<file>[^():]+)(?::\d+)?\)$")


def py_spy() -> str:
    found = shutil.which("py-spy") or str(Path(sys.executable).with_name("py-spy"))
    if not Path(found).exists():
        sys.exit("profile_mission: py-spy is not installed (pip install py-spy)")
    return found


def where(frame: str) -> str:
    """``function (module path)`` of one raw py-spy frame, the line number left out."""
    m = FRAME.match(frame.strip())
    if m is None:
        return frame.strip()
    path = Path(m["file"])
    try:
        path = path.relative_to(ROOT)
    except ValueError:
        parts = path.parts
        path = Path(*parts[parts.index("site-packages") + 1:]) if "site-packages" in parts \
            else Path(path.name)
    return f"{m['name']} ({path})"


def summarise(raw: Path, top: int) -> tuple[int, list[tuple[str, int, int]]]:
    """Busy samples, and the ``top`` functions by self samples: (where, self, total)."""
    own: Counter[str] = Counter()
    total: Counter[str] = Counter()
    samples = 0
    for line in raw.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        if not stack or not count.isdigit():
            continue
        n = int(count)
        frames = [where(f) for f in stack.split(";")[1:]]  # the first is the thread
        if not frames:
            continue
        samples += n
        own[frames[-1]] += n
        for f in set(frames):
            total[f] += n
    return samples, [(f, own[f], total[f]) for f, _ in own.most_common(top)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--top", type=int, default=8, help="functions per process (default 8)")
    ap.add_argument("--run-dir", type=Path, default=None,
                    help="where the run goes (default: a temporary directory, kept)")
    ap.add_argument("launch", nargs="*", help="more launcher options (after --)")
    args = ap.parse_args()
    spy = py_spy()
    run_dir = args.run_dir or Path(tempfile.mkdtemp(prefix="profile_mission_"))
    profile = run_dir / "profile"
    mission = f"p{uuid.uuid4().hex[:10]}"
    launcher = subprocess.Popen(
        [sys.executable, "-P", "-m", "scripts.launch", "--no-dashboard", "--no-figures",
         "--seed", str(args.seed), "--mission", mission, "--run-dir", str(run_dir),
         *args.launch], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    spies: dict[str, subprocess.Popen[bytes]] = {}
    manifest = run_dir / "processes.json"
    while launcher.poll() is None:
        if manifest.exists():
            try:
                listed = json.loads(manifest.read_text())
            except json.JSONDecodeError:
                listed = []  # being written
            for p in listed:
                if p["id"] not in spies:
                    profile.mkdir(parents=True, exist_ok=True)
                    spies[p["id"]] = subprocess.Popen(
                        [spy, "record", "--pid", str(p["pid"]), "--rate", "100",
                         "--nonblocking", "--format", "raw",
                         "--output", str(profile / f"{p['id']}.txt")],
                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                    print(f"profiling {p['role']} {p['id']} (pid {p['pid']})", flush=True)
        time.sleep(0.2)
    for proc in spies.values():
        proc.wait(timeout=60)
    if launcher.returncode != 0:
        print(f"the mission failed (exit {launcher.returncode}):\n{launcher.stderr.read()}")
    report = json.loads((run_dir / "report.json").read_text())
    print(f"\nmission {report.get('outcome')}, {report.get('sim_time_s')} s sim, "
          f"{report.get('timing', {}).get('real_time_factor')}x real time; run in {run_dir}\n")
    for node in sorted(spies):
        raw = profile / f"{node}.txt"
        if not raw.exists():
            continue
        samples, rows = summarise(raw, args.top)
        print(f"**{node}** ({samples} busy samples at 100 Hz: {samples / 100:.1f} s of CPU)\n")
        print("| function | self | total |\n|---|---|---|")
        for f, own, total in rows:
            print(f"| `{f}` | {100 * own / samples:.1f} % | {100 * total / samples:.1f} % |")
        print()
    return 0 if launcher.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
