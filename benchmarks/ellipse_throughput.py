"""Throughput of the DEM kernel on 400-ellipse and 400-superellipse RVEs.

    python benchmarks/ellipse_throughput.py             # 64 RVEs x 500 steps per packing
    python benchmarks/ellipse_throughput.py --quick     # 8 RVEs x 200 steps
    python benchmarks/ellipse_throughput.py --kernel DIR --label baseline
                                                        # another copy of dem_kernel

Same conventions as ``dem_throughput.py``: every RVE gets a small shear-compression
increment and runs a fixed number of DEM steps (ftol = 1e-300, none stops early); the
wall time is the best of ``--repeats`` runs, with one thread and with two. Reported per
packing and thread count:

* Verlet-pair evaluations per second per core (the force loop's iterations: geometry and
  contact law of every pair within the skin, touching or not) / wall time / threads;
* touching contacts per second per core (contacts at the end of the run x steps);
* particle-steps per second;
* pair evaluations per CPU second of the process (``time.process_time``), a rate less
  sensitive than the wall time to other work on shared cores.

Packings: the shipped ``ellipses_random_400_20kPa.h5`` (aspect 1.5, eps = 1) and
``ellipses_horizontal_400_20kPa.h5``, and a superellipse packing made with the same
recipe at eps = 0.7 (``random_ellipse_packing(..., eps=0.7, seed=403)``), written once to
``benchmarks/results/superellipses_random_400_20kPa_eps07.h5`` and reused, so that two
versions of the kernel (``--kernel``) run on identical work.

Writes ``benchmarks/results/ellipse_throughput[_LABEL].csv`` and ends with one line
``ellipse_throughput pair_evals_per_s_per_core=... touching_per_s_per_core=...
speedup_2_threads=...`` (ellipses_random, one thread; speed-up of two threads).
"""
from __future__ import annotations

import argparse
import csv
import os
import sys
import warnings

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
SUPER = os.path.join(RESULTS, "superellipses_random_400_20kPa_eps07.h5")


def _import_kernel(kernel_dir):
    """Put the folder holding ``dem_kernel`` first on the path (this checkout by default)."""
    sys.path.insert(0, os.path.abspath(kernel_dir or os.path.join(HERE, "..")))
    import dem_kernel
    return dem_kernel


def superellipse_packing(dk, path=SUPER):
    """The eps = 0.7 benchmark packing: read from ``path``, made (and saved) if missing."""
    if not os.path.exists(path):
        from dem_kernel.packing import random_ellipse_packing
        p = random_ellipse_packing(n=400, a_min=2.5e-3, a_max=5.0e-3, aspect=1.5, eps=0.7,
                                   orientation="random", stress=20e3, mu_prep=0.5, seed=403)
        p.meta["mu_test"] = 0.5
        os.makedirs(os.path.dirname(path), exist_ok=True)
        p.save(path)
    return dk.Packing.load(path)


def measure(dk, packing, n_rve, steps, threads, repeats):
    """Best-of-``repeats`` rates of ``n_rve`` copies of ``packing`` over ``steps`` steps."""
    import math
    import time

    import numba
    import numpy as np
    numba.set_num_threads(threads)
    batch = dk.RVEBatch.from_packing(packing, n_rve,
                                     dk.DEMParams(mu=0.5, ftol=1e-300, max_steps=20))
    g = np.zeros((n_rve, 2, 2))
    g[:, 0, 1] = 1e-5
    g[:, 0, 0] = -1e-5
    T = np.zeros(n_rve)
    batch.apply(g, T)                      # warm-up: compilation, worker scratch
    batch.params.max_steps = steps
    wall = cpu = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        c0 = time.process_time()
        r = batch.apply(g, T)
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    sizes = np.diff(batch.poff)
    pair_evals = float((batch.trial.npair * r.steps).sum())
    touching = float((batch._out_t["coordination"] * sizes / 2.0 * r.steps).sum())
    return dict(threads=threads, n_rve=n_rve, steps=int(r.steps.max()), wall_s=wall,
                pair_evals_per_s_per_core=pair_evals / wall / threads,
                touching_per_s_per_core=touching / wall / threads,
                pair_evals_per_cpu_s=pair_evals / cpu,
                particle_steps_per_s=float((sizes * r.steps).sum()) / wall,
                pairs_per_particle=float(batch.trial.npair.sum() / batch.n_particles),
                touching_fraction=touching / pair_evals,
                all_full_steps=bool((r.status == 1).all()),
                stress_check=float(r.stress[:, 0, 0].mean()))


def main(argv=None):
    warnings.filterwarnings("ignore", message="dem_kernel: .* hit max_steps")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="8 RVEs x 200 steps")
    ap.add_argument("--n-rve", type=int, default=None)
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--kernel", default=None,
                    help="folder holding the dem_kernel package to time (default: this checkout)")
    ap.add_argument("--label", default="", help="suffix of the CSV file name")
    ap.add_argument("--packings", default="random,horizontal,super07",
                    help="comma-separated subset of random, horizontal, super07")
    args = ap.parse_args(argv)
    n_rve = args.n_rve or (8 if args.quick else 64)
    steps = args.steps or (200 if args.quick else 500)
    if n_rve < 1 or steps < 1 or args.repeats < 1:
        raise SystemExit("--n-rve, --steps and --repeats must be >= 1")
    names = [s for s in args.packings.split(",") if s]
    known = {"random", "horizontal", "super07"}
    if not names or not set(names) <= known:
        raise SystemExit(f"--packings: a comma-separated subset of {', '.join(sorted(known))}")
    dk = _import_kernel(args.kernel)
    import numba
    print(f"dem_kernel from {os.path.dirname(dk.__file__)}", flush=True)
    rows = []
    for name in names:
        if name == "super07":
            pk = superellipse_packing(dk)
        else:
            pk = dk.Packing.load(dk.packing_path(f"ellipses_{name}_400_20kPa.h5"))
        for threads in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
            row = dict(packing=name, label=args.label or "current",
                       **measure(dk, pk, n_rve, steps, threads, args.repeats))
            rows.append(row)
            print(f"{name} threads={threads}: {row['pair_evals_per_s_per_core']:.3e} pair "
                  f"evals/s/core, {row['touching_per_s_per_core']:.3e} touching/s/core, "
                  f"{row['particle_steps_per_s']:.3e} particle-steps/s, wall "
                  f"{row['wall_s']:.2f} s ({row['pair_evals_per_cpu_s']:.3e} pair evals per CPU "
                  f"second), {row['pairs_per_particle']:.2f} pairs/particle, "
                  f"mean sigma_xx {row['stress_check']:.6e} Pa",
                  flush=True)
    os.makedirs(RESULTS, exist_ok=True)
    path = os.path.join(RESULTS, f"ellipse_throughput{'_' + args.label if args.label else ''}.csv")
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    first = [r for r in rows if r["packing"] == names[0]]
    speedup = (first[-1]["pair_evals_per_s_per_core"] * first[-1]["threads"]
               / first[0]["pair_evals_per_s_per_core"])
    print(f"csv: {path}")
    print(f"ellipse_throughput packing={names[0]} "
          f"pair_evals_per_s_per_core={first[0]['pair_evals_per_s_per_core']:.3e} "
          f"touching_per_s_per_core={first[0]['touching_per_s_per_core']:.3e} "
          f"speedup_2_threads={speedup:.2f}")


if __name__ == "__main__":
    main()
