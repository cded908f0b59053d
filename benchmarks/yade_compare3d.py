"""dem_kernel (3D spheres) against YADE 2023.02a on the same periodic packing, the same
linear contact law and the same steps, one thread each.

    python3 benchmarks/yade_compare3d.py [--steps 2000]      # on the host, with `yade`

The host driver (1) runs the dem_kernel side in fe2dem's environment
(``scripts/in-env python3 benchmarks/yade_compare3d.py --ours ...``): it writes the
500-sphere packing (spheres_random_500_20kPa.h5) as text, relaxes one RVE with the
damped leapfrog (local damping 0.7, as YADE's NewtonIntegrator), ramps an isotropic
compression of 1e-4 over 5 steps and runs the rest of the steps (ftol 1e-300: no early
stop), physical masses and inertia, kn = kt = 1e6 N/m, mu = 0.3; then (2) runs the same
in YADE (benchmarks/yade_periodic_spheres.py) with the same time step and Verlet
distance. Both timings are the best of three runs. Reported: wall time per step and touching-contact evaluations per second of
both, their ratio, and both end mean stresses (must agree within 2 %).

Writes benchmarks/results/yade_compare3d.csv and ends with one summary line.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
N_RAMP, STRAIN, MU = 5, -1e-4, 0.3


def ours(args):
    """dem_kernel side (inside fe2dem's environment): export, run, print JSON."""
    sys.path.insert(0, ROOT)
    import numba
    import numpy as np
    from dem_kernel import DEMParams, Packing, RVEBatch3D, packing_path
    numba.set_num_threads(1)
    p = Packing.load(packing_path("spheres_random_500_20kPa.h5"))
    prm = DEMParams(mu=MU, damping=0.7, relaxation="damped", ftol=1e-300,
                    max_steps=args.steps, uniform_mass=False,
                    strain_per_step=abs(STRAIN) / N_RAMP)
    b = RVEBatch3D.from_packing(p, 1, prm)
    skin = float(b.skin[0])
    with open(os.path.join(args.out, "packing.txt"), "w") as f:
        f.write(" ".join(f"{x:.17g}" for x in p.cell.ravel()) + "\n")
        for x, r in zip(p.positions, p.radius):
            f.write(" ".join(f"{v:.17g}" for v in (*x, r, skin)) + "\n")
    g = (STRAIN * np.eye(3))[None]
    b.apply(g, np.zeros(1))                 # compilation
    wall = math.inf
    for rep in range(3):
        t0 = time.perf_counter()
        r = b.apply(g, np.zeros(1))
        wall = min(wall, time.perf_counter() - t0)
    touching = b.outputs(trial=True)["coordination"][0] * p.n / 2
    res = dict(wall_s=wall, steps=int(r.steps[0]), dt=float(b.dt[0]), real=float(touching),
               interactions=int(b.trial.npair[0]),
               mean_stress=float(np.trace(r.stress[0]) / 3), n_ramp=int(b._nramp[0]))
    print("OURS " + json.dumps(res))


def driver(args):
    out = tempfile.mkdtemp(prefix="yade_compare3d_")
    cmd = [os.path.join(ROOT, "scripts", "in-env"), "python3", os.path.abspath(__file__),
           "--ours", "--steps", str(args.steps), "--out", out]
    text = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    mine = json.loads(text.split("OURS ", 1)[1].splitlines()[0])
    yade = None
    for rep in range(3):                    # best of three, as for dem_kernel
        yres = os.path.join(out, f"yade{rep}.json")
        subprocess.run(["yade", "-n", "-j1", "-x",
                        os.path.join(HERE, "yade_periodic_spheres.py"),
                        os.path.join(out, "packing.txt"), str(args.steps),
                        str(mine["n_ramp"]), repr(STRAIN), repr(mine["dt"]), repr(MU), yres],
                       check=True, capture_output=True, text=True)
        with open(yres) as f:
            d = json.load(f)
        if yade is None or d["wall_s"] < yade["wall_s"]:
            yade = d
    rows = []
    for name, d in (("dem_kernel", mine), ("yade", yade)):
        rows.append(dict(code=name, steps=d["steps"], wall_s=d["wall_s"],
                         s_per_step=d["wall_s"] / d["steps"], touching=d["real"],
                         pairs=d["interactions"],
                         touching_evals_per_s=d["real"] * d["steps"] / d["wall_s"],
                         pair_evals_per_s=d["interactions"] * d["steps"] / d["wall_s"],
                         mean_stress=d["mean_stress"]))
        print(f"{name}: {d['steps']} steps in {d['wall_s']:.3f} s, {d['real']:.0f} touching "
              f"contacts, {d['interactions']} pairs/interactions, "
              f"{rows[-1]['touching_evals_per_s']:.3e} touching contact evals/s, "
              f"mean stress {d['mean_stress']:.1f} Pa", flush=True)
    ratio = rows[1]["s_per_step"] / rows[0]["s_per_step"]
    dstress = abs(abs(mine["mean_stress"]) / abs(yade["mean_stress"]) - 1.0)
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    path = os.path.join(HERE, "results", "yade_compare3d.csv")
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"yade kn range on real contacts: {yade['kn_min']:.6g} .. {yade['kn_max']:.6g}; csv: {path}")
    print(f"yade_compare3d speedup_per_core={ratio:.2f} "
          f"touching_evals_ratio={rows[0]['touching_evals_per_s'] / rows[1]['touching_evals_per_s']:.2f} "
          f"stress_difference={100 * dstress:.2f}%")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--ours", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    (ours if args.ours else driver)(args)


if __name__ == "__main__":
    main()
