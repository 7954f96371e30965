"""``python -m scripts.export_foxglove RUN_DIR``: the run as ``RUN_DIR/foxglove.mcap``, the 3D
scene, the drone table and the mission status as Foxglove messages, from its recording.

Open the file in Foxglove (File > Open local file) with ``docs/foxglove_layout.json``.
Exit 0, or 2 when the run directory holds no recording with a mission configuration.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from common.process import EXIT_OK, EXIT_USAGE


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="scripts/export_foxglove.py",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR")
    parser.add_argument("--out", type=Path, default=None, metavar="FILE",
                        help="where to write (default: RUN_DIR/foxglove.mcap)")
    args = parser.parse_args(argv)
    from scripts.view3d.export import export
    t0 = time.process_time()
    try:
        out, counts = export(args.run_dir, args.out)
    except (OSError, ValueError) as exc:
        print(f"export_foxglove: error: {args.run_dir}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    print(f"export_foxglove: {sum(counts.values())} messages on {len(counts)} topics in {out} "
          f"({time.process_time() - t0:.1f} s CPU)")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
