"""Idle RVEs kept on disk (paper §2.3.4): memory released by ``RVEBatch.page_out`` and
the cost of reading the states back, for a file-backed batch of 400-disk RVEs.

    python benchmarks/paging.py [--n-rve 1024] [--storage DIR]

Three batches see the same load step (1e-3 compression + shear, 25 K): in memory, file
backed, and file backed with every RVE paged out before the step. Printed: process RSS
after set-up, after ``page_out`` and after the step; wall time of the step. Writes
``benchmarks/results/paging.csv``.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import dem_kernel
from dem_kernel import DEMParams, RVEBatch

RESULTS = Path(__file__).resolve().parent / "results"


def rss() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-rve", type=int, default=1024)
    ap.add_argument("--storage", default=None, help="folder of the backing files (default: "
                                                    "a temporary folder next to the repo)")
    args = ap.parse_args()
    pk = dem_kernel.Packing.load(dem_kernel.packing_path("disks_random_400_20kPa.h5"))
    n = args.n_rve
    g = np.zeros((n, 2, 2))
    g[:, 0, 0] = -1e-3
    g[:, 0, 1] = 5e-4
    T = np.full(n, 25.0)
    prm = DEMParams(ftol=1e-3, strain_per_step=1e-4)
    RVEBatch.from_packing(pk, 2, prm).apply(g[:2], T[:2])          # compile / load cache
    rows = []
    tmp = None if args.storage else tempfile.TemporaryDirectory(
        dir=Path(__file__).resolve().parents[2])
    root = args.storage or tmp.name
    for mode in ("memory", "file", "file, paged out"):
        r0 = rss()
        b = RVEBatch.from_packing(pk, n, prm, storage=None if mode == "memory" else root)
        r1 = rss()
        released = b.page_out() if mode == "file, paged out" else 0
        r2 = rss()
        t = time.perf_counter()
        res = b.apply(g, T)
        wall = time.perf_counter() - t
        b.commit()
        r3 = rss()
        row = dict(mode=mode, n_rve=n, particles=b.n_particles,
                   batch_MB=round(b.memory_bytes() / 1e6, 1),
                   rss_setup_MB=round((r1 - r0) / 1e6, 1), released_MB=round(released / 1e6, 1),
                   rss_after_page_out_MB=round((r2 - r0) / 1e6, 1),
                   rss_after_step_MB=round((r3 - r0) / 1e6, 1), step_s=round(wall, 3),
                   dem_steps=int(res.steps.sum()))
        rows.append(row)
        print(", ".join(f"{k}={v}" for k, v in row.items()), flush=True)
        del b, res
    if tmp is not None:
        tmp.cleanup()
    RESULTS.mkdir(exist_ok=True)
    with open(RESULTS / "paging.csv", "w") as f:
        f.write(",".join(rows[0]) + "\n")
        for r in rows:
            f.write(",".join(str(v) for v in r.values()) + "\n")


if __name__ == "__main__":
    main()
