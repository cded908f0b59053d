"""Cost of the relaxed consistent tangent (dem_kernel.stiffness) and what it buys the
macro Newton (issue #12, item 1).

1. ms per RVE of ``RVEBatch.stiffness_tangent`` against one DEM update (a strain
   increment of 1e-5 relaxed to ftol 1e-4), one thread, on the shipped 100- and
   400-disk packings (16 copies each);
2. ``demos/granular_column.py --cases CSR --cycles 1`` with ``--tangent element``
   (today's default) and ``--tangent relaxed``: Newton iterations per step, DEM steps
   (counted by wrapping ``DEMMaterial.update`` in the child process), wall time.

    python benchmarks/stiffness.py [--skip-column]

Writes ``benchmarks/results/stiffness.csv`` and ``stiffness_column.csv``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _runner import ROOT, write_csv  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
PACKINGS = [("disks_random_100_20kPa.h5", 0.001), ("disks_random_400_20kPa.h5", 0.001),
            ("disks_random_400_20kPa_mu05.h5", 0.5)]

# child process: run the demo with DEM steps counted (no change to the demo itself)
_CHILD = """
import json, runpy, sys
import fe2dem.dem_material as dm
count = [0]
update = dm.DEMMaterial.update
def counted(self, *a, **k):
    r = update(self, *a, **k)
    count[0] += int(self.last_steps.sum())
    return r
dm.DEMMaterial.update = counted
sys.argv = sys.argv[1:]
try:
    runpy.run_path(sys.argv[0], run_name="__main__")
finally:
    print("DEM_STEPS", count[0])
"""


def per_rve(name, mu, n=16):
    import numba

    import dem_kernel
    from dem_kernel import DEMParams, RVEBatch
    numba.set_num_threads(1)
    pk = dem_kernel.Packing.load(dem_kernel.packing_path(name))
    b = RVEBatch.from_packing(pk, n, DEMParams(mu=mu))
    b.stiffness_tangent()                                   # compile
    t0 = time.perf_counter()
    b.stiffness_tangent()
    t_tan = (time.perf_counter() - t0) / n
    g = np.zeros((n, 2, 2))
    g[:, 0, 0] = -1e-5
    b.apply(g, np.zeros(n))                                 # compile
    t0 = time.perf_counter()
    r = b.apply(g, np.zeros(n))
    t_dem = (time.perf_counter() - t0) / n
    info = b.stiffness_info
    return dict(packing=name, mu=mu, grains=pk.n, dofs=int(info.dofs[0]),
                half_band=int(info.band[0]), tangent_ms=round(1e3 * t_tan, 3),
                dem_update_ms=round(1e3 * t_dem, 3), dem_steps=int(r.steps[0]))


def column(tangent):
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    with tempfile.TemporaryDirectory(dir=ROOT.parent) as out:
        cmd = [sys.executable, "-c", _CHILD, str(ROOT / "demos" / "granular_column.py"),
               "--cases", "CSR", "--cycles", "1", "--tangent", tangent, "--no-plots",
               "--out", out]
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=3600)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            raise RuntimeError(f"column --tangent {tangent} failed:\n{p.stderr[-3000:]}")
        case = json.loads((Path(out) / "summary.json").read_text())["cases"][0]
    steps = int(p.stdout.split("DEM_STEPS")[-1].split()[0])
    return dict(tangent=tangent, steps=case["steps"],
                newton_per_step=round(case["newton_iterations_total"] / case["steps"], 2),
                newton_max=case["newton_iterations_max"], dem_steps=steps,
                case_wall_s=round(case["wall_s"], 1), process_wall_s=round(wall, 1),
                NSR_end_Pa=round(case["NSR_end_Pa"], 1),
                corner_uy_end_mm=round(1e3 * case["corner_uy_end_m"], 4))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-column", action="store_true", help="only the per-RVE costs")
    args = ap.parse_args()
    rows = [per_rve(name, mu) for name, mu in PACKINGS]
    for r in rows:
        print(f"{r['packing']} (mu {r['mu']}): {r['dofs']} dofs, half band {r['half_band']}: "
              f"tangent {r['tangent_ms']} ms/RVE, DEM update {r['dem_update_ms']} ms/RVE "
              f"({r['dem_steps']} steps)")
    write_csv(RESULTS / "stiffness.csv", rows)
    if args.skip_column:
        return
    cols = [column(t) for t in ("element", "relaxed")]
    for c in cols:
        print(f"column CSR 1 cycle, --tangent {c['tangent']}: {c['newton_per_step']} Newton "
              f"iterations/step (max {c['newton_max']}), {c['dem_steps']} DEM steps, "
              f"{c['case_wall_s']} s (process {c['process_wall_s']} s), NSR end "
              f"{c['NSR_end_Pa']} Pa, corner u_y {c['corner_uy_end_mm']} mm")
    write_csv(RESULTS / "stiffness_column.csv", cols)


if __name__ == "__main__":
    main()
