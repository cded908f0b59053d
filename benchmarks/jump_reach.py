"""How the continuation of jumped RVEs changes results and Newton work: ``--jump-reach``
swept on two runs whose Newton paths matter (docs/performance.md "Bounding the
continuation").

    python benchmarks/jump_reach.py [--reaches 1e9 1.0 0.8 0.75 0.6 0.5] [--quick]

- the 2 x 2 constant-volume column at 5 beta0 (3 cycles of 2 x 2 steps) with the scaled
  tangent, against the paper's scheme (every iterate from its commit, ``--jump-tol 0``,
  element tangent): NSR at the end;
- the anisotropy fast default, RVE B at 5 beta0 (a column that collapses in its first
  heating step): corner u_y after each step and at the end (skipped with ``--quick``).

Writes ``benchmarks/results/jump_reach.csv`` (one row per run) and prints one line per
run: Newton iterations, wall time, and the result.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _runner import run_demo, write_csv  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
COLUMN = ["--cases", "CVR", "--n", "2", "--cycles", "3", "--steps-per-phase", "2",
          "--beta", "5e-5"]
ANISOTROPY = ["--rves", "B", "--beta", "5e-5", "--jump-tol", "0.02"]


def _row(run: str, reach, s: dict, result: str) -> dict:
    """One CSV row of the summary ``s``: Newton work, wall time and its ``result``."""
    c = s["cases"][0]
    return dict(run=run, jump_reach=reach, newton_iterations=c["newton_iterations_total"],
                stalled=c["newton_stalled_steps"], wall_s=round(s["process_wall_s"], 2),
                result=result, value=c[result])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reaches", type=float, nargs="+",
                        default=[1e9, 1.0, 0.8, 0.75, 0.6, 0.5],
                        help="--jump-reach values (1e9: unbounded)")
    parser.add_argument("--quick", action="store_true", help="the column only")
    args = parser.parse_args(argv)
    rows = []
    s = run_demo(COLUMN + ["--jump-tol", "0"], threads=1, demo="granular_column.py")
    rows.append(_row("column CV 5beta0, paper scheme", "-", s, "NSR_end_Pa"))
    for r in args.reaches:
        s = run_demo(COLUMN + ["--tangent", "scaled", "--atol", "100", "--jump-reach",
                               f"{r:g}"], threads=1, demo="granular_column.py")
        rows.append(_row("column CV 5beta0, scaled tangent", r, s, "NSR_end_Pa"))
    if not args.quick:
        for r in args.reaches:
            s = run_demo(ANISOTROPY + ["--jump-reach", f"{r:g}"], threads=1,
                         demo="anisotropy.py")
            rows.append(_row("anisotropy B 5beta0", r, s, "corner_uy_end_m"))
    write_csv(RESULTS / "jump_reach.csv", rows)
    for row in rows:
        print(f"jump_reach {row['run']}, reach {row['jump_reach']}: "
              f"{row['newton_iterations']} Newton its ({row['stalled']} stalled), "
              f"{row['wall_s']} s, {row['result']} = {row['value']:.6g}")


if __name__ == "__main__":
    main()
