"""Throughput of the batched 3D sphere DEM kernel (dem_kernel.RVEBatch3D) on the
500-sphere RVE (radii 2.5-5 mm, 20 kPa).

    python benchmarks/dem_throughput3d.py            # 256 RVEs, 1000 steps
    python benchmarks/dem_throughput3d.py --quick    # 64 RVEs, 300 steps
    python benchmarks/dem_throughput.py --dim 3      # the same

Every RVE gets a small shear-compression increment and runs a fixed number of DEM steps
(ftol = 1e-300, so none stops early). Reported as in benchmarks/dem_throughput.py:
contact (Verlet-pair) evaluations per second per core, touching contacts per second,
particle-steps per second (best of two runs), the 2-thread speed-up and the bytes per
particle of the batch (both states, pair lists, grains, scratch, responses) after the
frictional (mu = 0.3) trial is committed. A ``heated`` row (one thread): the same RVEs
heated by 50 K at zero strain (beta = 1e-4, 1e-4 strain per ramp step), the state of a
hot wall, where contacts slide and more of them touch (dem_throughput.py's heated row).

Writes benchmarks/results/dem_throughput3d.csv and ends with one summary line.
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

from dem_kernel import DEMParams, Packing, RVEBatch3D, packing_path  # noqa: E402


def run(batch, steps, threads, repeats=2, T=0.0):
    """Best-of-``repeats`` timing of one ``apply`` of ``steps`` DEM steps: a small
    shear-compression increment (``T`` = 0) or heating by ``T`` at zero strain."""
    numba.set_num_threads(threads)
    n = batch.n_rve
    g = np.zeros((n, 3, 3))
    if T == 0.0:
        g[:, 0, 1] = 1e-5
        g[:, 0, 0] = -1e-5
    T = np.full(n, float(T))
    batch.params.max_steps = 20           # warm-up (compilation, worker scratch)
    batch.apply(g, T)
    batch.params.max_steps = steps
    wall = math.inf
    for rep in range(repeats):
        t0 = time.perf_counter()
        r = batch.apply(g, T)
        wall = min(wall, time.perf_counter() - t0)
    npair = batch.trial.npair.astype(float)
    pair_evals = float((npair * r.steps).sum())
    touching = batch.outputs(trial=True)["coordination"] * np.diff(batch.poff) / 2.0
    return dict(threads=threads, n_rve=n, steps=int(r.steps.max()), wall_s=wall,
                pair_evals_per_s=pair_evals / wall,
                pair_evals_per_s_per_core=pair_evals / wall / threads,
                touching_contacts_per_s=float((touching * r.steps).sum()) / wall,
                particle_steps_per_s=float((np.diff(batch.poff) * r.steps).sum()) / wall,
                pairs_per_particle=float(npair.sum() / batch.n_particles))


def main(argv=None):
    warnings.filterwarnings("ignore", message="dem_kernel: .* hit max_steps")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="64 RVEs, 300 steps")
    ap.add_argument("--n-rve", type=int, default=None)
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--packing", default=packing_path("spheres_random_500_20kPa.h5"))
    args = ap.parse_args(argv)
    n_rve = args.n_rve or (64 if args.quick else 256)
    steps = args.steps or (300 if args.quick else 1000)
    p = Packing.load(args.packing)
    batch = RVEBatch3D.from_packing(p, n_rve, DEMParams(mu=0.3, ftol=1e-300, max_steps=steps))
    rows = []
    for threads in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
        row = run(batch, steps, threads)
        rows.append(row)
        print(f"threads={threads}: {row['pair_evals_per_s']:.3e} pair evals/s "
              f"({row['pair_evals_per_s_per_core']:.3e} per core), "
              f"{row['touching_contacts_per_s']:.3e} touching contacts/s, "
              f"{row['particle_steps_per_s']:.3e} particle-steps/s, wall {row['wall_s']:.2f} s, "
              f"{row['pairs_per_particle']:.2f} pairs/particle", flush=True)
    for row in rows:
        row["state"] = "sheared"
    hot = RVEBatch3D.from_packing(p, n_rve, DEMParams(mu=0.3, ftol=1e-300, max_steps=steps,
                                                      beta=1e-4, strain_per_step=1e-4))
    heated = dict(run(hot, steps, 1, T=50.0), state="heated")
    print(f"heated 50 K, threads=1: {heated['pair_evals_per_s']:.3e} pair evals/s, "
          f"{heated['touching_contacts_per_s']:.3e} touching contacts/s, "
          f"{1e6 * heated['wall_s'] / steps / n_rve:.2f} us per RVE step", flush=True)
    # memory with the frictional trial committed (the committed state keeps the pairs
    # that carry a tangential history: more of them than in the frictionless packing)
    batch.commit()
    bpp = batch.memory_bytes() / batch.n_particles
    rows.append(heated)
    for row in rows:
        row["bytes_per_particle"] = bpp
    out_dir = os.path.join(os.path.dirname(__file__), "results")
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, "dem_throughput3d.csv")
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    speedup = rows[-2]["pair_evals_per_s"] / rows[0]["pair_evals_per_s"]
    print(f"bytes per particle: {bpp:.1f}; csv: {path}")
    print(f"dem_throughput3d contact_evals_per_s_per_core="
          f"{rows[0]['pair_evals_per_s_per_core']:.3e} speedup_2_threads={speedup:.2f} "
          f"bytes_per_particle={bpp:.1f} "
          f"heated_touching_per_s_per_core={heated['touching_contacts_per_s']:.3e}")


if __name__ == "__main__":
    main()
