"""Parts of an ellipse DEM step: the contact geometry at rest and while grains move.

One 400-ellipse RVE (RVE A's packing of the anisotropy demo), one thread. An update is
run for K and K + 1 steps and the two configurations are alternated under the contact
geometry (``integrate.superellipse_geometry``), so that the warm-start cache is always
one step stale, as in a relaxation; each figure is the best of N calls. Two loads: the
anisotropy demo's (a 5e-5 strain and 2 K at beta = 5e-5) and ``dem_throughput.py``'s
heated state (50 K at 1e-4 thermal strain per ramp step). Printed per K: geometry time
and the share of pairs the SIMD passes settle (``warm_contact.ellipse_pass``,
``ellipse_pass_newton``); at rest also the contact law (``integrate.pair_forces``).

    python benchmarks/ellipse_parts.py

Writes ``benchmarks/results/ellipse_parts.csv``.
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

from dem_kernel import DEMParams, Packing, RVEBatch, packing_path  # noqa: E402
from dem_kernel.integrate import pair_forces, superellipse_geometry  # noqa: E402
from dem_kernel.warm_contact import EP_ROWS  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _runner import write_csv  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
LOADS = {"anisotropy": (5e-5, 2.0, 5e-5, 2e-5), "heated": (1e-4, 50.0, 0.0, 1e-4)}


def best(fn, n=100):
    t = np.inf
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        t = min(t, time.perf_counter() - t0)
    return 1e6 * t


def state(b, g, T, steps):
    """Geometry inputs of RVE 0 after ``steps`` steps of an update from the commit."""
    b.params.max_steps = steps
    b.apply(g, np.full(b.n_rve, T))
    p0, p1, c0, c1 = b.poff[0], b.poff[1], b.coff[0], b.coff[1]
    t = b.trial
    return (t.s[p0:p1].copy(), t.h[0].copy(), t.th[p0:p1].copy(), t.pi[c0:c1].copy(),
            t.pj[c0:c1].copy(), int(t.npair[0]), b._w["psi"][c0:c1].copy(),
            float(b._a(t.T)[0]), t.ft[c0:c1].copy())


def main():
    warnings.filterwarnings("ignore", message="dem_kernel: .* hit max_steps")
    numba.set_num_threads(1)
    pk = Packing.load(packing_path("ellipses_horizontal_400_20kPa.h5"))
    rows = []
    for name, (beta, T, strain, sps) in LOADS.items():
        b = RVEBatch.from_packing(pk, 2, DEMParams(mu=0.5, beta=beta, ftol=1e-300,
                                                   strain_per_step=sps))
        g = np.zeros((2, 2, 2))
        g[:, 0, 0] = -strain
        g[:, 0, 1] = 0.4 * strain
        rx, ry, ep = b.rx[:pk.n], b.ry[:pk.n], b.ep[:pk.n]
        for K in (5, 30, 60, 300):
            A = state(b, g, T, K)
            B = state(b, g, T, K + 1)
            if A[5] != B[5] or not np.array_equal(A[3], B[3]):
                continue                  # a rebuild between the two: other pair lists
            psi = A[6].copy()
            reach = A[7] * b.reach_ref[:pk.n]
            cs = np.full((pk.n, 4), np.nan)
            w = np.empty((EP_ROWS, len(A[3])))
            flip = [0]

            def geometry():
                s, h, th = (B if flip[0] == 0 else A)[:3]
                superellipse_geometry(s, h, th, rx, ry, ep, A[7], A[3], A[4], A[5], psi,
                                      reach, cs, w)
                flip[0] ^= 1
            t_geo = best(geometry)
            settled = float((w[19, :A[5]] == 1.0).mean())
            v = np.zeros((pk.n, 2))
            om = np.zeros(pk.n)
            f, tq = np.zeros((pk.n, 2)), np.zeros(pk.n)
            t_law = best(lambda: pair_forces(A[3], A[4], v, om, A[8].copy(), A[5],
                                             np.zeros((2, 2)), (1e6, 1e6, 0.5, 1e-6), w, f, tq))
            rows.append(dict(load=name, steps=K, pairs=A[5], geometry_us=round(t_geo, 2),
                             settled_by_simd=round(settled, 3), law_us=round(t_law, 2)))
            print(f"{name:10s} after {K:3d} steps: geometry {t_geo:6.1f} us "
                  f"({100 * settled:4.1f} % settled in SIMD), law {t_law:5.1f} us, "
                  f"{A[5]} pairs", flush=True)
    write_csv(RESULTS / "ellipse_parts.csv", rows)
    print("ellipse_parts " + " ".join(f"{r['load']}_{r['steps']}={r['geometry_us']}"
                                      for r in rows))


if __name__ == "__main__":
    main()
