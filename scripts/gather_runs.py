"""One run directory out of the parts of a swarm flown over several hosts
(``run_swarm.sh --only ... --pki DIR`` on each), with its report, figures and summary.

    .venv/bin/python -m scripts.gather_runs OUT HOST_RUN_DIR [HOST_RUN_DIR ...] [--no-figures]

Copies every host's files into OUT (each process wrote its own: ``world.log``,
``agent_d1.json``, ...), merges what each host's launcher listed (``processes.json``, the
events of ``launcher.json``; a process's entry names the host directory it came from), then
writes ``report.json`` as the launcher does on one host. Exit 0; 2 for a directory that is no
run directory; 1 when the parts do not make a whole mission (the missing file is named).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path
from typing import Any

from common.files import write_json
from scripts.mission import LAUNCHER_RECORD

NAME = "gather_runs"
MERGED = ("processes.json", LAUNCHER_RECORD)


def _json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def gather(out: Path, parts: list[Path]) -> None:
    """Copy the files of ``parts`` into ``out`` (a file two parts hold: the first's, as
    ``mission.json``), merging ``processes.json`` and ``launcher.json``."""
    out.mkdir(parents=True, exist_ok=True)
    processes: list[dict[str, Any]] = []
    events: list[dict[str, Any]] = []
    for part in parts:
        for path in sorted(part.iterdir()):
            target = out / path.name
            if path.name in MERGED or target.exists() or path.name == "pki":
                continue
            if path.is_dir():
                shutil.copytree(path, target)
            else:
                shutil.copy2(path, target)
        processes += [{**p, "host_dir": str(part)} for p in _json(part / "processes.json") or []]
        events += list((_json(part / LAUNCHER_RECORD) or {}).get("events", []))
    write_json(out / "processes.json", processes)
    write_json(out / LAUNCHER_RECORD, {"events": events})


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=f"python -m scripts.{NAME}",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path, help="the run directory to make")
    parser.add_argument("parts", type=Path, nargs="+", metavar="HOST_RUN_DIR")
    parser.add_argument("--no-figures", action="store_true",
                        help="write report.json only (default: the figures and summary.md too)")
    args = parser.parse_args(argv)
    for part in args.parts:
        if not (part / "mission.json").is_file():
            print(f"{NAME}: error: {part} holds no mission.json (not a run directory?)",
                  file=sys.stderr)
            return 2
    gather(args.out, args.parts)
    from scripts.analysis.report import write_figures_and_summary, write_report
    report = write_report(args.out, None, who=NAME)
    if report is None:
        return 1
    if not args.no_figures:
        write_figures_and_summary(args.out, report)
    print(f"{NAME}: mission {report.get('verdict', report.get('outcome'))}; report in "
          f"{args.out / 'report.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
