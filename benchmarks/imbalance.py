"""DEM work imbalance between MPI ranks with today's partition (issue #14, item 3, the
measurement only): each of the four demos under ``mpirun -n 2`` (or ``--ranks``), the
DEM steps of every rank counted by the run's timers (``summary.json`` breakdown,
``per_rank_dem_steps``), and max / mean over the ranks, of the steps and of the DEM time.

    scripts/in-env python3 benchmarks/imbalance.py [--ranks 2] [--quick]

``--quick``: shorter runs (the column: one cycle of CSR and CVR; anisotropy: RVE A).
Each demo runs with its default partition (the hollow disk: angular sectors; the others: DOLFINx's
graph partitioner). Writes ``benchmarks/results/imbalance.csv`` and prints one line.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from _runner import run_demo, write_csv

RESULTS = Path(__file__).resolve().parent / "results"
DEMOS = {                      # demo: (options, --quick options)
    "hollow_disk.py": ([], []),
    "granular_column.py": ([], ["--cycles", "1", "--cases", "CSR", "CVR"]),
    "anisotropy.py": ([], ["--rves", "A"]),
    "bar_1d.py": ([], []),
}


def imbalance(values) -> float:
    """max / mean (1: balanced; 0 work: 1)."""
    mean = sum(values) / len(values)
    return max(values) / mean if mean > 0 else 1.0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ranks", type=int, default=2, help="MPI ranks (default 2)")
    parser.add_argument("--quick", action="store_true", help="shorter runs")
    args = parser.parse_args(argv)
    rows = []
    for demo, (opts, quick) in DEMOS.items():
        s = run_demo(quick if args.quick else opts, ranks=args.ranks, demo=demo)
        b = s["breakdown"]
        steps = b["per_rank_dem_steps"]
        dem_t = [r["dem_ramp"] + r["dem_relaxation"] for r in b["per_rank_time_s"]]
        rows.append(dict(demo=demo.removesuffix(".py"), ranks=args.ranks,
                         steps_per_rank=" ".join(map(str, steps)),
                         steps_imbalance=round(imbalance(steps), 4),
                         dem_time_imbalance=round(imbalance(dem_t), 4),
                         wall_s=round(b["wall_s"], 2)))
        print(f"  {rows[-1]}", flush=True)
    write_csv(RESULTS / "imbalance.csv", rows)
    print("imbalance " + " ".join(f"{r['demo']}={r['steps_imbalance']:.3f}" for r in rows)
          + f" (max/mean DEM steps over {args.ranks} ranks)")


if __name__ == "__main__":
    main()
