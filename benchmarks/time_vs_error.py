"""Run time against error for the FEM x DEM hollow disk (Eqs. 28-29) and bar (Eqs. 26-27).

Hollow disk: sweeps the knobs that trade cost for accuracy — mesh size, element, grains
per RVE, DEM equilibrium tolerance, DEM loading rate, Newton tolerance and tangent, and
the three savings per Newton iteration (warm start, tangent predictor, FIRE relaxation)
— one at a time around a base configuration, running ``demos/hollow_disk.py`` for each,
and records wall time, DEM steps, Newton iterations and the errors of T and of the
ring-averaged σ_r, σ_θ (outside the inner 10 % of the wall, in % of the maximum thermal
stress). Bar (``demos/bar_1d.py --cases 1``, square-lattice DEM RVEs): time step and
mesh, with the errors of T (Eq. 26), u and σ_x (Eq. 27a) over the transient. Writes
``benchmarks/results/time_vs_error.csv`` (column ``case``) and a PNG of error against
wall time with the Pareto fronts, and names, per case, the fastest run under 1 %, 5 %
and 10 % stress error.

    python benchmarks/time_vs_error.py --quick   # a few minutes
    python benchmarks/time_vs_error.py           # full sweep
    python benchmarks/time_vs_error.py --case hollow_sphere [--quick]   # 3D (~10 minutes)
    python benchmarks/time_vs_error.py --quick --baseline OLD.csv   # both fronts

``--baseline OLD.csv``: the CSV of an earlier run (another commit, run on the same
machine just before) — its Pareto fronts are drawn beside this run's, and for each
stress-error level the fastest run of both is printed with their ratio: whether the front
moved.

``--case hollow_sphere``: ``demos/hollow_sphere.py --material dem`` (72 hexahedra, 500-
sphere dense RVEs tested at mu = 0.5, T0 = 10 °C) against mesh, grains per RVE, DEM and
Newton tolerances, T0 and packing (the frictionless 20 kPa one it replaced), with the
thermo-elastic floor on the same meshes; errors point by point and in shell averages
outside the inner 10 % of the wall, in % of the largest thermal stress;
``benchmarks/results/time_vs_error_sphere.csv``.

The analytical material (``--material elastic``) is swept over the mesh as well: its
error is the discretisation error alone, the floor under the DEM runs.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from _runner import run_demo, write_csv

RESULTS = Path(__file__).resolve().parent / "results"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="reduced sweep")
    ap.add_argument("--baseline", type=Path, default=None,
                    help="CSV of an earlier run: its fronts are drawn and compared")
    ap.add_argument("--case", choices=("hollow_disk", "hollow_sphere"), default="hollow_disk",
                    help="the 2D hollow disk and the bar (default) or the 3D hollow sphere")
    args = ap.parse_args()
    if args.case == "hollow_sphere":
        return sphere_rows(args.quick)
    base = {"--n-radial": "4", "--n-circ": "16", "--packing": "disks_random_100_20kPa.h5",
            "--T0": "50"}
    sweeps = {
        "mesh": [{"--n-radial": a, "--n-circ": b} for a, b in
                 (("2", "8"), ("4", "16"), ("6", "24")) + ((("8", "32"),) if not args.quick else ())],
        "grains": [{"--packing": "disks_random_400_20kPa.h5"}],
        "element": [{"--element": e} for e in ("Q1", "Q2")],
        "dem_ftol": [{"--dem-ftol": v} for v in ("1e-4", "1e-5")],
        "loading_rate": [{"--strain-per-step": v} for v in ("2e-5", "5e-6")],
        "newton_tol": [{"--eps-f": v} for v in ("0.05", "0.001")],
        "tangent": [{"--tangent": "material"}],
        # the per-iteration savings of issue #6, each switched off alone
        "warm_start": [{"--no-warm-start": ""}],
        "predictor": [{"--no-predictor": ""}],
        "relaxation": [{"--relaxation": "damped"}],
    }
    if args.quick:
        sweeps["dem_ftol"] = sweeps["dem_ftol"][:1]
        sweeps["loading_rate"] = sweeps["loading_rate"][:1]
    runs = [("base", {})] + [(k, o) for k, opts in sweeps.items() for o in opts]
    runs += [("elastic", {"--material": "elastic", "--n-radial": a, "--n-circ": b})
             for a, b in (("2", "8"), ("4", "16"), ("8", "32"))]
    runs += [("elastic_element", {"--material": "elastic", "--element": e})
             for e in ("Q1", "Q2")]
    rows = []
    for knob, opts in runs:
        o = dict(base, **opts)
        label = " ".join(f"{k} {v}" for k, v in opts.items()) or "base"
        try:
            s = run_demo([x for kv in o.items() for x in kv if x != ""], threads=2)
        except RuntimeError as e:
            print(f"{knob}: {label}: FAILED ({str(e).splitlines()[-1][:200]})", flush=True)
            continue
        c = s["cases"][0]
        row = dict(case="hollow_disk", knob=knob, setting=label.replace(",", ";"),
                   material=s["material"],
                   cells=s["cells"], grains=s.get("rve", {}).get("grains", 0),
                   wall_s=round(c["wall_s"], 3), newton=c["newton_iterations"],
                   dem_steps=c["dem_steps_total"], error_T=c["error_T_max_rel"],
                   error_sigma_r=c["error_sigma_r_ring_outer90"],
                   error_sigma_theta=c["error_sigma_theta_ring_outer90"])
        row["error_stress"] = max(row["error_sigma_r"], row["error_sigma_theta"])
        rows.append(row)
        print(", ".join(f"{k}={v}" for k, v in row.items()), flush=True)
    rows += bar_rows(args.quick)
    write_csv(RESULTS / "time_vs_error.csv", rows)

    old = read_rows(args.baseline) if args.baseline else []
    fronts = {case: pareto_front(rows, case) for case in ("hollow_disk", "bar")}
    old_fronts = {case: pareto_front(old, case) for case in fronts}
    for case, front in fronts.items():
        for tol in (0.01, 0.05, 0.10):
            pick = fastest_under(front, tol)
            print(f"{case}: fastest DEM run under {100 * tol:.0f} % stress error: "
                  + (f"{pick['knob']} ({pick['setting']}), {pick['wall_s']} s, "
                     f"{100 * pick['error_stress']:.2f} %" if pick else "none"))
            was = fastest_under(old_fronts[case], tol)
            if old and pick and was:
                print(f"    baseline: {was['knob']} ({was['setting']}), {was['wall_s']} s: "
                      f"this run {was['wall_s'] / pick['wall_s']:.2f}x faster")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, 2, figsize=(13, 5))
        for ax, case, ylabel in (
                (axes[0], "hollow_disk", "σ error outside inner 10 % [% of max thermal stress]"),
                (axes[1], "bar", "σ_x error over the transient [% of Eq. 27a's maximum]")):
            for mat, mk in (("dem", "o"), ("elastic", "s")):
                pts = [r for r in rows if r["material"] == mat and r["case"] == case]
                if not pts:
                    continue
                ax.loglog([r["wall_s"] for r in pts], [100 * r["error_stress"] for r in pts],
                          mk, label=mat)
                for r in pts:
                    ax.annotate(r["setting"] if r["knob"] != "elastic" else f"{r['cells']} cells",
                                (r["wall_s"], 100 * r["error_stress"]), fontsize=6)
            front = fronts[case]
            ax.loglog([r["wall_s"] for r in front], [100 * r["error_stress"] for r in front],
                      "k--", label="Pareto front (DEM)")
            if old_fronts[case]:
                ax.loglog([r["wall_s"] for r in old_fronts[case]],
                          [100 * r["error_stress"] for r in old_fronts[case]], ":",
                          color="0.5", marker="x",
                          label=f"Pareto front (DEM), baseline {args.baseline.name}")
            ax.set_title(case.replace("_", " "))
            ax.set_xlabel("wall time of the case [s]")
            ax.set_ylabel(ylabel)
            ax.legend()
        fig.tight_layout()
        fig.savefig(RESULTS / "time_vs_error.png", dpi=120)
    except ImportError:
        pass


def pareto_front(rows: list[dict], case: str) -> list[dict]:
    """The DEM runs of ``case`` that no faster run beats on stress error, fastest
    first."""
    dem = sorted((r for r in rows if r["material"] == "dem" and r["case"] == case),
                 key=lambda r: r["wall_s"])
    front, best = [], float("inf")
    for r in dem:
        if r["error_stress"] < best:
            front.append(r)
            best = r["error_stress"]
    return front


def fastest_under(front: list[dict], tol: float) -> dict | None:
    """The fastest run of a Pareto front with a stress error of at most ``tol``."""
    return next((r for r in front if r["error_stress"] <= tol), None)


def read_rows(path: Path) -> list[dict]:
    """Rows of an earlier run's CSV, wall time and stress error as floats."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r["wall_s"] = float(r["wall_s"])
        r["error_stress"] = float(r["error_stress"])
    return rows


def bar_rows(quick: bool) -> list[dict]:
    """The bar (case 1, DEM square-lattice RVEs) against its time step and mesh."""
    base = {"--cases": "1", "--dt": "0.01", "--nx": "10"}
    sweeps = [("base", {}), ("time_step", {"--dt": "0.02"}), ("time_step", {"--dt": "0.005"}),
              ("mesh", {"--nx": "5"}), ("mesh", {"--nx": "20"})]
    if quick:
        sweeps = sweeps[:2] + sweeps[3:4]
    sweeps += [("elastic", {"--material": "elastic", "--nx": n}) for n in ("5", "10", "20")]
    rows = []
    for knob, opts in sweeps:
        o = dict(base, **opts)
        label = " ".join(f"{k} {v}" for k, v in opts.items()) or "base"
        try:
            s = run_demo([x for kv in o.items() for x in kv], threads=2, demo="bar_1d.py")
        except RuntimeError as e:
            print(f"bar {knob}: {label}: FAILED ({str(e).splitlines()[-1][:200]})", flush=True)
            continue
        c = s["cases"][0]
        row = dict(case="bar", knob=knob, setting=label, material=s["material"],
                   cells=s["cells"], grains=s.get("rve", {}).get("grains", 0),
                   wall_s=round(c["wall_s"], 3), newton=c["newton_iterations_total"],
                   dem_steps=c.get("dem_steps_total", 0), error_T=c["error_T_max_rel"],
                   error_sigma_r="", error_sigma_theta="",
                   error_stress=c["error_sigma_x_max_rel"])
        rows.append(row)
        print(", ".join(f"{k}={v}" for k, v in row.items()), flush=True)
    return rows


def sphere_rows(quick: bool) -> None:
    """The DEM hollow sphere against its knobs, one at a time around the demo's default,
    and the thermo-elastic floor; prints the rows and the fastest run under 5 %."""
    friction0 = {"--packing": "spheres_random_500_20kPa.h5", "--n-circ": "1"}
    sweeps = [("base", {}), ("mesh", {"--n-circ": "1"}),
              ("grains", {"--packing": "spheres_random_1000_100kPa_mutest05.h5"}),
              ("dem_ftol", {"--dem-ftol": "1e-3"}), ("newton_tol", {"--eps-f": "1e-3"}),
              ("T0", {"--T0": "20"}), ("frictionless", friction0),
              ("frictionless", dict(friction0, **{"--T0": "50"}))]
    if not quick:
        sweeps += [("mesh", {"--n-radial": "12"}), ("dem_ftol", {"--dem-ftol": "1e-5"}),
                   ("T0", {"--T0": "5"}), ("T0", {"--T0": "50"})]
    sweeps = [(k, dict(o, **{"--material": "dem"})) for k, o in sweeps]
    sweeps += [("elastic", {"--material": "elastic", "--T0": "10", "--n-radial": a,
                            "--n-circ": b}) for a, b in (("6", "1"), ("6", "2"), ("12", "4"))]
    rows = []
    for knob, opts in sweeps:
        label = " ".join(f"{k} {v}" for k, v in opts.items() if k != "--material") or "base"
        try:
            s = run_demo([x for kv in opts.items() for x in kv], threads=2,
                         demo="hollow_sphere.py")
        except RuntimeError as e:
            print(f"hollow_sphere {knob}: {label}: FAILED ({str(e).splitlines()[-1][:200]})")
            continue
        c = s["cases"][0]
        rows.append(dict(case="hollow_sphere", knob=knob, setting=label,
                         material=s["material"], cells=s["cells"],
                         grains=s.get("rve", {}).get("grains", 0), T0=c["T0"],
                         wall_s=round(c["wall_s"], 3), newton=c["newton_iterations"],
                         dem_steps=c["dem_steps_total"], error_T_l2=c["error_T_l2_rel"],
                         error_stress=c["error_sigma_outer90_rel"],
                         error_stress_shell=c["error_sigma_shell_outer90_rel"],
                         error_stress_whole_wall=c["error_sigma_max_rel"]))
        print(", ".join(f"{k}={v}" for k, v in rows[-1].items()), flush=True)
    write_csv(RESULTS / "time_vs_error_sphere.csv", rows)
    ok = sorted((r for r in rows if r["material"] == "dem" and r["error_stress"] <= 0.05),
                key=lambda r: r["wall_s"])
    print("hollow_sphere: fastest DEM run under 5 % stress error outside the inner 10 %: "
          + (f"{ok[0]['knob']} ({ok[0]['setting']}), {ok[0]['wall_s']} s, "
             f"{100 * ok[0]['error_stress']:.2f} %" if ok else "none"))


if __name__ == "__main__":
    main()
