"""Implicit RVE update (``DEMParams(solver="implicit"|"polish")``, dem_kernel.implicit)
against the explicit relaxation, on the same work: 16 RVEs of the column's packing
(``disks_random_400_20kPa_mu05.h5``, mu = 0.5), random symmetric strain increments of
2e-5 and a 0.5 K temperature change (beta 1e-5), second ``apply`` timed (compiled).

Prints, per setting: time per RVE update, explicit DEM steps, RVEs converged implicitly,
Newton iterations and factorisations, the reasons of the others
(0 ok, 1 max_iter or stalled, 2 skin, 3 unstable, 4 singular) and the largest stress
difference to the explicit update (relative). Writes benchmarks/results/implicit_update.csv.

    scripts/in-env python3 benchmarks/implicit_update.py     # ~2 minutes with compiles
"""
import csv
import pathlib
import time

import numpy as np

from dem_kernel import DEMParams, Packing, RVEBatch, packing_path

RESULTS = pathlib.Path(__file__).parent / "results"
SETTINGS = [("explicit", 1e-8, 12), ("polish", 1e-8, 12), ("polish", 1e-7, 8),
            ("implicit", 1e-8, 12)]


def main(n=16):
    pk = Packing.load(packing_path("disks_random_400_20kPa_mu05.h5"))
    rng = np.random.default_rng(0)
    g = rng.normal(size=(n, 2, 2)) * 2e-5
    g = 0.5 * (g + g.swapaxes(1, 2))
    T = np.full(n, 0.5)
    rows, s_exp = [], None
    for solver, tol, max_iter in SETTINGS:
        p = DEMParams(mu=0.5, beta=1e-5, solver=solver, implicit_tol=tol,
                      implicit_max_iter=max_iter)
        b = RVEBatch.from_packing(pk, n, p)
        b.implicit_tangent = True
        b.apply(g, T)
        t = time.perf_counter()
        r = b.apply(g, T)
        ms = (time.perf_counter() - t) * 1e3 / n
        inf = b.implicit_info
        if s_exp is None:
            s_exp = r.stress
        diff = float((np.abs(r.stress - s_exp).max(axis=(1, 2))
                      / np.abs(s_exp).max(axis=(1, 2))).max())
        row = dict(solver=solver, tol=tol, max_iter=max_iter, ms_per_rve=round(ms, 2),
                   steps=float(r.steps.mean()), implicit_ok=int(inf["implicit"].sum()),
                   rves=n, iterations=float(inf["iterations"].mean()),
                   factorisations=float(inf["factorisations"].mean()),
                   reasons=" ".join(map(str, np.bincount(inf["reason"], minlength=5))),
                   max_rel_diff_to_explicit=diff)
        rows.append(row)
        print("implicit_update " + " ".join(f"{k}={v}" for k, v in row.items()), flush=True)
    RESULTS.mkdir(exist_ok=True)
    with open(RESULTS / "implicit_update.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
