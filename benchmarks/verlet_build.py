"""Cost of a Verlet pair-list build and of the start of an RVE update, one thread.

    python benchmarks/verlet_build.py

Every RVE update starts by building its pair list (the committed state keeps only the
pairs with a tangential history, not a Verlet list). Timed here, best of five:

* ``build_pairs`` (2D: the shipped 400-disk and 400-ellipse packings) and
  ``build_pairs3`` (3D: the 500-sphere packing at 100 kPa of the hollow-sphere demo) on
  the packings as shipped, microseconds per build;
* the cost per RVE of an ``apply`` of 1 and of 100 DEM steps (64 RVEs, a random
  symmetric strain of 2e-4 and 10 K): the first is mostly the start of an update (the
  build, the ramp set-up, the homogenisation), the difference the steps.

Writes benchmarks/results/verlet_build.csv and ends with one summary line.
"""
from __future__ import annotations

import csv
import math
import os
import sys
import time
import warnings

import numba
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from dem_kernel import DEMParams, Packing, make_batch, packing_path  # noqa: E402
from dem_kernel.contacts import build_pairs  # noqa: E402
from dem_kernel.contacts3d import build_pairs3  # noqa: E402
from dem_kernel.superellipse import bounding_radii  # noqa: E402

CASES = (("disks_random_400_20kPa.h5", build_pairs), ("ellipses_random_400_20kPa.h5", build_pairs),
         ("spheres_random_500_100kPa_mutest05.h5", build_pairs3))


def time_build(name, build, repeats=5, calls=200):
    """(pairs, best microseconds per build) of the shipped packing ``name``."""
    p = Packing.load(packing_path(name))
    h = np.ascontiguousarray(p.cell, dtype=float)
    s = np.ascontiguousarray(np.linalg.solve(h, p.positions.T).T % 1.0)
    reach = np.ascontiguousarray(p.radius if p.dim == 3 or p.kind == "disk"
                                 else bounding_radii(p.rx, p.ry, p.eps), dtype=float)
    skin = 0.1 * reach.mean()
    cap = 20 * reach.size
    out_i, out_j = np.zeros(cap, np.int32), np.zeros(cap, np.int32)
    head, nxt = np.zeros(4096, np.int32), np.zeros(reach.size, np.int32)
    npair = build(s, reach, h, skin, out_i, out_j, head, nxt)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            build(s, reach, h, skin, out_i, out_j, head, nxt)
        best = min(best, (time.perf_counter() - t0) / calls)
    return npair, 1e6 * best


def time_update(name, steps, n=64, repeats=3):
    """Best microseconds per RVE of an ``apply`` of ``steps`` DEM steps."""
    p = Packing.load(packing_path(name))
    d = p.dim
    rng = np.random.default_rng(0)
    g = rng.normal(size=(n, d, d)) * 2e-4
    g = 0.5 * (g + g.transpose(0, 2, 1))
    T = np.full(n, 10.0)
    b = make_batch(p, n, DEMParams(ftol=1e-300, mu=0.5, beta=1e-4, max_steps=steps))
    b.apply(g, T)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        b.apply(g, T)
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / n


def main():
    warnings.filterwarnings("ignore", message="dem_kernel: .* hit max_steps")
    numba.set_num_threads(1)
    rows = []
    for name, build in CASES:
        npair, us = time_build(name, build)
        one, hundred = time_update(name, 1), time_update(name, 100)
        rows.append(dict(packing=name, pairs=npair, build_us=round(us, 1),
                         update_1_step_us=round(one, 1), update_100_steps_us=round(hundred, 1),
                         us_per_step=round((hundred - one) / 99, 2)))
        print(", ".join(f"{k}={v}" for k, v in rows[-1].items()), flush=True)
    out = os.path.join(os.path.dirname(__file__), "results", "verlet_build.csv")
    os.makedirs(os.path.dirname(out), exist_ok=True)
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print("verlet_build " + " ".join(f"{r['packing'].split('_')[0]}_build_us={r['build_us']}"
                                     for r in rows))


if __name__ == "__main__":
    main()
