"""Throughput of the batched DEM kernel (dem_kernel) on the paper's 400-disk RVE.

    python benchmarks/dem_throughput.py            # 1000 RVEs
    python benchmarks/dem_throughput.py --quick    # 64 RVEs, < 1 min
    python benchmarks/dem_throughput.py --dim 3    # 3D spheres (benchmarks/dem_throughput3d.py)

Every RVE gets a small shear-compression increment and runs a fixed number of DEM steps
(ftol = 1e-300, so none stops early). Reported:

* contact evaluations per second per core: Verlet-pair evaluations (the force loop's
  iterations: geometry + contact law for each pair within the skin) / wall time /
  threads; touching contacts per second are printed as well;
* particle-steps per second;
* timings are the best of two runs (the cores may be shared with other work);
* a second disk row, ``heated``: the same RVEs heated by 50 K at zero strain (beta =
  1e-4, 1e-4 strain per ramp step), the state of the paper's hollow disk at its inner
  wall at T0 = 50: the contacts slide, in unpredictable directions, where the first
  row's small shear leaves them sticking;
* bytes per particle of the batch (both states, pair lists, shapes, scratch), against
  the paper's 672 B theoretical (§2.3.4).

Writes benchmarks/results/dem_throughput.csv and ends with one summary line.
"""
from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
import warnings

import numba
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from dem_kernel import DEMParams, Packing, RVEBatch, packing_path  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import dem_throughput3d  # noqa: E402


def run(batch, steps, threads, repeats=2, T=0.0):
    """Time ``steps`` DEM steps of every RVE of ``batch`` on ``threads`` threads: a
    small shear-compression increment (``T`` = 0) or heating by ``T`` at zero strain."""
    numba.set_num_threads(threads)
    n = batch.n_rve
    g = np.zeros((n, 2, 2))
    if T == 0.0:
        g[:, 0, 1] = 1e-5
        g[:, 0, 0] = -1e-5
    T = np.full(n, float(T))
    batch.params.max_steps = 20          # warm-up (compilation, worker scratch)
    batch.apply(g, T)
    batch.params.max_steps = steps
    wall = math.inf
    for rep in range(repeats):            # best of `repeats` (the machine is shared)
        t0 = time.perf_counter()
        r = batch.apply(g, T)
        wall = min(wall, time.perf_counter() - t0)
    npair = batch.trial.npair.astype(float)
    pair_evals = float((npair * r.steps).sum())
    touching = batch._out_t["coordination"] * np.diff(batch.poff) / 2.0
    contact_evals = float((touching * r.steps).sum())
    particle_steps = float((np.diff(batch.poff) * r.steps).sum())
    return dict(threads=threads, n_rve=n, steps=int(r.steps.max()), wall_s=wall,
                pair_evals_per_s=pair_evals / wall,
                pair_evals_per_s_per_core=pair_evals / wall / threads,
                touching_contacts_per_s=contact_evals / wall,
                particle_steps_per_s=particle_steps / wall,
                pairs_per_particle=float(npair.sum() / batch.n_particles))


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--dim" in argv:                    # --dim 3: the sphere benchmark (dem_throughput3d)
        k = argv.index("--dim")
        dim = argv[k + 1] if k + 1 < len(argv) else ""
        if dim not in ("2", "3"):
            raise SystemExit("dem_throughput.py: --dim must be 2 or 3")
        del argv[k:k + 2]
        if dim == "3":
            return dem_throughput3d.main(argv)
    # every RVE runs into max_steps on purpose (ftol = 1e-300): silence that warning
    warnings.filterwarnings("ignore", message="dem_kernel: .* hit max_steps")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="64 RVEs, 500 steps")
    ap.add_argument("--n-rve", type=int, default=None)
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--packing", default=packing_path("disks_random_400_20kPa.h5"))
    args = ap.parse_args(argv)
    n_rve = args.n_rve or (64 if args.quick else 1000)
    steps = args.steps or (500 if args.quick else 1000)
    p = Packing.load(args.packing)
    prm = DEMParams(mu=0.001, ftol=1e-300, max_steps=steps)
    batch = RVEBatch.from_packing(p, n_rve, prm)
    bpp = batch.memory_bytes() / batch.n_particles
    maxthreads = numba.config.NUMBA_NUM_THREADS
    rows = []
    for threads in sorted({1, min(2, maxthreads)}):
        row = run(batch, steps, threads)
        row["bytes_per_particle"] = bpp
        row["state"] = "sheared"
        rows.append(row)
        print(f"threads={threads}: {row['pair_evals_per_s']:.3e} pair evals/s "
              f"({row['pair_evals_per_s_per_core']:.3e} per core), "
              f"{row['touching_contacts_per_s']:.3e} touching contacts/s, "
              f"{row['particle_steps_per_s']:.3e} particle-steps/s, wall {row['wall_s']:.2f} s, "
              f"{row['pairs_per_particle']:.2f} pairs/particle", flush=True)
    hot = RVEBatch.from_packing(p, n_rve, DEMParams(mu=0.001, ftol=1e-300, max_steps=steps,
                                                    beta=1e-4, strain_per_step=1e-4))
    row = run(hot, steps, 1, T=50.0)
    row.update(bytes_per_particle=bpp, state="heated")
    rows.append(row)
    print(f"heated 50 K, threads=1: {row['pair_evals_per_s']:.3e} pair evals/s, "
          f"{row['touching_contacts_per_s']:.3e} touching contacts/s, "
          f"{1e6 * row['wall_s'] / steps / n_rve:.2f} us per RVE step", flush=True)
    # ellipses (aspect 1.5, warm-started common normal), for information
    ell = packing_path("ellipses_random_400_20kPa.h5")
    if os.path.exists(ell):
        pe = Packing.load(ell)
        eb = RVEBatch.from_packing(pe, 8 if args.quick else 64,
                                   DEMParams(mu=0.5, ftol=1e-300, max_steps=200))
        for threads in sorted({1, min(2, maxthreads)}):
            row = run(eb, 200, threads)
            row["bytes_per_particle"] = eb.memory_bytes() / eb.n_particles
            row["shape"] = "ellipse"
            row["state"] = "sheared"
            rows.append(row)
            print(f"ellipses threads={threads}: {row['pair_evals_per_s']:.3e} pair evals/s "
                  f"({row['pair_evals_per_s_per_core']:.3e} per core), "
                  f"{row['particle_steps_per_s']:.3e} particle-steps/s", flush=True)
        hot = RVEBatch.from_packing(pe, 8 if args.quick else 64,
                                    DEMParams(mu=0.5, ftol=1e-300, max_steps=200, beta=1e-4,
                                              strain_per_step=1e-4))
        row = run(hot, 200, 1, T=50.0)
        row.update(bytes_per_particle=eb.memory_bytes() / eb.n_particles, shape="ellipse",
                   state="heated")
        rows.append(row)
        print(f"ellipses heated 50 K, threads=1: {row['pair_evals_per_s']:.3e} pair evals/s, "
              f"{1e6 * row['wall_s'] / 200 / hot.n_rve:.2f} us per RVE step", flush=True)
    for row in rows:
        row.setdefault("shape", "disk")
    out_dir = os.path.join(os.path.dirname(__file__), "results")
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, "dem_throughput.csv")
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[-1]))
        w.writeheader()
        w.writerows(rows)
    disk = [r for r in rows if r["shape"] == "disk" and r["state"] == "sheared"]
    heated = next(r for r in rows if r["state"] == "heated" and r["shape"] == "disk")
    speedup = disk[-1]["pair_evals_per_s"] / disk[0]["pair_evals_per_s"]
    print(f"bytes per particle: {bpp:.1f} (paper theory: 672); csv: {path}")
    print(f"dem_throughput contact_evals_per_s_per_core={rows[0]['pair_evals_per_s_per_core']:.3e} "
          f"speedup_2_threads={speedup:.2f} bytes_per_particle={bpp:.1f} "
          f"heated_touching_per_s_per_core={heated['touching_contacts_per_s']:.3e}")


if __name__ == "__main__":
    main()
