"""What the run's timers (fe2dem.timing) cost: the hollow disk fast default with and
without them, side by side (alternating runs, ``FE2DEM_TIMERS=off`` for "without"), and
the cost of one section (enter + exit) times the sections a run enters.

    python benchmarks/timer_overhead.py [--repeats 3] [-- demo options]

Writes ``benchmarks/results/timer_overhead.csv`` (one row per run) and prints one line:
the median wall times of the run (RunFolder ``wall_s``) and of its load step with and
without the timers, their difference, and the estimate sections x cost per section.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _runner import run_demo, write_csv  # noqa: E402
from fe2dem.timing import Timers  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


def section_cost(n: int = 200_000) -> float:
    """Seconds per ``with timers("data"):`` (enter and exit, nested in another)."""
    t = Timers()
    with t("dem"):
        start = time.perf_counter()
        for _ in range(n):
            with t("data"):
                pass
        return (time.perf_counter() - start) / n


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs of each kind")
    parser.add_argument("options", nargs="*", help="hollow disk options (after --)")
    args = parser.parse_args(argv)
    rows = []
    for k in range(args.repeats):
        for timers in ("on", "off"):
            s = run_demo(args.options, env={"FE2DEM_TIMERS": timers})
            rows.append(dict(repeat=k, timers=timers, run_wall_s=s["run"]["wall_s"],
                             step_wall_s=sum(c["step_wall_s"] for c in s["cases"]),
                             process_wall_s=s["process_wall_s"],
                             sections=s["breakdown"]["sections_entered"]))
    write_csv(RESULTS / "timer_overhead.csv", rows)
    med = {(kind, key): statistics.median(r[key] for r in rows if r["timers"] == kind)
           for kind in ("on", "off") for key in ("run_wall_s", "step_wall_s")}
    cost = section_cost()
    n = max(r["sections"] for r in rows)
    print(f"timers on / off (median of {args.repeats}): run {med['on', 'run_wall_s']:.3f} / "
          f"{med['off', 'run_wall_s']:.3f} s ({100 * (med['on', 'run_wall_s'] / med['off', 'run_wall_s'] - 1):+.1f} %), "
          f"load step {med['on', 'step_wall_s']:.3f} / {med['off', 'step_wall_s']:.3f} s "
          f"({100 * (med['on', 'step_wall_s'] / med['off', 'step_wall_s'] - 1):+.1f} %); "
          f"{n} sections x {1e6 * cost:.2f} us = {1e3 * n * cost:.3f} ms per run")


if __name__ == "__main__":
    main()
