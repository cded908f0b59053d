"""DEM steps to equilibrium of the relaxation schemes, from the committed state and
continued from a trial (issue #6).

8 RVEs of 400 disks get a compression + shear of about 1e-3 and 25 K of heating; each
scheme relaxes them from the committed state ("fresh") and, after a trial at 90 % of
the load, continues to the full load (``apply(start="trial")``, "continued").

    python benchmarks/relaxation.py

Writes ``benchmarks/results/relaxation.csv``; one line per scheme and tolerance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import dem_kernel
from dem_kernel import DEMParams, RVEBatch

from _runner import write_csv  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


def main():
    pk = dem_kernel.Packing.load(dem_kernel.packing_path("disks_random_400_20kPa.h5"))
    n = 8
    rng = np.random.default_rng(0)
    g = np.zeros((n, 2, 2))
    g[:, 0, 0] = -1e-3 + 4e-4 * rng.standard_normal(n)
    g[:, 1, 1] = -1e-3 + 4e-4 * rng.standard_normal(n)
    g[:, 0, 1] = g[:, 1, 0] = 1e-3 * rng.standard_normal(n)
    T = np.full(n, 25.0)
    rows, ref = [], None
    schemes = [("damped", 1.2, 0.7), ("damped", 1.2, 0.5), ("fire", 1.0, 0.7),
               ("fire", 1.2, 0.7), ("fire", 1.5, 0.7), ("fire", 2.0, 0.7)]
    for relaxation, dt_max, damping in schemes:
        for ftol in (1e-3, 1e-4):
            params = DEMParams(ftol=ftol, relaxation=relaxation, fire_dt_max=dt_max,
                               damping=damping)
            b = RVEBatch.from_packing(pk, n, params)
            fresh = b.apply(g, T)
            b.apply(0.9 * g, T)
            cont = b.apply(g, T, start="trial")
            ref = fresh.stress if ref is None else ref
            row = dict(relaxation=relaxation, fire_dt_max=dt_max if relaxation == "fire" else "",
                       damping=damping if relaxation == "damped" else "", ftol=ftol,
                       steps_fresh=float(fresh.steps.mean()),
                       steps_continued=float(cont.steps.mean()),
                       converged=bool(fresh.converged.all() and cont.converged.all()),
                       stress_vs_first=float(np.abs(fresh.stress - ref).max() / np.abs(ref).max()))
            rows.append(row)
            print(", ".join(f"{k}={v}" for k, v in row.items()), flush=True)
    write_csv(RESULTS / "relaxation.csv", rows)


if __name__ == "__main__":
    main()
