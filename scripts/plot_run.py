"""Figures and summary of one mission run: the four PNG figures of ``scripts.analysis.figures``
(the paper's Fig. 1 and Fig. 2, coverage against time, the rescue path against the optimum)
and ``summary.md`` (``scripts.analysis.summary``), written into the run directory.

    .venv/bin/python scripts/plot_run.py RUN_DIR [--seed N]

Reads only files of the run directory: ``report.json``, or, when it is missing, the report
built from the other files (``scripts.analysis.evaluation.evaluate_run``, without the wall time).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from scripts.analysis.evaluation import evaluate_run
from scripts.analysis.figures import load_run, map_paths_figure, write_figures
from scripts.analysis.summary import write_summary


def fig1(run_dir: Path, out: Path) -> Path:
    """Only the paper's Fig. 1 of ``run_dir``, into ``out`` (kept for scripts/bench_coverage)."""
    return map_paths_figure(load_run(run_dir), out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--seed", type=int, default=0, help="seed of Fig. 2's RRT* (default 0)")
    args = parser.parse_args(argv)
    run_dir: Path = args.run_dir
    if not (run_dir / "map.npz").exists():
        print(f"plot_run: error: {run_dir} holds no map.npz (not a run directory?)",
              file=sys.stderr)
        return 2
    saved = run_dir / "report.json"
    report = json.loads(saved.read_text()) if saved.exists() else evaluate_run(run_dir)
    figures = write_figures(run_dir, report, seed=args.seed)
    for path in [*figures, write_summary(run_dir, report, figures)]:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
