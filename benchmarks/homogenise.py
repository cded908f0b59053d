"""Cost of the homogenisation (Eqs. 17, 18, 13 and the fabrics) per RVE.

A batch of each shipped 400-disk (friction 0.5), 400-ellipse and 500-sphere packing
takes one small compression-shear and heating update; then its trial state is
homogenised again and again (``_homogenise``, the pass an ``apply`` ends with), one
thread, best of 30 calls. Printed: microseconds per RVE and per pair.

    python benchmarks/homogenise.py

Writes ``benchmarks/results/homogenise.csv``.
"""
from __future__ import annotations

import os
import sys
import time
import warnings
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from dem_kernel import DEMParams, Packing, make_batch, packing_path  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _runner import write_csv  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
PACKINGS = ("disks_random_400_20kPa_mu05.h5", "ellipses_horizontal_400_20kPa.h5",
            "spheres_random_500_20kPa_mu05.h5")


def main():
    warnings.filterwarnings("ignore", message="dem_kernel: .* hit max_steps")
    numba.set_num_threads(1)
    rows = []
    for name in PACKINGS:
        p = Packing.load(packing_path(name))
        n = 32
        b = make_batch(p, n, DEMParams(mu=0.5, beta=1e-5, ftol=1e-3))
        d = p.dim
        g = np.zeros((n, d, d))
        g[:, 0, 0] = -1e-4
        g[:, 0, 1] = 5e-5
        b.apply(g, np.full(n, 20.0))
        rves = np.arange(n, dtype=np.int64)
        best = np.inf
        for _ in range(30):
            t0 = time.perf_counter()
            b._homogenise(rves, b.trial, b._resp_t, b._out_t, seeded=True)
            best = min(best, time.perf_counter() - t0)
        pairs = float(b.trial.npair[:n].mean())
        rows.append(dict(packing=name, us_per_rve=round(1e6 * best / n, 2), pairs=pairs,
                         ns_per_pair=round(1e9 * best / n / pairs, 1)))
        print(f"{name}: {rows[-1]['us_per_rve']} us per RVE ({pairs:.0f} pairs, "
              f"{rows[-1]['ns_per_pair']} ns per pair)", flush=True)
    write_csv(RESULTS / "homogenise.csv", rows)
    print("homogenise " + " ".join(f"{r['packing'].split('_')[0]}={r['us_per_rve']}"
                                   for r in rows))


if __name__ == "__main__":
    main()
