"""Cost of the FEM x DEM hollow disk against Gauss points, grains per RVE and MPI ranks.

Each point runs ``demos/hollow_disk.py`` (one steady load step, DEM RVEs at every Gauss
point, T0 = 50 °C) and reads its summary: wall time of the case, milliseconds per Gauss
point per load step, DEM steps, Newton iterations and peak memory per particle.

    python benchmarks/scaling.py            # full sweep (minutes)
    python benchmarks/scaling.py --quick    # reduced sweep

Writes ``benchmarks/results/scaling.csv`` and ends with one line
``scaling ms_per_gp_step=... efficiency_2_ranks=... bytes_per_particle=...``.
Reference (issue #6): YADE's FEMxDEM 0.15 s per Gauss point per load step on 2 cores.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from _runner import run_demo, write_csv

RESULTS = Path(__file__).resolve().parent / "results"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="reduced sweep (a few minutes)")
    args = ap.parse_args()
    meshes = [(2, 8), (4, 16), (8, 32)] if not args.quick else [(2, 8), (4, 16)]
    packings = ["disks_random_100_20kPa.h5", "disks_random_400_20kPa.h5"]
    rows = []

    def record(kind, nr, nc, packing, ranks, threads):
        s = run_demo(["--n-radial", str(nr), "--n-circ", str(nc), "--packing", packing,
                      "--T0", "50"], ranks=ranks, threads=threads)
        c = s["cases"][0]
        row = dict(kind=kind, cells=s["cells"], gauss_points=s["gauss_points"],
                   grains=s["rve"]["grains"], ranks=ranks, threads=threads,
                   wall_case_s=round(c["wall_s"], 3),
                   ms_per_gp_step=round(c["ms_per_gauss_point_step"], 3),
                   newton=c["newton_iterations"], dem_steps=c["dem_steps_total"],
                   bytes_per_particle=round(s["peak_rss_bytes_per_particle"], 1),
                   error_sigma_theta_outer90=round(c["error_sigma_theta_ring_outer90"], 4))
        rows.append(row)
        print(", ".join(f"{k}={v}" for k, v in row.items()), flush=True)
        return row

    for packing in packings:
        for nr, nc in meshes:
            record("gauss_points", nr, nc, packing, 1, 2)
    # MPI: the same problem (400-grain RVEs: seconds, not a start-up overhead) on
    # 1 rank x 1 thread and 2 ranks x 1 thread
    nr, nc = meshes[-1]
    one = record("mpi", nr, nc, packings[-1], 1, 1)
    two = record("mpi", nr, nc, packings[-1], 2, 1)
    eff = one["wall_case_s"] / (2 * two["wall_case_s"])
    write_csv(RESULTS / "scaling.csv", rows)
    big = [r for r in rows if r["kind"] == "gauss_points" and r["grains"] == 400][-1]
    print(f"scaling ms_per_gp_step={big['ms_per_gp_step']} (400 grains, {big['gauss_points']} "
          f"Gauss points, 2 threads) efficiency_2_ranks={eff:.2f} "
          f"bytes_per_particle={big['bytes_per_particle']}")


if __name__ == "__main__":
    main()
