"""DEM work imbalance between MPI ranks, mesh partition against cost balancing (issue
#14, item 3): each of the four 2D demos under ``mpirun -n R`` with
``--balance mesh`` (each rank computes the Gauss points of its own cells: DOLFINx's
graph partition; the hollow disk with ``--partition graph`` too) and ``--balance cost``
(RVE updates spread by their DEM cost, :mod:`fe2dem.balance`), the DEM steps each rank
ran counted by the run's timers (``summary.json`` breakdown, ``per_rank_dem_steps``),
and max / mean over the ranks. ``--efficiency``: also the two-rank
efficiency wall(1) / (2 wall(2)) of each demo with one Numba thread per rank (one core
against two; the runs' own wall time, imports left out), and the same without the
breakdown's ``rest`` (mesh, set-up, Numba cache loads, Newton bookkeeping: a fixed
second or two that dominates the demos' short fast defaults).

    scripts/in-env python3 benchmarks/imbalance.py [--ranks 2 8 32] [--balance mesh cost]
                                                  [--efficiency] [--quick] [--demos ...]

Two ranks: each demo's default settings (``--quick``: the column one cycle of CSR and
CVR, anisotropy RVE A). More ranks run oversubscribed on the machine's cores (the step
counts, not the times, are the point) with small settings on finer meshes (500-4600
Gauss points, so that 32 ranks have 8-140 each) and few steps. Writes
``benchmarks/results/imbalance.csv`` (and ``imbalance_efficiency.csv``) and prints one
line per rank count.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from _runner import run_demo, write_csv

from fe2dem.balance import imbalance

RESULTS = Path(__file__).resolve().parent / "results"
#: demo: (options at 2 ranks, --quick options, options at more ranks)
DEMOS = {
    "hollow_disk.py": (["--partition", "graph"], ["--partition", "graph", "--T0", "25"],
                       ["--partition", "graph", "--T0", "25", "--n-radial", "8",
                        "--n-circ", "64"]),
    "granular_column.py": ([], ["--cycles", "1", "--cases", "CSR", "CVR"],
                           ["--cycles", "1", "--cases", "CSR", "--n", "16",
                            "--steps-per-phase", "1"]),
    "anisotropy.py": ([], ["--rves", "A"],
                      ["--rves", "A", "--n", "8", "--steps-per-phase", "1"]),
    "bar_1d.py": ([], [], ["--cases", "1", "--nx", "256", "--t-end", "0.03",
                           "--times", "0.03"]),
}


def options(demo: str, ranks: int, quick: bool) -> list[str]:
    two, fast, many = DEMOS[demo]
    return many if ranks > 2 else (fast if quick else two)


def measure(demo: str, ranks: int, balance: str, quick: bool) -> dict:
    """One run, one Numba thread per rank (what dem_kernel gives each rank of an mpirun
    on this node anyway; the one-rank run of ``--efficiency`` then uses one core)."""
    s = run_demo(options(demo, ranks, quick) + ["--balance", balance], ranks=ranks,
                 demo=demo, threads=1)
    b = s["breakdown"]
    steps = b.get("per_rank_dem_steps", [sum(b["dem_steps"].values())])
    return dict(demo=demo.removesuffix(".py"), ranks=ranks, balance=balance,
                steps_imbalance=round(imbalance(steps), 4), total_steps=sum(steps),
                wall_s=round(b["wall_s"], 2), rest_s=round(b["time_s"]["rest"], 2),
                steps_per_rank=" ".join(map(str, steps)))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ranks", type=int, nargs="+", default=[2],
                        help="MPI rank counts (default 2; more than the cores: "
                             "oversubscribed, small settings)")
    parser.add_argument("--balance", nargs="+", choices=("mesh", "cost"),
                        default=["mesh", "cost"], help="partitions of the DEM work")
    parser.add_argument("--efficiency", action="store_true",
                        help="also 1 rank: two-rank efficiency (1 thread per rank, --balance cost)")
    parser.add_argument("--quick", action="store_true", help="shorter 2-rank runs")
    parser.add_argument("--demos", nargs="+", choices=[d.removesuffix(".py") for d in DEMOS],
                        default=None, help="the demos to run (default all four)")
    args = parser.parse_args(argv)
    demos = [d for d in DEMOS if args.demos is None or d.removesuffix(".py") in args.demos]
    if any(r < 2 for r in args.ranks):
        parser.error("--ranks: give rank counts >= 2")
    rows, eff = [], []
    for ranks in args.ranks:
        for demo in demos:
            for balance in args.balance:
                rows.append(measure(demo, ranks, balance, args.quick))
                print(f"  {rows[-1]}", flush=True)
        print(f"imbalance {ranks} ranks " + " ".join(
            f"{r['demo']}[{r['balance']}]={r['steps_imbalance']:.3f}" for r in rows
            if r["ranks"] == ranks) + " (max/mean DEM steps per rank)", flush=True)
    if args.efficiency:             # one core against two
        for demo in demos:
            one = measure(demo, 1, "cost", args.quick)
            two = next((r for r in rows if r["ranks"] == 2 and r["balance"] == "cost"
                        and r["demo"] == one["demo"]), None) or measure(demo, 2, "cost",
                                                                         args.quick)
            work_1, work_2 = (r["wall_s"] - r["rest_s"] for r in (one, two))
            eff.append(dict(demo=one["demo"], wall_1_s=one["wall_s"], wall_2_s=two["wall_s"],
                            efficiency=round(one["wall_s"] / (2 * two["wall_s"]), 3),
                            work_efficiency=round(work_1 / (2 * work_2), 3),
                            steps_imbalance_2=two["steps_imbalance"]))
            print(f"  {eff[-1]}", flush=True)
        write_csv(RESULTS / "imbalance_efficiency.csv", eff)
        print("efficiency_2_ranks " + " ".join(
            f"{e['demo']}={e['efficiency']:.2f}/{e['work_efficiency']:.2f}" for e in eff)
            + " (balance cost; whole run / without the set-up and bookkeeping 'rest')")
    write_csv(RESULTS / "imbalance.csv", rows)


if __name__ == "__main__":
    main()
